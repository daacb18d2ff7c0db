"""Config: defaults, YAML overrides, strict keys, --set last."""

import json
from pathlib import Path

import pytest

from navseg_keras.lite.recipe import (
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
    with pytest.raises(ConfigError, match="train.epochs expects a whole number"):
        load_config(None, ["train.epochs=many"])
    with pytest.raises(ConfigError, match="lr_schedule"):
        load_config(None, ["train.lr_schedule=step"])
    with pytest.raises(ConfigError, match="model.decoder must be one of enet, skip"):
        load_config(None, ["model.decoder=unet"])
    with pytest.raises(ConfigError, match="prune.enabled prunes navseg's factorized stages"):
        load_config(None, ["model.name=fast_scnn", "prune.enabled=true", "prune.epoch=1"])
    with pytest.raises(ConfigError, match="model.decoder=skip is not used by model.name=enet"):
        load_config(None, ["model.name=enet", "model.decoder=skip"])
    with pytest.raises(ConfigError, match="model.encoder must be one of table1, shallow"):
        load_config(None, ["model.encoder=deep"])
    with pytest.raises(ConfigError, match="model.encoder=shallow is not used by model.name=fast_scnn"):
        load_config(None, ["model.name=fast_scnn", "model.encoder=shallow"])
    with pytest.raises(ConfigError, match="key=value"):
        parse_override("train.epochs")
    with pytest.raises(ConfigError, match="train.freeze does not combine with prune.enabled"):
        load_config(None, ["train.freeze=[stage2]", "prune.enabled=true", "prune.epoch=1", "train.epochs=2"])
    with pytest.raises(ConfigError, match="train.freeze expects a list"):
        load_config(None, ["train.freeze=stage2"])
    with pytest.raises(ConfigError, match="train.validate=false does not combine with prune.enabled"):
        load_config(None, ["train.validate=false", "prune.enabled=true", "prune.epoch=1", "train.epochs=2"])
    with pytest.raises(ConfigError, match="train.validate=false does not combine with train.distribution=multi_worker"):
        load_config(None, ["train.validate=false", "train.distribution=multi_worker", "train.tensorboard=false"])


def test_packaged_configs_resolve_and_load():
    for name in ("quickstart", "camvid_navseg", "camvid_enet", "cityscapes_navseg", "kitti_road_navseg",
                 "camvid_navseg_prune", "camvid512_enet", "camvid512_navseg128", "camvid512_navseg_pruned",
                 "camvid512_navseg_skip_pruned"):
        load_config(resolve_config_path(name))
    with pytest.raises(ConfigError, match="packaged configs"):
        resolve_config_path("nope")


def test_base_configs_merge_in_order_under_the_file(tmp_path):
    (tmp_path / "data.yaml").write_text("data:\n  input_size: 64x32\n  ground_ids: [1]\n")
    (tmp_path / "recipe.yaml").write_text("train:\n  epochs: 3\ndata:\n  input_size: 128x64\n")
    (tmp_path / "run.yaml").write_text("base: [recipe.yaml, data.yaml]\ntrain:\n  epochs: 5\n")
    config = load_config(tmp_path / "run.yaml")
    assert config.data.input_size == "64x32" and config.data.ground_ids == [1] and config.train.epochs == 5
    (tmp_path / "loop.yaml").write_text("base: [data.yaml, loop.yaml]\n")
    with pytest.raises(ConfigError, match="loop.yaml: its base: chain comes back to itself"):
        load_config(tmp_path / "loop.yaml")
    (tmp_path / "bad.yaml").write_text("base: []\n")
    with pytest.raises(ConfigError, match="bad.yaml: base must name a config or a list of configs"):
        load_config(tmp_path / "bad.yaml")


@pytest.mark.parametrize("left_out, kept", [("dhcn", {"camvid", "lums_campus"}),
                                            ("lums", {"camvid", "dhcn_indoor"})])
def test_leave_one_domain_out_recipes_are_the_general_ones_on_two_datasets(left_out, kept):
    from navseg_keras.lite.core.datasets import dataset_specs

    general = load_config(resolve_config_path("general_navseg_pruned"))
    loo = load_config(resolve_config_path(f"general_without_{left_out}_navseg_pruned"))
    specs = dataset_specs(loo.data.dataset, loo.data.ground_ids, loo.data.void_ids)
    assert {spec.name for spec in specs} == kept
    assert f"without_{left_out}/" in loo.train.run_dir
    # the general recipe's start: the CamVid navseg_pruned, which never saw this domain
    assert loo.train.finetune_from == general.train.finetune_from and loo.train.init_from is None
    assert (loo.train.epochs, loo.train.learning_rate, loo.data.input_size, loo.prune, loo.data.augment) == \
        (general.train.epochs, general.train.learning_rate, general.data.input_size, general.prune,
         general.data.augment)


def test_leaving_camvid_out_starts_from_no_model_that_saw_camvid():
    from navseg_keras.lite.core.datasets import dataset_specs

    general = load_config(resolve_config_path("general_navseg_pruned"))
    camvid_pruned = load_config(resolve_config_path("camvid512_navseg_pruned"))
    steps = [load_config(resolve_config_path(f"general_without_camvid_{step}"))
             for step in ("navseg128", "navseg_pruned", "navseg_pruned_512")]
    assert steps[0].train.init_from is None and steps[0].train.finetune_from is None
    for loo in steps:
        specs = dataset_specs(loo.data.dataset, loo.data.ground_ids, loo.data.void_ids)
        assert {spec.name for spec in specs} == {"lums_campus", "dhcn_indoor"}
        for parent in (loo.train.init_from, loo.train.finetune_from):
            assert parent is None or "without_camvid/" in parent
        assert loo.data.augment == general.data.augment
    # the general recipe prunes on CamVid (its start, saved_models/navseg_pruned); this row prunes the same way
    assert steps[1].prune == camvid_pruned.prune and steps[-1].data.input_size == general.data.input_size


def test_every_shipped_model_names_the_config_it_was_trained_with():
    """Each card in saved_models/ names a configs/ file that loads, at the model's own input size."""
    import re
    import zipfile

    from navseg_keras.lite.core.sizes import parse_size

    repo = Path(__file__).resolve().parents[1]
    cards = sorted(p for p in (repo / "saved_models").glob("*.md") if p.name != "README.md")
    assert len(cards) >= 5
    for card in cards:
        names = re.findall(r"^- Config: `configs/(\w+)\.yaml`", card.read_text(), re.MULTILINE)
        assert len(names) == 1, f"{card.name} names no configs/ file on a '- Config:' line"
        config = load_config(resolve_config_path(names[0]))
        # the input size from the .keras archive's config.json: no model needs building for it
        layers = json.loads(zipfile.ZipFile(card.with_suffix(".keras")).read("config.json"))["config"]["layers"]
        shape = next(layer["config"]["batch_shape"] for layer in layers if layer["class_name"] == "InputLayer")
        assert tuple(shape[1:3]) == parse_size(config.data.input_size), card.name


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
    with pytest.raises(ConfigError, match="data.train_limit=31 exceeds the 30 pairs of dataset synthetic split .train."):
        train_pairs(31)
    with pytest.raises(ConfigError, match=r"data.train_limit=-2 is out of range"):
        load_config(None, ["data.train_limit=-2"])


def test_init_from_and_finetune_from_exclude_each_other():
    with pytest.raises(ConfigError, match="not both"):
        load_config(None, ["train.init_from=a.keras", "train.finetune_from=b.keras"])
    with pytest.raises(ConfigError, match="train.finetune_from does not combine with prune.enabled"):
        load_config(None, ["train.finetune_from=b.keras", "prune.enabled=true", "prune.epoch=1"])


@pytest.mark.parametrize("override, message", [
    ("model.width=0", r"model.width=0 is out of range; allowed: \[1, 4096\]"),
    ("model.width=-8", "model.width=-8 is out of range"),
    ("model.internal_ratio=0", "model.internal_ratio=0 is out of range"),
    ("train.learning_rate=0", r"train.learning_rate=0.0 is out of range; allowed: \(0, ∞\)"),
    ("train.learning_rate=-1e-3", "train.learning_rate=-0.001 is out of range"),
    ("train.learning_rate=.nan", "train.learning_rate=nan is out of range"),
    ("train.seed=-1", "train.seed=-1 is out of range"),
    ("train.weight_decay=-0.1", "train.weight_decay=-0.1 is out of range"),
    ("data.synthetic_train=0", "data.synthetic_train=0 is out of range"),
    ("data.train_limit=-3", "data.train_limit=-3 is out of range"),
    ("train.steps_per_epoch=-1", "train.steps_per_epoch=-1 is out of range"),
    ("prune.fraction=1.5", r"prune.fraction=1.5 is out of range; allowed: \(0, 1\)"),
    ("distill.alpha=2", "distill.alpha=2.0 is out of range"),
    ("distill.temperature=0", "distill.temperature=0.0 is out of range"),
    ("prune.method=l2", "prune.method must be one of l1, random"),
    ("model.activation=gelu", "model.activation must be one of relu, prelu"),
    ("prune.stages=stage3", "config key prune.stages expects a list, got 'stage3'"),
    ("prune.stages=[]", "prune.stages must be a non-empty list"),
    ("data.ground_ids=3", r"config key data.ground_ids expects a list or null, got 3"),
    ("data.ground_ids=[3, 300]", "label ids are 0-255"),
    ("data.void_ids=['a']", "list of label ids"),
    ("data.skip_bad=1", "config key data.skip_bad expects true or false, got 1"),
    ("data.augment.flip=yes please", "expects true or false"),
    ("train.epochs=true", "config key train.epochs expects a whole number, got True"),
    ("train.batch_size=2.5", "config key train.batch_size expects a whole number, got 2.5"),
    ("train.learning_rate=fast", "config key train.learning_rate expects a number, got 'fast'"),
    ("data.class_weights=[1, -2]", "two positive numbers"),
    ("data.augment.aspect_jitter=0.9", r"data.augment.aspect_jitter must be in \[0, 0.5\]"),
    ("train.init_from=[a]", "config key train.init_from expects text or null"),
])
def test_settings_are_typed_and_ranged_when_read(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, [override])


@pytest.mark.parametrize("overrides, message", [
    (["model.name=enet", "model.dilated=false"], "model.dilated=False is not used by model.name=enet"),
    (["model.name=enet", "model.decoder=skip"], "model.decoder=skip is not used by model.name=enet"),
    (["model.name=fast_scnn", "model.width=64"], r"model.width=64 is not used by model.name=fast_scnn \(it reads "
                                                 r"no model keys\)"),
    (["model.name=lraspp_mobilenetv3_small", "model.activation=relu"], "model.activation=relu is not used"),
    (["train.distribution=multi_worker", "train.init_from=x.keras", "train.tensorboard=false"],
     "multi_worker does not read train.init_from"),
    (["train.distribution=multi_worker"], "multi_worker does not read"),
])
def test_settings_a_model_or_path_would_ignore_are_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, overrides)


