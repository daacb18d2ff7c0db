"""Config: defaults, YAML overrides, strict keys, --set last."""

import pytest

from navseg_keras.training.config import (
    ConfigError,
    load_config,
    parse_override,
    resolve_config_path,
    save_config,
)


def test_yaml_then_set_overrides(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("train:\n  epochs: 4\n  learning_rate: 0.01\nmodel:\n  width: 64\n")
    config = load_config(path, ["train.epochs=7", "data.augment.flip=false", "data.ground_ids=[3, 4]"])
    assert config.train.epochs == 7 and config.train.learning_rate == 0.01
    assert config.model.width == 64 and config.data.augment.flip is False
    assert config.data.ground_ids == [3, 4]
    save_config(config, tmp_path / "resolved.yaml")
    assert load_config(tmp_path / "resolved.yaml").train.epochs == 7


def test_unknown_key_names_the_closest_valid_one(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("train:\n  epochz: 4\n")
    with pytest.raises(ConfigError, match=r"unknown config key train\.'epochz'; did you mean train\.'epochs'"):
        load_config(path)
    with pytest.raises(ConfigError, match="did you mean 'model'"):
        load_config(None, ["modle.width=3"])


def test_type_errors_and_bad_values():
    with pytest.raises(ConfigError, match="train.epochs expects a int"):
        load_config(None, ["train.epochs=many"])
    with pytest.raises(ConfigError, match="lr_schedule"):
        load_config(None, ["train.lr_schedule=step"])
    with pytest.raises(ConfigError, match="model.decoder must be one of enet, skip"):
        load_config(None, ["model.decoder=unet"])
    with pytest.raises(ConfigError, match="prune.enabled prunes navseg's factorized stages"):
        load_config(None, ["model.name=fast_scnn", "prune.enabled=true", "prune.epoch=1"])
    with pytest.raises(ConfigError, match="enet keeps its own decoder"):
        load_config(None, ["model.name=enet", "model.decoder=skip"])
    with pytest.raises(ConfigError, match="model.encoder must be one of table1, shallow"):
        load_config(None, ["model.encoder=deep"])
    with pytest.raises(ConfigError, match="fast_scnn keeps its own encoder"):
        load_config(None, ["model.name=fast_scnn", "model.encoder=shallow"])
    with pytest.raises(ConfigError, match="key=value"):
        parse_override("train.epochs")


def test_packaged_configs_resolve_and_load():
    for name in ("quickstart", "camvid_navseg", "camvid_enet", "cityscapes_navseg", "kitti_road_navseg",
                 "camvid_navseg_prune"):
        load_config(resolve_config_path(name))
    with pytest.raises(ConfigError, match="packaged configs"):
        resolve_config_path("nope")


def test_train_limit_takes_a_seeded_nested_subset(tmp_path):
    from navseg_keras.training.inputs import prepare_data

    def train_pairs(limit, seed=0):
        config = load_config(None, [f"data.dataset=synthetic:{tmp_path}", "data.synthetic_train=30",
                                    "data.synthetic_val=4", "data.input_size=64x32", f"data.train_limit={limit}",
                                    f"train.seed={seed}"])
        return prepare_data(config).train[0].pairs

    everything, ten, twenty = train_pairs(0), train_pairs(10), train_pairs(20)
    assert len(everything) == 30 and len(ten) == 10 and len(twenty) == 20
    assert set(ten) < set(twenty) < set(everything)
    assert train_pairs(10) == ten and train_pairs(10, seed=1) != ten
    with pytest.raises(ConfigError, match="data.train_limit=31 exceeds the 30 pairs of split 'train'"):
        train_pairs(31)
    with pytest.raises(ConfigError, match="data.train_limit must be 0"):
        load_config(None, ["data.train_limit=-2"])


def test_init_from_and_finetune_from_exclude_each_other():
    with pytest.raises(ConfigError, match="not both"):
        load_config(None, ["train.init_from=a.keras", "train.finetune_from=b.keras"])
    with pytest.raises(ConfigError, match="train.finetune_from does not combine with prune.enabled"):
        load_config(None, ["train.finetune_from=b.keras", "prune.enabled=true", "prune.epoch=1"])
