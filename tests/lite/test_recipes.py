"""Every shipped recipe loads in the base install (no TensorFlow) and gives evaluate its datasets and
export its calibration data: the one loader every command reads --config through."""

import argparse

import pytest
from conftest import REPO

from navseg_keras.lite.recipe import data_specs, load_config, resolve_config_path

CONFIGS = sorted((REPO / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_shipped_recipe_gives_evaluate_and_export_their_data(path):
    recipe = load_config(resolve_config_path(path.stem))
    evaluated = data_specs(recipe.eval.datasets, recipe)
    calibrated = data_specs(recipe.export.calib_data, recipe)
    assert evaluated and [d.spec for d in calibrated] == [d.spec for d in evaluated]
    if path.stem.startswith("general_without_"):  # a left-out domain is neither calibrated nor trained on
        left_out = path.stem.split("_")[2]
        assert not any(left_out in d.spec for d in calibrated), path.stem
        assert recipe.export.calib_n == 240
    # evaluate's --datasets-from reads the same recipe, base: and all
    from navseg_keras.evaluate import datasets_from_config

    assert [d.name for d in datasets_from_config(path)] == [d.name for d in evaluated]


def test_a_recipe_set_needs_a_config_and_a_wrong_value_is_named():
    from navseg_keras.lite.cli import load_recipe
    from navseg_keras.lite.core.errors import UserError

    with pytest.raises(UserError, match="--set overrides a recipe's keys: give --config NAME too"):
        load_recipe(argparse.Namespace(config=None, set=["export.calib_n=5"]))
    with pytest.raises(UserError, match=r"export.calib_n=0 is out of range"):
        load_recipe(argparse.Namespace(config="general_data", set=["export.calib_n=0"]))
    assert load_recipe(argparse.Namespace(config=None, set=[])) is None


def test_the_settings_two_configs_differ_in_are_named_with_both_values():
    from navseg_keras.lite.recipe import comparable, differences, load_config

    # train.epochs is not compared: a larger one extends a run (RESUMABLE_CHANGES)
    saved = comparable(load_config(None, ["train.seed=0", "data.augment.enabled=true"]))
    given = comparable(load_config(None, ["train.seed=1", "data.augment.enabled=false"]))
    assert differences(saved, saved) == []
    assert differences(saved, given) == ["data.augment.enabled: True -> False", "train.seed: 0 -> 1"]
    assert differences({"a": 1}, {"b": 2}) == ["a: 1 -> None", "b: None -> 2"]
