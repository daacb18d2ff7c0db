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


def require(path):
    if not Path(path).exists():
        pytest.skip(f"{path} is absent (it ships only beside the developers' checkout in ../shared)")
    return Path(path)
