"""Run configuration: typed dataclasses with defaults, YAML overrides, ``--set a.b=c`` last.

Unknown keys are errors that name the key and the closest valid one. The resolved config is
written into the run directory, so every run can be reproduced from its folder.
"""

import dataclasses
import difflib
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from navseg_keras.data.augment import AugmentConfig
from navseg_keras.lite.cli import UserError, parse_size
from navseg_keras.lite.inputs import parse_yaml, read_text, yaml_problem

MIXES = ("balanced", "by_size")  # data.mix: how a list of datasets shares the batches


class ConfigError(UserError):
    """A config file or override that does not fit the schema."""


@dataclass
class ModelConfig:
    name: str = "navseg"  # a key of navseg_keras.model.builders.MODEL_BUILDERS
    width: int = 128
    internal_ratio: int = 4
    activation: str | None = None  # None: the model's own (navseg relu, ENet prelu); navseg and enet only
    dilated: bool = True  # navseg only
    decoder: str = "enet"  # navseg only: a key of builders.DECODERS (enet: Table 1; skip: lighter)
    encoder: str = "table1"  # navseg only: a key of builders.ENCODERS (table1: the paper's; shallow: lighter)


@dataclass
class DataConfig:
    # KIND:PATH (navseg_keras.lite.datasets), or a list of them or of {spec, name, ground_ids,
    # void_ids, weight} mappings: several datasets in one run, each scored on its own.
    dataset: str | list = "synthetic"
    mix: str = "balanced"  # a list's batches: balanced (each dataset an equal share) | by_size (its frames' share)
    train_split: str = "train"
    val_split: str = "val"
    input_size: str = "512x256"  # WIDTHxHEIGHT, multiples of 8
    ground_ids: list | None = None  # override a single dataset's grouping (a list's entries carry their own)
    void_ids: list | None = None
    skip_bad: bool = False
    synthetic_train: int = 300
    synthetic_val: int = 60
    train_limit: int = 0  # train on a seeded subset of this many pairs (train.seed); 0: all of them
    class_weights: str | list = "none"  # none | enet | [w_not_ground, w_ground]
    augment: AugmentConfig = field(default_factory=AugmentConfig)  # navseg_keras.data.augment


@dataclass
class PruneConfig:
    enabled: bool = False
    epoch: int = 0  # prune after this many epochs of training (0: prune the initial model)
    fraction: float = 0.5
    stages: list = field(default_factory=lambda: ["stage3"])
    method: str = "l1"  # l1 | random (the ablation's control)


@dataclass
class DistillConfig:
    teacher: str | None = None  # a .keras teacher, or before_prune (the run's own model, fine-tuning only)
    alpha: float = 0.5  # weight of the teacher's soft targets against the labels
    temperature: float = 2.0
    teacher_sees: str = "augmented"  # augmented (the student's frame) | clean (before the photometric augmentation)


@dataclass
class TrainConfig:
    epochs: int = 30
    batch_size: int = 8
    steps_per_epoch: int = 0  # 0: one pass over the training pairs; else this many batches (few-label runs)
    learning_rate: float = 1e-3
    lr_schedule: str = "cosine"  # constant | cosine | poly
    weight_decay: float = 0.0
    seed: int = 0
    run_dir: str = "runs/quickstart"
    init_from: str | None = None  # .keras model for transfer learning (weights by layer name)
    finetune_from: str | None = None  # .keras model to fine-tune as it is (its layout and weights; model.* unused)
    tensorboard: bool = True
    # layer-name prefixes kept fixed, e.g. [initial, stage2]: no gradients through them (faster steps)
    # and their batch norms in inference mode; for fine-tunes on a few frames
    freeze: list = field(default_factory=list)
    # false: no val split is scored, per epoch or at the end (a few-label fine-tune that scores itself,
    # as navseg-adapt does); best.keras is then the epoch of the best training ground IoU
    validate: bool = True
    distribution: str = "none"  # none | mirrored | multi_worker (TF_CONFIG; navseg_keras.training.distributed)


@dataclass
class Config:
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    prune: PruneConfig = field(default_factory=PruneConfig)
    distill: DistillConfig = field(default_factory=DistillConfig)


def _fields(cls):
    return {f.name: f for f in dataclasses.fields(cls)}


def _unknown_key(key, where, valid):
    close = difflib.get_close_matches(key, valid, n=1)
    hint = f"; did you mean {where}{close[0]!r}?" if close else f"; valid keys: {', '.join(sorted(valid))}"
    return ConfigError(f"unknown config key {where}{key!r}{hint}")


