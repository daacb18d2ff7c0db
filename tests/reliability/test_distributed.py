"""tf.distribute: MirroredStrategy on one machine; two multi-worker processes on 127.0.0.1."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from navseg_keras.lite.cli import UserError
from navseg_keras.lite.recipe import ConfigError, load_config
from navseg_keras.train import main
from navseg_keras.training.distributed import cluster_role

TINY = ["model.width=64", "data.input_size=128x64", "data.synthetic_train=8", "data.synthetic_val=4",
        "train.batch_size=4", "train.tensorboard=false"]

# One worker: train with train.distribution=multi_worker, then save the final weights where told.
WORKER = """
import sys
import numpy as np
from navseg_keras.lite.recipe import load_config
from navseg_keras.training.distributed import train_multi_worker
metrics, model = train_multi_worker(load_config(None, sys.argv[2:]))
np.savez(sys.argv[1], *[np.asarray(w) for w in model.weights])
"""


@pytest.mark.slow
def test_mirrored_strategy_trains_on_one_machine_as_the_plain_loop_does(tmp_path):
    scores = {}
    for distribution in ("mirrored", "none"):
        run = tmp_path / distribution
        sets = [*TINY, "train.epochs=2", f"train.distribution={distribution}", f"train.run_dir={run}",
                f"data.dataset=synthetic:{tmp_path / 'cache'}"]
        assert main([a for s in sets for a in ("--set", s)]) == 0
        assert (run / "best.keras").exists()
        scores[distribution] = json.loads((run / "metrics.json").read_text())["val"]
    # one replica on one CPU: the same batches and the same updates as the plain loop
    for key, value in scores["none"].items():
        assert scores["mirrored"][key] == pytest.approx(value, abs=0.002), (key, scores)


def _free_ports(count):
    sockets = [socket.socket() for _ in range(count)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


def _run_workers(tmp_path, epochs, tag):
    ports = _free_ports(2)
    cluster = {"worker": [f"127.0.0.1:{p}" for p in ports]}
    sets = [*TINY, f"train.epochs={epochs}", "train.distribution=multi_worker",
            f"train.run_dir={tmp_path / 'run'}", f"data.dataset=synthetic:{tmp_path / 'cache'}"]
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    workers = []
    for index in range(2):
        env = {**os.environ, "TF_CONFIG": json.dumps({"cluster": cluster, "task": {"type": "worker", "index": index}}),
               "CUDA_VISIBLE_DEVICES": "", "TF_CPP_MIN_LOG_LEVEL": "2"}
        workers.append(subprocess.Popen([sys.executable, str(script), str(tmp_path / f"{tag}{index}.npz"), *sets],
                                        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True))
    outputs = [w.communicate(timeout=600)[0] for w in workers]
    for worker, output in zip(workers, outputs, strict=True):
        assert worker.returncode == 0, output[-3000:]
    return [np.load(tmp_path / f"{tag}{i}.npz") for i in range(2)], outputs


@pytest.mark.slow
def test_two_workers_train_to_identical_weights_and_resume(tmp_path):
    (first, second), outputs = _run_workers(tmp_path, epochs=1, tag="a")
    assert len(first.files) == len(second.files) > 100
    for name in first.files:
        np.testing.assert_allclose(first[name], second[name], atol=1e-6, err_msg=name)
    run = tmp_path / "run"
    # Only the chief (worker 0) writes the run directory.
    assert json.loads((run / "state.json").read_text())["epoch"] == 1
    assert (run / "last.keras").exists() and (run / "metrics.json").exists()
    assert "multi_worker: 2 replicas" in outputs[0] and "multi_worker:" not in outputs[1]
    # The same command with more epochs resumes from the chief's checkpoint on both workers.
    (first, second), _ = _run_workers(tmp_path, epochs=2, tag="b")
    assert json.loads((run / "state.json").read_text())["epoch"] == 2
    for name in first.files:
        np.testing.assert_allclose(first[name], second[name], atol=1e-6, err_msg=name)
    assert (run / "log.csv").read_text().count("\n") == 3  # header + one line per epoch


@pytest.mark.parametrize("value,message", [
    (None, "needs TF_CONFIG"),
    ("{not json", "TF_CONFIG is not valid"),
    ('{"cluster": {"worker": ["a:1"]}, "task": {"type": "ps", "index": 0}}', "'ps' is not in its cluster"),
])
def test_bad_tf_config_is_named(monkeypatch, value, message):
    if value is None:
        monkeypatch.delenv("TF_CONFIG", raising=False)
    else:
        monkeypatch.setenv("TF_CONFIG", value)
    with pytest.raises(UserError, match=message):
        cluster_role()


def test_multi_worker_does_not_combine_with_pruning():
    with pytest.raises(ConfigError, match="prune.enabled"):
        load_config(None, ["train.distribution=multi_worker", "prune.enabled=true", "prune.epoch=1",
                           "train.epochs=2"])
