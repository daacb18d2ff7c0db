"""Train a segmentation model: ``python -m navseg_keras.train [--config X.yaml] [--set k=v ...]``.

With no arguments it trains the quickstart: navseg on the built-in synthetic scenes. The run
directory receives ``config.yaml`` (resolved), ``last.keras`` (every epoch, with the optimizer
state), ``best.keras`` (best validation ground IoU), ``log.csv``, ``metrics.json`` and TensorBoard
logs. Killing the run and repeating the same command resumes from the last finished epoch.
With ``prune.enabled`` the run trains, prunes at ``prune.epoch`` and fine-tunes (issue: L1 pruning).
"""

import argparse
import csv
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from navseg_keras.cli import UserError, parse_size, run_main
from navseg_keras.config import load_config, resolve_config_path, save_config, to_dict

MONITOR = "val_ground_iou"
MIN_FREE_MB = 200  # several checkpoints of the largest model, with room to spare
STATE_FILE = "state.json"


@dataclass
class Data:
    train: object
    val: object
    size: tuple
    class_weights: list | None


def prepare_data(config):
    """Finds and validates the train and val splits; computes class weights if asked."""
    from navseg_keras.data.sources import class_frequencies, find_split, validate_split
    from navseg_keras.losses import enet_class_weights

    d = config.data
    size = parse_size(d.input_size, "data.input_size")
    splits = []
    for split_name, count in ((d.train_split, d.synthetic_train), (d.val_split, d.synthetic_val)):
        split = find_split(d.dataset, split_name, d.ground_ids, d.void_ids, synthetic_count=count,
                           synthetic_size=size, synthetic_seed=config.train.seed)
        validate_split(split, skip_bad=d.skip_bad)
        if split.skipped:
            print(f"skipped {len(split.skipped)} bad pair(s) in {split_name}, first: "
                  f"{split.skipped[0][0][0]} ({split.skipped[0][1]})")
        splits.append(split)
    weights = None
    if d.class_weights == "enet":
        frequencies = class_frequencies(splits[0], size)
        weights = enet_class_weights(frequencies)
        print(f"class frequencies {frequencies.round(4).tolist()} -> ENet weights {[round(w, 3) for w in weights]}")
    elif isinstance(d.class_weights, list):
        weights = [float(w) for w in d.class_weights]
    return Data(splits[0], splits[1], size, weights)


def build_from_config(config, size):
    from navseg_keras.models import build_enet, build_navseg

    m = config.model
    shape = (*size, 3)
    if m.name == "enet":
        return build_enet(shape, width=m.width, internal_ratio=m.internal_ratio)
    return build_navseg(shape, width=m.width, internal_ratio=m.internal_ratio, activation=m.activation,
                        dilated=m.dilated, decoder=m.decoder)


def make_schedule(config, total_steps):
    """The learning rate: a float, or a schedule that decays over ``total_steps``."""
    from navseg_keras._backend import keras

    t = config.train
    if t.lr_schedule == "cosine":
        return keras.optimizers.schedules.CosineDecay(t.learning_rate, max(1, total_steps), alpha=0.01)
    if t.lr_schedule == "poly":
        return keras.optimizers.schedules.PolynomialDecay(t.learning_rate, max(1, total_steps),
                                                          t.learning_rate * 0.01, power=0.9)
    return t.learning_rate


def make_optimizer(config, total_steps):
    from navseg_keras._backend import keras

    lr = make_schedule(config, total_steps)
    if config.train.weight_decay:
        return keras.optimizers.AdamW(lr, weight_decay=config.train.weight_decay)
    return keras.optimizers.Adam(lr)


def fit_schedule_to_phase(model, config, total_steps, log=print):
    """On resume, stretches a saved decaying schedule to the phase's current length.

    A run extended with more epochs would otherwise spend them at the decayed schedule's floor
    (1% of the learning rate). The Adam moments and the step count are kept: the rate moves to
    where a run planned for the new length would be at this step; ``log`` says so.
    """
    saved = model.optimizer.get_config()["learning_rate"]
    if not isinstance(saved, dict) or "decay_steps" not in saved.get("config", {}):
        return
    old, new = int(saved["config"]["decay_steps"]), max(1, total_steps)
    if old != new:
        model.optimizer.learning_rate = make_schedule(config, new)
        log(f"learning-rate schedule stretched from {old} to {new} steps (the epoch count changed)")