def _merge(obj, values, where=""):
    """Applies a nested dict of overrides onto a dataclass instance, strictly."""
    if not isinstance(values, dict):
        raise ConfigError(f"config section {where or 'root'} must be a mapping, got {values!r}")
    fields = _fields(type(obj))
    for key, value in values.items():
        if key not in fields:
            raise _unknown_key(key, where, list(fields))
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            _merge(current, value, f"{where}{key}.")
        else:
            setattr(obj, key, _coerce(fields[key].type, value, f"{where}{key}"))
    return obj


_TYPE_NAMES = {bool: "true or false", int: "a whole number", float: "a number", str: "text", list: "a list",
               type(None): "null"}


def _coerce(annotation, value, key):
    """Checks a value against its field's annotation (``int``, ``float | None``, ``str | list``).

    Whole numbers may stand for floats and YAML 1.1's ``1e-3`` (read as text) for a float; a
    bool is never a number and a string never a list.
    """
    allowed = typing.get_args(annotation) if isinstance(annotation, types.UnionType) else (annotation,)
    for kind in allowed:
        if kind is type(None) and value is None:
            return None
        if kind is bool and isinstance(value, bool):
            return value
        if isinstance(value, bool):
            continue
        if kind is int and isinstance(value, int):
            return value
        if kind is float and isinstance(value, (int, float)):
            return float(value)
        if kind is float and isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        if kind in (str, list) and isinstance(value, kind):
            return value
    expected = " or ".join(_TYPE_NAMES[k] for k in allowed)
    hint = ""
    if str in allowed and isinstance(value, (int, float)) and not isinstance(value, bool):
        hint = " (YAML reads 0x.. as hexadecimal and 1e3 as a number: quote the value, e.g. '512x256')"
    raise ConfigError(f"config key {key} expects {expected}, got {value!r}{hint}")


# Numeric ranges, checked when the config is read: (low, high, low inclusive, high inclusive).
RANGES = {
    "model.width": (1, 4096, True, True), "model.internal_ratio": (1, 64, True, True),
    "data.synthetic_train": (1, 100_000, True, True), "data.synthetic_val": (1, 100_000, True, True),
    "data.train_limit": (0, None, True, None), "train.epochs": (1, 100_000, True, True),
    "train.batch_size": (1, 4096, True, True), "train.steps_per_epoch": (0, None, True, None),
    "train.learning_rate": (0, None, False, None), "train.weight_decay": (0, 1, True, True),
    "train.seed": (0, 2**31 - 1, True, True), "prune.epoch": (0, None, True, None),
    "prune.fraction": (0, 1, False, False), "distill.alpha": (0, 1, True, True),
    "distill.temperature": (0, 100, False, True),
}
# Settings that take one of a few values; model.name, decoder and encoder come from their registries.
CHOICES = {
    "train.lr_schedule": ("constant", "cosine", "poly"),
    "train.distribution": ("none", "mirrored", "multi_worker"),
    "prune.method": ("l1", "random"),
    "distill.teacher_sees": ("augmented", "clean"),
    "data.mix": MIXES,
}
# What each model family reads from the model section; any other key must keep its default.
MODEL_KEYS = {"navseg": ("width", "internal_ratio", "activation", "dilated", "decoder", "encoder"),
              "enet": ("width", "internal_ratio", "activation"),
              "navseg_v2": ("width", "internal_ratio", "activation")}


def _in_range(value, low, high, low_in, high_in):
    if isinstance(value, float) and not math.isfinite(value):
        return False
    above = value >= low if low_in else value > low
    below = high is None or (value <= high if high_in else value < high)
    return above and below


def _check_ranges(config):
    for dotted, (low, high, low_in, high_in) in RANGES.items():
        section, key = dotted.split(".")
        value = getattr(getattr(config, section), key)
        if not _in_range(value, low, high, low_in, high_in):
            span = f"{'[' if low_in else '('}{low}, {'' if high is None else high}{']' if high_in else ')'}"
            raise ConfigError(f"{dotted}={value} is out of range; allowed: {span.replace(', )', ', ∞)')}")
    for dotted, allowed in CHOICES.items():
        section, key = dotted.split(".")
        value = getattr(getattr(config, section), key)
        if value not in allowed:
            raise ConfigError(f"{dotted} must be one of {', '.join(allowed)}, got {value!r}")


