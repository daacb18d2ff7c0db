"""A run directory's state: checkpoints, ``state.json``, the CSV log, and the lock that keeps one
writer at a time. Used by single-process training and by multi-worker training alike.

Every file is written through a temporary name and renamed, so a kill never leaves a truncated
checkpoint or state file; a write that fails (a full disk) removes its temporary file and names
what was kept.
"""

import csv
import json
import os
import shutil
import socket
from pathlib import Path

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.outputs import describe_write_error, write_text_atomic

MONITOR = "val_ground_iou"
MIN_FREE_MB = 200  # several checkpoints of the largest model, with room to spare
STATE_FILE = "state.json"
LOCK_FILE = ".lock"
INPUTS_FILE = "inputs.json"  # the SHA-256 of the model files a run started from (its config names them by path)


def _write_failed(path, error):
    return UserError(f"{describe_write_error(path, error)}, and the run resumes from it: run the same command "
                     "again once it can write")


def save_atomic(model, path):
    """Saves a model through a temporary file so a kill never leaves a truncated checkpoint."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.keras")
    try:
        model.save(tmp)
        os.replace(tmp, path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise _write_failed(path, error) from None


def copy_atomic(source, path):
    """Copies a saved checkpoint through a temporary file: a second ``model.save`` of the same
    weights costs seconds for a navseg model, a copy milliseconds."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.keras")
    try:
        shutil.copyfile(source, tmp)
        os.replace(tmp, path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise _write_failed(path, error) from None


def write_json(path, payload):
    """Writes JSON through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(payload, indent=2))
        os.replace(tmp, path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise _write_failed(path, error) from None


def _logged_epochs(run_dir):
    """How many epochs log.csv records, or None where it cannot be read."""
    try:
        with open(Path(run_dir) / "log.csv", newline="") as handle:
            return sum(1 for row in list(csv.reader(handle))[1:] if row)
    except (OSError, csv.Error, UnicodeDecodeError):
        return None


def read_state(run_dir):
    """The run's ``state.json`` (``epoch``, ``phase``, ``best``), or None for a new run.

    A damaged file (cut short, edited by hand) is refused with how to recover, never guessed at.
    """
    path = Path(run_dir) / STATE_FILE
    if not path.exists():
        return None
    try:
        state = json.loads(path.read_text())
        valid = (isinstance(state, dict) and isinstance(state.get("epoch"), int) and state["epoch"] >= 0
                 and state.get("phase") in ("train", "finetune")
                 and (state.get("best") is None or isinstance(state["best"], (int, float))))
        problem = None if valid else f"unexpected content {str(state)[:80]!r}"
    except (OSError, UnicodeDecodeError, ValueError) as error:
        problem = str(error)
    if problem is None:
        return state
    logged = _logged_epochs(run_dir)
    count = f" (log.csv records {logged} finished epochs)" if logged is not None else ""
    raise UserError(f"{path} is damaged: {problem}. To resume from last.keras, write "
                    f'{{"epoch": N, "phase": "train", "best": null}} into it, N the finished epochs{count}; '
                    "to start over, set train.run_dir to a new folder")


def trim_csv(path, first_epoch):
    """Keeps only rows of epochs before ``first_epoch`` (a killed run may have logged one more).

    A log that cannot be parsed is moved aside to ``log.csv.damaged`` (kept, not lost) and the run
    starts a new one.
    """
    path = Path(path)
    if not path.exists():
        return
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
        kept = rows[:1] + [r for r in rows[1:] if r and int(r[0]) < first_epoch]
    except (csv.Error, UnicodeDecodeError, ValueError) as error:
        aside = path.with_name(path.name + ".damaged")
        os.replace(path, aside)
        print(f"{path} could not be read ({error}); moved it to {aside} and started a new log")
        return
    if not rows:
        return
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as handle:
        csv.writer(handle).writerows(kept)
    os.replace(tmp, path)


def check_run_dir(run_dir, config):
    """Creates the run directory, refusing one that holds a different run or cannot be written."""
    from navseg_keras.lite.recipe import comparable, differences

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

        from navseg_keras.lite.recipe import from_dict

        changed = differences(comparable(from_dict(yaml.safe_load(saved.read_text()))), comparable(config))
        if changed:
            raise UserError(f"{run} holds a run with another config ({'; '.join(changed)}); resume it with the "
                            "same config, or set train.run_dir to a new folder")
    _check_input_files(run, config)


def _input_files(config):
    """The model files ``config`` starts from, by setting: {key: path}. Not distill.teacher: it is read again at
    every resume, and extending a finished run after its teacher was extended (experiments/camvid.sh's larger
    EPOCHS) is meant to learn from the teacher as it is then."""
    named = {"train.init_from": config.train.init_from, "train.finetune_from": config.train.finetune_from}
    return {key: path for key, path in named.items() if path and Path(path).is_file()}


def _check_input_files(run, config):
    """A run resumed (or reused once finished) from a model file that has changed since it started is
    another run: refused. A run starting records the files' SHA-256 in ``inputs.json``."""
    from navseg_keras.lite.core.provenance import sha256

    digests = {key: {"path": str(path), "sha256": sha256(path)} for key, path in _input_files(config).items()}
    recorded = run / INPUTS_FILE
    if (run / STATE_FILE).exists() and recorded.exists():
        for key, was in json.loads(recorded.read_text()).items():
            now = digests.get(key)
            if now is not None and now["sha256"] != was["sha256"]:
                raise UserError(f"{run} started from {key}={was['path']}, whose contents have changed since "
                                f"(retrained?); set train.run_dir to a new folder for the new file, or restore the "
                                "old one to resume")
        return
    write_text_atomic(recorded, json.dumps(digests, indent=1))


class RunLock:
    """An exclusive lock on a run directory while a run writes it (``with RunLock(run_dir):``).

    The lock is an ``flock`` on ``run_dir/.lock``, which the kernel releases when its holder dies,
    so a lock left by a killed run is taken over (and said so). The file names the holder's
    process, host and command for the message a second run gets.
    """

    def __init__(self, run_dir, log=print):
        self.path = Path(run_dir) / LOCK_FILE
        self.log = log
        self._handle = None

    def __enter__(self):
        import fcntl

        handle = open(self.path, "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise UserError(f"{self.path.parent} is in use by a running training ({holder}); wait for it to "
                            "finish, stop it, or set train.run_dir to another folder") from None
        handle.seek(0)
        previous = handle.read().strip()
        if previous:
            self.log(f"taking over the lock left by a run that is no longer running ({previous})")
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()} on {socket.gethostname()}")
        handle.flush()
        self._handle = handle
        for stray in self.path.parent.glob(".*.tmp*"):  # left by a run killed while it wrote a file
            stray.unlink(missing_ok=True)
        return self

    def __exit__(self, *exc):
        import fcntl

        self._handle.seek(0)
        self._handle.truncate()  # an empty file: released cleanly, nothing to take over
        self._handle.flush()
        fcntl.flock(self._handle, fcntl.LOCK_UN)
        self._handle.close()
        self._handle = None
        return False