def compile_model(model, config, data, total_steps, distill=False):
    from navseg_keras.distill import DistillationLoss
    from navseg_keras.losses import MaskedSparseCrossEntropy
    from navseg_keras.metrics import fit_metrics

    d = config.distill
    loss = (DistillationLoss(d.alpha, d.temperature, data.class_weights) if distill
            else MaskedSparseCrossEntropy(data.class_weights))
    model.compile(optimizer=make_optimizer(config, total_steps), loss=loss, metrics=fit_metrics(),
                  jit_compile=False)  # XLA on CPU runs depthwise convs 2.5x slower here
    # Built now, not inside the first train step: variables created while tf.function traces make
    # it trace the whole train step a second time (about 10 s per phase for navseg on 2 cores).
    model.optimizer.build(model.trainable_variables)
    return model


def transfer_weights(target, source_path):
    """Copies weights from a ``.keras`` model into ``target`` layer by layer, matched by name.

    Returns ``(copied, mismatched, missing)`` lists of layer names: mismatched layers exist in
    both but their weight shapes differ (e.g. another number of classes); missing ones are absent
    from the source.
    """
    from navseg_keras.io import load_keras_model

    source = load_keras_model(source_path)
    by_name = {layer.name: layer for layer in source.layers}
    copied, mismatched, missing = [], [], []
    for layer in target.layers:
        if not layer.weights:
            continue
        other = by_name.get(layer.name)
        if other is None:
            missing.append(layer.name)
            continue
        shapes = [tuple(w.shape) for w in layer.weights]
        if shapes != [tuple(w.shape) for w in other.weights]:
            mismatched.append(layer.name)
            continue
        layer.set_weights(other.get_weights())
        copied.append(layer.name)
    return copied, mismatched, missing


def _finite(logs):
    return all(not isinstance(v, float) or math.isfinite(v) for v in (logs or {}).values())


def _save_atomic(model, path):
    """Saves through a temporary file so a kill never leaves a truncated checkpoint."""
    tmp = path.with_name(f".{path.stem}.tmp.keras")
    model.save(tmp)
    os.replace(tmp, path)


def _write_json(path, payload):
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    os.replace(tmp, path)


def read_state(run_dir):
    path = Path(run_dir) / STATE_FILE
    return json.loads(path.read_text()) if path.exists() else None


def make_run_state_callback(run_dir, phase, best_so_far):
    from navseg_keras._backend import keras

    class RunState(keras.callbacks.Callback):
        """Writes last.keras, best.keras and state.json at the end of each finite epoch."""

        def __init__(self):
            super().__init__()
            self.best = best_so_far
            self.nan_epoch = None

        def on_epoch_end(self, epoch, logs=None):
            if not _finite(logs):
                self.nan_epoch = epoch
                self.model.stop_training = True
                return
            run = Path(run_dir)
            score = float(logs.get(MONITOR, logs.get("ground_iou", 0.0)))
            if self.best is None or score > self.best:
                self.best = score
                _save_atomic(self.model, run / "best.keras")
            _save_atomic(self.model, run / "last.keras")
            _write_json(run / STATE_FILE, {"epoch": epoch + 1, "phase": phase, "best": self.best})

    return RunState()


def _trim_csv(path, first_epoch):
    """Keeps only rows of epochs before ``first_epoch`` (a killed run may have logged one more)."""
    if not path.exists():
        return
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        return
    kept = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) < first_epoch]
    with open(path, "w", newline="") as handle:
        csv.writer(handle).writerows(kept)