def _check_model_keys(config):
    """Refuses model keys the chosen model would ignore (the peers read none of them)."""
    from navseg_keras.model.layers.common import ACTIVATIONS

    m, defaults = config.model, ModelConfig()
    used = MODEL_KEYS.get(m.name, ())
    for key in MODEL_KEYS["navseg"]:
        if key not in used and getattr(m, key) != getattr(defaults, key):
            raise ConfigError(f"model.{key}={getattr(m, key)} is not used by model.name={m.name} (it reads "
                              f"{', '.join(f'model.{k}' for k in used) or 'no model keys'}); remove the key")
    if m.activation is not None and m.activation not in ACTIVATIONS:
        raise ConfigError(f"model.activation must be one of {', '.join(ACTIVATIONS)}, got {m.activation!r}")
    stages = config.prune.stages
    if not stages or any(not isinstance(stage, str) for stage in stages):
        raise ConfigError(f"prune.stages must be a non-empty list of stage names such as [stage3], got {stages!r}")


def parse_override(text):
    """``a.b=c`` into a nested dict, with ``c`` read as YAML (numbers, lists, booleans)."""
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set expects key=value such as train.epochs=5, got {text!r}")
    try:
        value = yaml.safe_load(raw) if raw else ""
    except yaml.YAMLError as error:
        raise ConfigError(f"--set {text}: the value is not valid YAML ({yaml_problem(error)}); quote it") from None
    nested = value
    for part in reversed(key.split(".")):
        nested = {part: nested}
    return nested


def packaged_configs():
    """The folder of the shipped configs: the repository's configs/, installed as navseg_keras.configs."""
    from importlib.resources import files

    try:
        return Path(str(files("navseg_keras.configs")))
    except ModuleNotFoundError:  # a checkout on sys.path without an install
        return Path(__file__).resolve().parents[2] / "configs"


def resolve_config_path(name_or_path):
    """A config file path, or the name of a packaged config (``quickstart``, ``camvid_navseg``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    packaged = packaged_configs() / f"{path.stem}.yaml"
    if path.parent == Path(".") and packaged.exists():
        return packaged
    known = ", ".join(sorted(p.stem for p in packaged_configs().glob("*.yaml")))
    raise ConfigError(f"config file not found: {name_or_path} (packaged configs: {known})")


def _read_yaml(path, chain=()):
    """A config file's values, with the file its ``base:`` key names merged under them first.

    ``base`` is a shipped config's name or a path relative to the file, or a list of them merged in
    order, so a recipe states only what it changes (the datasets of the general mix are listed
    once, in general_data.yaml; a leave-one-domain-out recipe is a general recipe over a data file).
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"config file not found: {path}")
    if path.resolve() in chain:
        raise ConfigError(f"{path}: its base: chain comes back to itself")
    values = parse_yaml(read_text(path, "--config"), "--config", path)
    if values is None:
        raise ConfigError(f"{path} is empty; give at least one section (model, data, train, prune, "
                          "distill), or leave --config out to train the quickstart")
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: expected sections (model, data, ...), got {str(values)[:60]!r}")
    base = values.pop("base", None)
    if base is None:
        return [values]
    bases = [base] if isinstance(base, str) else base
    if not isinstance(bases, list) or not bases or not all(isinstance(b, str) for b in bases):
        raise ConfigError(f"{path}: base must name a config or a list of configs, got {base!r}")
    layers = []
    for name in bases:
        base_path = path.parent / name if (path.parent / name).is_file() else resolve_config_path(name)
        layers += _read_yaml(base_path, (*chain, path.resolve()))
    return [*layers, values]


def load_config(path=None, overrides=()):
    """Defaults, then the YAML file at ``path`` (over its ``base:``, if any), then each ``a.b=c`` override."""
    config = Config()
    if path is not None:
        for values in _read_yaml(path):
            _merge(config, values)
    for text in overrides:
        _merge(config, parse_override(text))
    validate(config)
    return config


