import os
from pathlib import Path

import pytest

os.environ.setdefault("KERAS_BACKEND", "tensorflow")
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
CAMVID = SHARED / "datasets" / "camvid"
VIDEO = SHARED / "videos" / "solidWhiteRight.mp4"


@pytest.fixture(autouse=True)
def _seed():
    import keras

    keras.utils.set_random_seed(1234)


def random_navseg64(size, seed=0, decoder="enet"):
    """A seeded random navseg-64 whose batch norms have non-trivial statistics (not an identity
    network). Module-scoped fixtures run before the per-test seed above, hence the seed here."""
    import keras
    import numpy as np

    from navseg_keras.models import build_navseg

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
