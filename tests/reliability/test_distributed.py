"""tf.distribute: MirroredStrategy trains; multi-worker is refused with the upstream reason."""

import pytest

from navseg_keras.config import ConfigError, load_config
from navseg_keras.train import main


def test_mirrored_strategy_trains_on_one_machine(tmp_path):
    sets = ["model.width=64", "data.input_size=128x64", "data.synthetic_train=8", "data.synthetic_val=4",
            "train.batch_size=4", "train.tensorboard=false", "train.epochs=1", "train.distribution=mirrored",
            f"train.run_dir={tmp_path / 'run'}", f"data.dataset=synthetic:{tmp_path / 'cache'}"]
    assert main([a for s in sets for a in ("--set", s)]) == 0
    assert (tmp_path / "run" / "best.keras").exists()


def test_multi_worker_is_refused_with_the_reason():
    # Keras 3's fit raises "Attempt to convert a value (PerReplica ...)" under
    # MultiWorkerMirroredStrategy (seen here with two workers on 127.0.0.1; keras-team/keras#20585).
    with pytest.raises(ConfigError, match="keras-team/keras#20585"):
        load_config(None, ["train.distribution=multi_worker"])