def test_enet_reads_its_activation():
    from navseg_keras.model.builders import build_from_config

    prelu = build_from_config(load_config(None, ["model.name=enet"]).model, (32, 64))
    relu = build_from_config(load_config(None, ["model.name=enet", "model.activation=relu"]).model, (32, 64))
    assert prelu.count_params() > relu.count_params()  # PReLU slopes are parameters


def test_the_recipe_names_every_model_family_the_builders_build_and_reads_without_tensorflow():
    """The schema lists each family, decoder, encoder and activation once (TensorFlow-free); the
    builders build exactly those, and a recipe loads without importing TensorFlow."""
    import subprocess
    import sys

    from navseg_keras.lite import recipe
    from navseg_keras.model.builders import DECODERS, ENCODERS, MODEL_BUILDERS

    assert set(recipe.MODEL_FAMILIES) == set(MODEL_BUILDERS)
    assert set(recipe.DECODERS) == set(DECODERS) and set(recipe.ENCODERS) == set(ENCODERS)
    script = ("import sys; from navseg_keras.lite.recipe import load_config, resolve_config_path; "
              "c = load_config(resolve_config_path('general_without_dhcn_navseg_pruned')); "
              "assert c.data.augment.vignette_probability == 0.3 and c.export.calib_n == 240, c.export; "
              "assert 'tensorflow' not in sys.modules and 'keras' not in sys.modules, 'TensorFlow imported'")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


