"""Training a segmentation model: the fit loop, resume, the prune phase and the final scores.

With no arguments the command (``python -m navseg_keras.train``) trains the quickstart: navseg on
the built-in synthetic scenes. The run directory receives ``config.yaml`` (resolved),
``last.keras`` (every epoch, with the optimizer state), ``best.keras`` (best validation ground
IoU), ``log.csv``, ``metrics.json`` and TensorBoard logs. Killing the run and repeating the same
command resumes from the last finished epoch. With ``prune.enabled`` the run trains, prunes at
``prune.epoch`` and fine-tunes.
"""

import contextlib
import json
import sys
import time
from pathlib import Path

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.recipe import save_config
from navseg_keras.training.run_dir import (
    RunLock,
    check_run_dir,
    load_checkpoint,
    make_run_state_callback,
    read_state,
    trim_csv,
    write_json,
)


def fit_phase(model, config, data, run_dir, first_epoch, last_epoch, phase, best_so_far, extra_callbacks=()):
    """Fits epochs ``first_epoch .. last_epoch - 1``; returns the RunState callback."""
    from navseg_keras.data.pipeline import eval_dataset, train_dataset
    from navseg_keras.tfkeras import keras
    from navseg_keras.training.distill import load_teacher, with_teacher_logits
    from navseg_keras.training.validation import make_dataset_validation_callback

    t = config.train
    augment = config.data.augment
    teacher = load_teacher(config, run_dir, phase, model)
    train_ds, steps = train_dataset(data.train, data.size, t.batch_size, t.seed, last_epoch, first_epoch,
                                    augment, t.steps_per_epoch,
                                    keep_clean=teacher is not None and config.distill.teacher_sees == "clean",
                                    shares=data.shares)
    if teacher is not None:
        train_ds = with_teacher_logits(train_ds, teacher)
    val_sets = {split.dataset: eval_dataset(split, data.size, t.batch_size) for split in data.val} if t.validate else {}
    # One dataset: Keras's own validation. Several: each scored on its own, the best checkpoint
    # chosen on their mean (val_ground_iou), so a large dataset does not outvote a small one.
    per_dataset = [make_dataset_validation_callback(val_sets)] if len(val_sets) > 1 else []
    val_ds = None if per_dataset else next(iter(val_sets.values()), None)
    state = make_run_state_callback(run_dir, phase, best_so_far)
    csv_path = Path(run_dir) / "log.csv"
    trim_csv(csv_path, first_epoch)
    callbacks = [*per_dataset, *extra_callbacks, state, keras.callbacks.CSVLogger(str(csv_path), append=True),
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


def make_strategy(kind):
    """The tf.distribute strategy for ``train.distribution`` (None for a single device)."""
    if kind == "none":
        return None
    from navseg_keras.tfkeras import tf

    return tf.distribute.MirroredStrategy()


def train(config):
    """Runs (or resumes) the training described by ``config``; returns the final metrics dict.

    With ``train.distribution: mirrored`` the model and optimizer are built in a
    MirroredStrategy's scope (every GPU of the machine); ``train.batch_size`` is the global
    batch, split evenly over the replicas.
    """
    from navseg_keras.tfkeras import keras

    if config.train.distribution == "multi_worker":
        from navseg_keras.training.distributed import train_multi_worker

        return train_multi_worker(config)[0]
    keras.utils.set_random_seed(config.train.seed)  # weight init and dropout, as the data order
    strategy = make_strategy(config.train.distribution)
    run_dir = Path(config.train.run_dir)
    check_run_dir(run_dir, config)
    with RunLock(run_dir), strategy.scope() if strategy is not None else contextlib.nullcontext():
        return _train(config, run_dir)


def _train(config, run_dir):
    from navseg_keras.data.pipeline import epoch_steps
    from navseg_keras.model.builders import build_from_config
    from navseg_keras.training.inputs import prepare_data
    from navseg_keras.training.optim import compile_model, fit_schedule_to_phase
    from navseg_keras.training.transfer import model_at_size, transfer_weights

    data = prepare_data(config)
    print(f"data: {data.describe()} pairs at {data.size[1]}x{data.size[0]}"
          + (f"; batches drawn {config.data.mix} ({', '.join(f'{s:.2f}' for s in data.shares)})"
             if len(data.train) > 1 else ""))
    save_config(config, run_dir / "config.yaml")
    steps = epoch_steps(data.train_pairs, config.train.batch_size, config.train.steps_per_epoch)
    state = read_state(run_dir)
    prune = config.prune
    prune_at = prune.epoch if prune.enabled else None
    started = time.time()
    if state is not None:
        model = load_checkpoint(run_dir / "last.keras")
        first_epoch, phase, best = state["epoch"], state["phase"], state["best"]
        print(f"resuming {run_dir} after epoch {first_epoch} ({phase})")
        phase_epochs = (prune_at or config.train.epochs) if phase == "train" else config.train.epochs - prune_at
        fit_schedule_to_phase(model, config, phase_epochs * steps)
    else:
        if config.train.finetune_from:
            model = model_at_size(config.train.finetune_from, data.size)
            print(f"fine-tuning {config.train.finetune_from} ({model.name}, {model.count_params():,} parameters) "
                  f"at {data.size[1]}x{data.size[0]}")
        else:
            model = build_from_config(config.model, data.size)
        first_epoch, phase, best = 0, "train", None
        if config.train.init_from:
            copied, mismatched, missing = transfer_weights(model, config.train.init_from)
            print(f"init from {config.train.init_from}: {len(copied)} layers copied; "
                  f"shape mismatch: {mismatched or 'none'}; not in source: {missing or 'none'}")
        if config.train.freeze:
            frozen = freeze_layers(model, config.train.freeze)
            print(f"frozen: {', '.join(frozen)}")
        end = prune_at if prune_at else config.train.epochs
        compile_model(model, config, data.class_weights, end * steps, distill=_distills(config, "train"))
    if prune_at is not None and phase == "train" and first_epoch <= prune_at:
        if first_epoch < prune_at:
            result = fit_phase(model, config, data, run_dir, first_epoch, prune_at, "train", best)
            if result.nan_epoch is not None:
                return _nan_exit(run_dir, result)
            best = result.best
        from navseg_keras.training.filter_pruning import prune_and_report

        model = prune_and_report(model, config, data, run_dir)
        compile_model(model, config, data.class_weights, (config.train.epochs - prune_at) * steps,
                      distill=_distills(config, "finetune"))
        first_epoch, phase, best = prune_at, "finetune", None
    if first_epoch < config.train.epochs:
        result = fit_phase(model, config, data, run_dir, first_epoch, config.train.epochs, phase, best)
        if result.nan_epoch is not None:
            return _nan_exit(run_dir, result)
    else:
        print(f"{run_dir} already finished {first_epoch} epochs; nothing to train")
    metrics = final_metrics(run_dir, data, config, time.time() - started, model)
    for name, scores in metrics.get("val_datasets", {}).items():
        print(f"val {name} " + "  ".join(f"{k} {v:.4f}" for k, v in scores.items()))
    if "val" in metrics:
        print(("val mean over datasets " if "val_datasets" in metrics else "val ")
              + "  ".join(f"{k} {v:.4f}" for k, v in metrics["val"].items()))
    return metrics


def freeze_layers(model, prefixes):
    """Marks the top-level layers whose names start with one of ``prefixes`` untrainable (saved with
    the checkpoint, so a resumed run keeps them fixed); returns their names. A prefix that names no
    layer is refused with the layers there are."""
    names = [layer.name for layer in model.layers]
    unmatched = [p for p in prefixes if not any(n.startswith(p) for n in names)]
    if unmatched:
        raise UserError(f"train.freeze: {', '.join(unmatched)} names no layer of {model.name}; its layers: "
                        f"{', '.join(names)}")
    frozen = [layer for layer in model.layers if layer.name.startswith(tuple(prefixes))]
    for layer in frozen:
        layer.trainable = False
    return [layer.name for layer in frozen]


def _distills(config, phase):
    from navseg_keras.training.distill import BEFORE_PRUNE

    teacher = config.distill.teacher
    return bool(teacher) and (teacher != BEFORE_PRUNE or phase == "finetune")


def _nan_exit(run_dir, state):
    last = Path(run_dir) / "last.keras"
    kept = (f"{last} still holds the last good epoch (lower train.learning_rate and rerun to resume from it)"
            if last.exists() else "no epoch had finished, so there is no checkpoint (lower train.learning_rate)")
    raise UserError(f"loss became NaN or infinite in epoch {state.nan_epoch + 1}; training stopped; {kept}")


def final_metrics(run_dir, data, config, seconds, model=None):
    """Evaluates best.keras on the validation split (unless ``train.validate`` is false) and writes metrics.json."""
    from navseg_keras.model.complexity import complexity
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.training.validation import evaluate_datasets

    state = read_state(run_dir) or {}
    payload = {"model": config.model.name, "dataset": config.data.dataset, "split": config.data.val_split,
               "epochs": state.get("epoch"), "train_seconds_this_call": round(seconds, 1)}
    if not config.train.validate and model is not None:  # the layout's counts need no reload of best.keras
        payload["complexity"] = complexity(model).as_dict()
        write_json(Path(run_dir) / "metrics.json", payload)
        return payload
    best = load_keras_model(Path(run_dir) / "best.keras")
    payload["complexity"] = complexity(best).as_dict()
    if not config.train.validate:
        write_json(Path(run_dir) / "metrics.json", payload)
        return payload
    report = evaluate_datasets(best, data.val, config.train.batch_size)
    payload["val"] = report["scores"]
    if len(data.val) > 1:
        payload["val_datasets"] = report["datasets"]  # "val" is their mean
    write_json(Path(run_dir) / "metrics.json", payload)
    prune_report = Path(run_dir) / "prune_report.json"
    if prune_report.exists():
        pruned = json.loads(prune_report.read_text())
        pruned["after_finetune"] = {"complexity": payload["complexity"], "val": payload["val"],
                                    "file_kb": round((Path(run_dir) / "best.keras").stat().st_size / 1024, 1)}
        write_json(prune_report, pruned)
    return payload
