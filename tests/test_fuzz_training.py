"""The readers of users' files that need TensorFlow, fuzzed as tests/lite/test_fuzz.py fuzzes the
rest: run configs and --set values, and .keras archives. Each must load, or raise the project's one
error base with one line."""

import io
import json
import tempfile
import zipfile
from pathlib import Path

import yaml
from conftest import REPO
from fuzzing import broken, broken_bytes, fuzz_tests, one_line_or_result
from hypothesis import strategies as st

from navseg_keras.lite.recipe import load_config

CONFIGS = [yaml.safe_load((REPO / "configs" / name).read_text())
           for name in ("quickstart.yaml", "camvid512_navseg_pruned.yaml", "general_lraspp_512.yaml")]


def check_config(case):
    kind, payload = case
    if kind == "set":
        one_line_or_result(load_config, None, [payload])
        return
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.yaml"
        path.write_bytes(payload)
        one_line_or_result(load_config, path, [])


SET_VALUES = (st.sampled_from(["train.epochs", "data.input_size", "model.width", "train.lr", "data.dataset",
                               "train.run_dir", "data.augment.scale", "prune", "nothing.here", "", "train"])
              .flatmap(lambda key: st.text(max_size=16).map(lambda value: f"{key}={value}"))
              | st.text(max_size=24))
CONFIG_CASES = (st.sampled_from(CONFIGS).flatmap(broken).map(lambda d: ("file", yaml.safe_dump(d).encode()))
                | st.sampled_from([yaml.safe_dump(c).encode() for c in CONFIGS]).flatmap(broken_bytes)
                .map(lambda b: ("file", b))
                | SET_VALUES.map(lambda text: ("set", text)))
test_run_configs_fuzzed, test_run_configs_fuzzed_many = fuzz_tests(CONFIG_CASES, check_config)


def _small_keras():
    from navseg_keras.model.builders import build_navseg

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.keras"
        build_navseg((16, 32, 3), width=64).save(path)
        return path.read_bytes()


SMALL_KERAS = _small_keras()  # built once, at collection: the strategies break it
SMALL_CONFIG = json.loads(zipfile.ZipFile(io.BytesIO(SMALL_KERAS)).read("config.json"))


def keras_archive(config_json):
    """The small navseg's .keras archive with its config.json replaced by ``config_json``."""
    source = zipfile.ZipFile(io.BytesIO(SMALL_KERAS))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item.filename)
            target.writestr(item, config_json.encode() if item.filename == "config.json" else data)
    return out.getvalue()


def check_keras(case):
    from navseg_keras.model.io import load_keras_model

    kind, payload = case
    data = payload if kind == "bytes" else keras_archive(payload)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.keras"
        path.write_bytes(data)
        one_line_or_result(load_keras_model, path)


KERAS_CASES = (broken(SMALL_CONFIG).map(lambda config: ("config", json.dumps(config)))
               | broken_bytes(SMALL_KERAS).map(lambda data: ("bytes", data)))
# a load takes about a second (several beside a busy core): 12 in the default suite, 150 in the slow set
test_keras_archives_fuzzed, test_keras_archives_fuzzed_many = fuzz_tests(KERAS_CASES, check_keras, few=12, many=150,
                                                                          deadline_ms=30_000)
