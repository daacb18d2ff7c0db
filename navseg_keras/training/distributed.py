"""Training on several machines: ``train.distribution: multi_worker``.

Keras 3's ``fit`` fails under ``tf.distribute.MultiWorkerMirroredStrategy`` (its first step
raises ``Attempt to convert a value (PerReplica ...) to a Tensor``; keras-team/keras#20585), so
this module runs its own loop around ``strategy.run``: the same model, optimizer, loss, data
stream, checkpoints and resume as ``navseg_keras.train``, with the gradients all-reduced across
workers. The cluster comes from ``TF_CONFIG``.

- ``train.batch_size`` is the global batch, split evenly over all replicas of all workers.
- Every worker runs every step, evaluation and save (reading mirrored variables may need a
  collective, so all workers must take part), but only the chief's files land in
  ``train.run_dir``; the other workers save into a temporary folder that is deleted.
- Resume reads ``last.keras`` and ``state.json`` from ``train.run_dir`` on every worker, so on
  several machines that folder must be shared (NFS, a mounted bucket); on one machine it is.
"""

import contextlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from navseg_keras.lite.core.errors import UserError


def cluster_role():
    """``(task_type, task_id, is_chief)`` from ``TF_CONFIG``; raises a clear error when it is unusable."""
    raw = os.environ.get("TF_CONFIG")
    if not raw:
        raise UserError("train.distribution=multi_worker needs TF_CONFIG (the cluster and this worker's task); "
                        "see docs/guides/distributed.md")
    try:
        spec = json.loads(raw)
        task_type, task_id = spec["task"]["type"], int(spec["task"]["index"])
        cluster = spec["cluster"]
    except (ValueError, KeyError, TypeError) as error:
        raise UserError(f"TF_CONFIG is not valid ({error}); it needs cluster and task {{type, index}}") from None
    if task_type not in cluster:
        raise UserError(f"TF_CONFIG task type {task_type!r} is not in its cluster ({', '.join(cluster)})")
    chief = task_type == "chief" or (task_type == "worker" and task_id == 0 and "chief" not in cluster)
    return task_type, task_id, chief


def train_multi_worker(config):
    """Runs (or resumes) ``config``'s training on the cluster of ``TF_CONFIG``; returns ``(metrics, model)``.

    ``metrics`` is the metrics.json payload the chief writes (``None`` on the other workers).
    Pruning is refused by the config's validation.
    """
    from navseg_keras.tfkeras import keras, tf
    from navseg_keras.training.run_dir import RunLock, check_run_dir

    _, task_id, chief = cluster_role()
    strategy = tf.distribute.MultiWorkerMirroredStrategy()
    keras.utils.set_random_seed(config.train.seed)  # the same initial weights on every worker
    run_dir = Path(config.train.run_dir)
    lock = contextlib.nullcontext()
    if chief:
        check_run_dir(run_dir, config)
        lock = RunLock(run_dir)
    with lock:
        return _train_loop(config, strategy, run_dir, task_id, chief)


