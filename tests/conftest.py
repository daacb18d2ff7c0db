import os
from pathlib import Path

import pytest

os.environ.setdefault("KERAS_BACKEND", "tensorflow")
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
CAMVID = SHARED / "datasets" / "camvid"
VIDEO = SHARED / "videos" / "solidWhiteRight.mp4"


SHIPPED_INT8 = REPO / "saved_models" / "navseg_pruned_int8.tflite"


def has_tensorflow():
    import importlib.util

    return importlib.util.find_spec("tensorflow") is not None


@pytest.fixture(autouse=True)
def _seed():
    if not has_tensorflow():  # the base install (tests/lite): nothing of Keras to seed
        return
    import keras

    keras.utils.set_random_seed(1234)


def pytest_collection_modifyitems(config, items):
    """Tests under tests/lite/ run without TensorFlow: they carry the ``lite`` marker. In a base
    install (no TensorFlow) only those can run; the others are skipped, saying why."""
    skip = pytest.mark.skip(reason="needs TensorFlow: pip install 'navseg-keras[train]'")
    tensorflow = has_tensorflow()
    for item in items:
        if "tests/lite/" in str(item.path).replace("\\", "/"):
            item.add_marker(pytest.mark.lite)
        elif not tensorflow:
            item.add_marker(skip)


def random_navseg64(size, seed=0, decoder="enet"):
    """A seeded random navseg-64 whose batch norms have non-trivial statistics (not an identity
    network). Module-scoped fixtures run before the per-test seed above, hence the seed here."""
    import keras
    import numpy as np

    from navseg_keras.model.builders import build_navseg

    keras.utils.set_random_seed(seed)
    model = build_navseg((*size, 3), width=64, decoder=decoder)
    rng = np.random.default_rng(seed)
    for weight in model.weights:
        if "moving_variance" in weight.path:
            weight.assign(rng.uniform(0.5, 2.0, weight.shape))
        elif "moving_mean" in weight.path:
            weight.assign(rng.normal(0, 0.1, weight.shape))
    return model


def require(path):
    if not Path(path).exists():
        pytest.skip(f"{path} is absent (it ships only beside the developers' checkout in ../shared)")
    return Path(path)


def extra(module, install, reason=""):
    """``module``, imported; what a package of an extra needs. Where TensorFlow is installed this is
    the ``[dev]`` install, which holds every extra: a module missing there is a broken install and
    fails the test. In the TensorFlow-free venv (the base install and some extras) it skips, naming
    what to install."""
    if has_tensorflow():
        import importlib

        return importlib.import_module(module)
    return pytest.importorskip(module, reason=reason or f"needs {install}")