def validate(config):
    from navseg_keras.lite.datasets import dataset_specs
    from navseg_keras.model.builders import DECODERS, ENCODERS, MODEL_BUILDERS

    if config.model.name not in MODEL_BUILDERS:
        raise ConfigError(f"model.name must be one of {', '.join(MODEL_BUILDERS)}, got {config.model.name!r}")
    if config.model.decoder not in DECODERS:
        raise ConfigError(f"model.decoder must be one of {', '.join(DECODERS)}, got {config.model.decoder!r}")
    if config.model.encoder not in ENCODERS:
        raise ConfigError(f"model.encoder must be one of {', '.join(ENCODERS)}, got {config.model.encoder!r}")
    _check_ranges(config)
    _check_model_keys(config)
    if not str(config.train.run_dir).strip():
        raise ConfigError("train.run_dir is empty: the run's config, checkpoints and lock would land in the current "
                          "folder; name a folder, e.g. train.run_dir=runs/my_run")
    if config.prune.enabled and config.model.name != "navseg":
        raise ConfigError(f"prune.enabled prunes navseg's factorized stages; model.name={config.model.name} has none")
    try:
        parse_size(config.data.input_size, "data.input_size")
        specs = dataset_specs(config.data.dataset, config.data.ground_ids, config.data.void_ids)
        config.data.augment.check()
    except (UserError, ValueError) as error:
        raise ConfigError(str(error)) from None
    if len(specs) > 1 and config.train.distribution == "multi_worker":
        raise ConfigError("a list of datasets does not combine with train.distribution=multi_worker yet; train "
                          "the mix with none or mirrored")
    if config.train.init_from and config.train.finetune_from:
        raise ConfigError("give train.init_from (weights into the model.* layout) or train.finetune_from (the "
                          "model as it is), not both")
    if config.train.finetune_from and config.prune.enabled:
        raise ConfigError("train.finetune_from does not combine with prune.enabled; prune in a run of its own")
    weights = config.data.class_weights
    if not (weights in ("none", "enet") or (isinstance(weights, list) and len(weights) == 2 and all(
            isinstance(w, (int, float)) and not isinstance(w, bool) and w > 0 for w in weights))):
        raise ConfigError(f"data.class_weights must be none, enet or two positive numbers, got {weights!r}")
    if config.prune.enabled and config.prune.epoch >= config.train.epochs:
        raise ConfigError(f"prune.epoch ({config.prune.epoch}) must be below train.epochs "
                          f"({config.train.epochs}) to leave epochs for fine-tuning")
    if config.train.distribution == "multi_worker" and config.prune.enabled:
        raise ConfigError("prune.enabled does not combine with train.distribution=multi_worker; train on "
                          "several machines, then prune and fine-tune with none or mirrored")
    d = config.distill
    if d.teacher and config.train.distribution == "multi_worker":
        raise ConfigError("distill.teacher does not combine with train.distribution=multi_worker; distill "
                          "with none or mirrored")
    if d.teacher == "before_prune" and not config.prune.enabled:
        raise ConfigError("distill.teacher=before_prune needs prune.enabled=true (it distills the model "
                          "before pruning into the pruned one); give a .keras teacher instead")
    if config.prune.enabled and not config.train.validate:
        raise ConfigError("train.validate=false does not combine with prune.enabled (the prune report scores the "
                          "model before and after pruning on the val split)")
    if not (isinstance(config.train.freeze, list) and all(isinstance(n, str) and n for n in config.train.freeze)):
        raise ConfigError(f"train.freeze must be a list of layer-name prefixes, e.g. [initial, stage2]; got "
                          f"{config.train.freeze!r}")
    if config.train.freeze and (config.prune.enabled or config.train.distribution == "multi_worker"):
        raise ConfigError("train.freeze does not combine with prune.enabled or train.distribution=multi_worker; "
                          "freeze in a plain fine-tune")
    if config.train.distribution == "multi_worker" and not config.train.validate:
        raise ConfigError("train.validate=false does not combine with train.distribution=multi_worker (it scores "
                          "every epoch); train with none or mirrored")
    if config.train.distribution == "multi_worker" and (config.train.init_from or config.train.finetune_from
                                                         or config.train.tensorboard):
        raise ConfigError("train.distribution=multi_worker does not read train.init_from, train.finetune_from or "
                          "train.tensorboard; set them to null / false, or train with none or mirrored")


def from_dict(values):
    """A config from a saved ``config.yaml`` dict; sections it lacks (older runs) take defaults."""
    return _merge(Config(), values)


def to_dict(config):
    return dataclasses.asdict(config)


# Keys that may change between calls on one run folder: extending the epochs, moving the folder.
RESUMABLE_CHANGES = (("train", "epochs"), ("train", "init_from"), ("train", "finetune_from"), ("train", "run_dir"))


def comparable(config):
    """The config as a dict without the keys a resumed run may change (``RESUMABLE_CHANGES``)."""
    values = to_dict(config)
    for section, key in RESUMABLE_CHANGES:
        values[section].pop(key, None)
    return values


def save_config(config, path):
    Path(path).write_text(yaml.safe_dump(to_dict(config), sort_keys=False))