def _train_loop(config, strategy, run_dir, task_id, chief):
    """The multi-worker loop proper, run while the chief holds the run directory's lock."""
    from navseg_keras.data.pipeline import epoch_steps, train_dataset
    from navseg_keras.lite.recipe import save_config
    from navseg_keras.model.builders import build_from_config
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.tfkeras import tf
    from navseg_keras.training.inputs import prepare_data
    from navseg_keras.training.optim import compile_model, fit_schedule_to_phase
    from navseg_keras.training.run_dir import MONITOR, load_checkpoint, read_state, save_atomic, write_json
    from navseg_keras.training.validation import evaluate_keras

    scratch = None if chief else Path(tempfile.mkdtemp(prefix=f"navseg_worker{task_id}_"))
    out_dir = run_dir if chief else scratch
    t = config.train
    data = prepare_data(config)
    (train_split,), (val_split,) = data.train, data.val  # config.validate refuses a list of datasets here
    steps = epoch_steps(len(train_split.pairs), t.batch_size, t.steps_per_epoch)
    if chief:
        save_config(config, run_dir / "config.yaml")
        print(f"multi_worker: {strategy.num_replicas_in_sync} replicas; data {config.data.dataset} "
              f"train {len(train_split.pairs)} / val {len(val_split.pairs)}; global batch {t.batch_size}")
    state = read_state(run_dir)
    with strategy.scope():
        if state is not None:
            model = load_checkpoint(run_dir / "last.keras")
            first_epoch, best = state["epoch"], state["best"]
            # An extended run; only the chief prints.
            fit_schedule_to_phase(model, config, t.epochs * steps, log=print if chief else lambda _: None)
        else:
            model = build_from_config(config.model, data.size)
            compile_model(model, config, data.class_weights, t.epochs * steps)
            first_epoch, best = 0, None
        optimizer, loss_fn = model.optimizer, model.loss
        optimizer.build(model.trainable_variables)
    moving_statistics = [v for v in model.non_trainable_variables if "moving_" in v.path]

    def replica_step(images, labels):
        with tf.GradientTape() as tape:
            logits = model(images, training=True)
            # The loss is a mean over this replica's pixels; the all-reduce sums the replicas.
            loss = loss_fn(labels, logits) / strategy.num_replicas_in_sync
        gradients = tape.gradient(loss, model.trainable_variables)
        optimizer.apply_gradients(zip(gradients, model.trainable_variables, strict=True))
        return loss

    @tf.function
    def train_step(iterator):
        per_replica = strategy.run(replica_step, args=next(iterator))
        return strategy.reduce(tf.distribute.ReduceOp.SUM, per_replica, axis=None)

    @tf.function
    def sync_moving_statistics():
        # Batch norm's moving statistics are updated per replica; their mean over the replicas
        # approximates the global batch's moving average and makes every worker identical.
        local = strategy.run(lambda: [tf.identity(tf.convert_to_tensor(v)) for v in moving_statistics])
        for variable, values in zip(moving_statistics, local, strict=True):
            variable.assign(strategy.reduce(tf.distribute.ReduceOp.MEAN, values, axis=None))

    started = time.time()
    if first_epoch < t.epochs:
        augment = config.data.augment
        stream, _ = train_dataset(train_split, data.size, t.batch_size, t.seed, t.epochs, first_epoch, augment,
                                  t.steps_per_epoch)
        options = tf.data.Options()
        options.experimental_distribute.auto_shard_policy = tf.data.experimental.AutoShardPolicy.DATA
        iterator = iter(strategy.experimental_distribute_dataset(stream.with_options(options)))
        for epoch in range(first_epoch, t.epochs):
            losses = [float(train_step(iterator)) for _ in range(steps)]
            loss = sum(losses) / len(losses)
            sync_moving_statistics()
            if loss != loss or loss in (float("inf"), float("-inf")):
                raise UserError(f"loss became NaN or infinite in epoch {epoch + 1}; training stopped; "
                                f"{run_dir / 'last.keras'} holds the last good epoch")
            scores = evaluate_keras(model, val_split, t.batch_size)["scores"]
            score = scores[MONITOR.removeprefix("val_")]
            if best is None or score > best:
                best = score
                save_atomic(model, out_dir / "best.keras")
            save_atomic(model, out_dir / "last.keras")
            if chief:
                write_json(run_dir / "state.json", {"epoch": epoch + 1, "phase": "train", "best": best})
                log_path = run_dir / "log.csv"
                with open(log_path, "a") as log:
                    if log.tell() == 0:
                        log.write("epoch,loss,val_ground_iou\n")
                    log.write(f"{epoch},{loss:.6f},{score:.6f}\n")
                print(f"epoch {epoch + 1}/{t.epochs}: loss {loss:.4f}  val ground_iou {score:.4f}", flush=True)
    payload = None
    if chief:  # only the chief's run directory keeps best.keras across calls
        final = evaluate_keras(load_keras_model(run_dir / "best.keras"), val_split, t.batch_size)
        payload = {"model": config.model.name, "dataset": config.data.dataset, "split": val_split.name,
                   "epochs": t.epochs, "train_seconds_this_call": round(time.time() - started, 1),
                   "workers": strategy.num_replicas_in_sync, "val": final["scores"]}
        write_json(run_dir / "metrics.json", payload)
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)
    return payload, model