def fit_phase(model, config, data, run_dir, first_epoch, last_epoch, phase, best_so_far, extra_callbacks=()):
    """Fits epochs ``first_epoch .. last_epoch - 1``; returns the RunState callback."""
    from navseg_keras._backend import keras
    from navseg_keras.data.pipeline import AugmentConfig, eval_dataset, train_dataset
    from navseg_keras.distill import load_teacher, with_teacher_logits

    t = config.train
    augment = AugmentConfig(**to_dict(config)["data"]["augment"])
    train_ds, steps = train_dataset(data.train, data.size, t.batch_size, t.seed, last_epoch, first_epoch,
                                    augment)
    teacher = load_teacher(config, run_dir, phase, model)
    if teacher is not None:
        train_ds = with_teacher_logits(train_ds, teacher)
    val_ds = eval_dataset(data.val, data.size, t.batch_size)
    state = make_run_state_callback(run_dir, phase, best_so_far)
    csv_path = Path(run_dir) / "log.csv"
    _trim_csv(csv_path, first_epoch)
    callbacks = [*extra_callbacks, state, keras.callbacks.CSVLogger(str(csv_path), append=True),
                 keras.callbacks.TerminateOnNaN()]
    if t.tensorboard:
        callbacks.append(keras.callbacks.TensorBoard(str(Path(run_dir) / "tensorboard"), write_graph=False,
                                                     profile_batch=0))
    # shuffle=False: train_dataset already draws each epoch's order (resumably); Keras would only
    # warn that it ignores shuffle=True for a tf.data.Dataset.
    model.fit(train_ds, steps_per_epoch=steps, epochs=last_epoch, initial_epoch=first_epoch,
              validation_data=val_ds, callbacks=callbacks, shuffle=False,
              verbose=1 if sys.stdout.isatty() else 2)
    return state


def _check_run_dir(run_dir, config):
    """Creates the run directory, refusing one that holds a different run or cannot be written."""
    run = Path(run_dir)
    try:
        run.mkdir(parents=True, exist_ok=True)
        probe = run / ".write_test"
        probe.write_bytes(b"x" * 1024)
        probe.unlink()
    except OSError as error:
        raise UserError(f"run directory {run} cannot be written ({error.strerror}); set train.run_dir "
                        "to a writable folder") from None
    free_mb = shutil.disk_usage(run).free / 2**20
    if free_mb < MIN_FREE_MB:
        raise UserError(f"run directory {run} has only {free_mb:.0f} MB free; checkpoints need at least "
                        f"{MIN_FREE_MB} MB; free some space or set train.run_dir to another disk")
    saved = run / "config.yaml"
    if saved.exists() and (run / STATE_FILE).exists():
        import yaml

        from navseg_keras.config import from_dict

        previous = to_dict(from_dict(yaml.safe_load(saved.read_text())))
        current = to_dict(config)
        for section in (previous, current):
            section["train"].pop("epochs", None)  # extending a run is allowed
            section["train"].pop("init_from", None)
            section["train"].pop("run_dir", None)  # a run folder may be moved
        if previous != current:
            raise UserError(f"{run} holds a run with another config; resume it with the same config, "
                            "or set train.run_dir to a new folder")


def make_strategy(kind):
    """The tf.distribute strategy for ``train.distribution`` (None for a single device)."""
    if kind == "none":
        return None
    from navseg_keras._backend import tf

    return tf.distribute.MirroredStrategy()


def train(config):
    """Runs (or resumes) the training described by ``config``; returns the final metrics dict.

    With ``train.distribution: mirrored`` the model and optimizer are built in a
    MirroredStrategy's scope (every GPU of the machine); ``train.batch_size`` is the global
    batch, split evenly over the replicas.
    """
    import contextlib

    from navseg_keras._backend import keras

    if config.train.distribution == "multi_worker":
        from navseg_keras.distributed import train_multi_worker

        return train_multi_worker(config)[0]
    keras.utils.set_random_seed(config.train.seed)  # weight init and dropout, as the data order
    strategy = make_strategy(config.train.distribution)
    with strategy.scope() if strategy is not None else contextlib.nullcontext():
        return _train(config, Path(config.train.run_dir))