def test_a_new_model_family_is_one_module_and_one_registry_line(tmp_path):
    """A family in a module of its own, named by one MODEL_FAMILIES line: a recipe takes its model.name
    and its key, and the builders build it (in a fresh process, as the registry is read at import)."""
    import subprocess
    import sys

    (tmp_path / "tiny_family.py").write_text(
        "from navseg_keras.tfkeras import keras\n"
        "def build_tiny(input_shape, num_classes=2, width=8):\n"
        "    inputs = keras.Input(input_shape)\n"
        "    hidden = keras.layers.Conv2D(width, 3, padding='same')(inputs)\n"
        "    return keras.Model(inputs, keras.layers.Conv2D(num_classes, 1)(hidden))\n")
    script = ("from navseg_keras.lite.recipe import schema as recipe_schema\n"
              "recipe_schema.MODEL_FAMILIES['tiny'] = ('tiny_family:build_tiny', ('width',))\n"
              "recipe_schema.MODEL_KEYS['tiny'] = ('width',)\n"
              "from navseg_keras.lite.recipe import load_config\n"
              "from navseg_keras.model.builders import build_from_config\n"
              "c = load_config(None, ['model.name=tiny', 'model.width=4', 'data.input_size=64x32'])\n"
              "model = build_from_config(c.model, (32, 64))\n"
              "assert model.layers[1].filters == 4 and model.output_shape == (None, 32, 64, 2), model.output_shape\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)})
    assert done.returncode == 0, done.stderr[-2000:]