def load_checkpoint(path):
    """A compiled checkpoint (``last.keras``, a teacher, a transfer source): the model with its
    loss, metrics and optimizer state, their classes registered first."""
    import navseg_keras.training.distill  # noqa: F401  (registers the losses and metrics)
    import navseg_keras.training.metrics  # noqa: F401
    from navseg_keras.model.io import load_keras_model

    return load_keras_model(path, compile=True)


def make_run_state_callback(run_dir, phase, best_so_far):
    """A Keras callback that writes last.keras, best.keras and state.json at the end of each finite epoch."""
    import math

    from navseg_keras.tfkeras import keras

    class RunState(keras.callbacks.Callback):
        def __init__(self):
            super().__init__()
            self.best = best_so_far
            self.nan_epoch = None

        def on_epoch_end(self, epoch, logs=None):
            if not all(not isinstance(v, float) or math.isfinite(v) for v in (logs or {}).values()):
                self.nan_epoch = epoch
                self.model.stop_training = True
                return
            run = Path(run_dir)
            score = float(logs.get(MONITOR, logs.get("ground_iou", 0.0)))
            save_atomic(self.model, run / "last.keras")
            if self.best is None or score > self.best:
                self.best = score
                copy_atomic(run / "last.keras", run / "best.keras")
            write_json(run / STATE_FILE, {"epoch": epoch + 1, "phase": phase, "best": self.best})

    return RunState()