def _train(config, run_dir):
    from navseg_keras.io import load_keras_model

    _check_run_dir(run_dir, config)
    data = prepare_data(config)
    print(f"data: {config.data.dataset} train {len(data.train.pairs)} / val {len(data.val.pairs)} pairs "
          f"at {data.size[1]}x{data.size[0]}")
    save_config(config, run_dir / "config.yaml")
    steps = len(data.train.pairs) // config.train.batch_size
    state = read_state(run_dir)
    prune = config.prune
    prune_at = prune.epoch if prune.enabled else None
    started = time.time()
    if state is not None:
        model = load_keras_model(run_dir / "last.keras")
        first_epoch, phase, best = state["epoch"], state["phase"], state["best"]
        print(f"resuming {run_dir} after epoch {first_epoch} ({phase})")
        phase_epochs = (prune_at or config.train.epochs) if phase == "train" else config.train.epochs - prune_at
        fit_schedule_to_phase(model, config, phase_epochs * steps)
    else:
        model = build_from_config(config, data.size)
        first_epoch, phase, best = 0, "train", None
        if config.train.init_from:
            copied, mismatched, missing = transfer_weights(model, config.train.init_from)
            print(f"init from {config.train.init_from}: {len(copied)} layers copied; "
                  f"shape mismatch: {mismatched or 'none'}; not in source: {missing or 'none'}")
        end = prune_at if prune_at else config.train.epochs
        compile_model(model, config, data, end * steps, distill=_distills(config, "train"))
    if prune_at is not None and phase == "train" and first_epoch <= prune_at:
        if first_epoch < prune_at:
            result = fit_phase(model, config, data, run_dir, first_epoch, prune_at, "train", best)
            if result.nan_epoch is not None:
                return _nan_exit(run_dir, result)
            best = result.best
        from navseg_keras.pruning import prune_and_report

        model = prune_and_report(model, config, data, run_dir)
        compile_model(model, config, data, (config.train.epochs - prune_at) * steps,
                      distill=_distills(config, "finetune"))
        first_epoch, phase, best = prune_at, "finetune", None
    if first_epoch < config.train.epochs:
        result = fit_phase(model, config, data, run_dir, first_epoch, config.train.epochs, phase, best)
        if result.nan_epoch is not None:
            return _nan_exit(run_dir, result)
    else:
        print(f"{run_dir} already finished {first_epoch} epochs; nothing to train")
    metrics = final_metrics(run_dir, data, config, time.time() - started)
    print("val " + "  ".join(f"{k} {v:.4f}" for k, v in metrics["val"].items()))
    return metrics


def _distills(config, phase):
    from navseg_keras.distill import BEFORE_PRUNE

    teacher = config.distill.teacher
    return bool(teacher) and (teacher != BEFORE_PRUNE or phase == "finetune")


def _nan_exit(run_dir, state):
    last = Path(run_dir) / "last.keras"
    kept = (f"{last} still holds the last good epoch (lower train.learning_rate and rerun to resume from it)"
            if last.exists() else "no epoch had finished, so there is no checkpoint (lower train.learning_rate)")
    raise UserError(f"loss became NaN or infinite in epoch {state.nan_epoch + 1}; training stopped; {kept}")


def final_metrics(run_dir, data, config, seconds):
    """Evaluates best.keras on the validation split and writes metrics.json."""
    from navseg_keras.complexity import complexity
    from navseg_keras.evaluate import evaluate_keras
    from navseg_keras.io import load_keras_model

    best = load_keras_model(Path(run_dir) / "best.keras")
    report = evaluate_keras(best, data.val, config.train.batch_size)
    state = read_state(run_dir) or {}
    payload = {"model": config.model.name, "dataset": config.data.dataset, "split": data.val.name,
               "epochs": state.get("epoch"), "train_seconds_this_call": round(seconds, 1),
               "val": report["scores"], "complexity": complexity(best).as_dict()}
    _write_json(Path(run_dir) / "metrics.json", payload)
    prune_report = Path(run_dir) / "prune_report.json"
    if prune_report.exists():
        pruned = json.loads(prune_report.read_text())
        pruned["after_finetune"] = {"complexity": payload["complexity"], "val": payload["val"],
                                    "file_kb": round((Path(run_dir) / "best.keras").stat().st_size / 1024, 1)}
        _write_json(prune_report, pruned)
    return payload


def _main(argv):
    parser = argparse.ArgumentParser(prog="python -m navseg_keras.train", description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="YAML config (default: the quickstart, configs/quickstart.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key, e.g. --set train.epochs=5 (applied last)")
    parser.add_argument("--init-from", help="a .keras model to copy matching weights from (transfer learning)")
    args = parser.parse_args(argv)
    overrides = list(args.set)
    if args.init_from:
        overrides.append(f"train.init_from={args.init_from}")
    train(load_config(resolve_config_path(args.config or "quickstart"), overrides))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
