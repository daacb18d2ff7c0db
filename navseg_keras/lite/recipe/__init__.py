"""The recipe: one typed config for every command (train, evaluate, export, adapt), TensorFlow-free,
so a board reads it too. Dataclasses with defaults, YAML files over their ``base:``, ``--set a.b=c`` last.

Unknown keys are errors that name the key and the closest valid one. The resolved config is
written into the run directory, so every run can be reproduced from its folder.
"""

import dataclasses
import difflib
import math
import types
import typing
from pathlib import Path

import yaml

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.sizes import parse_size
from navseg_keras.lite.core.textfiles import parse_yaml, read_text, yaml_problem
from navseg_keras.lite.recipe.schema import (  # noqa: F401  (the schema, re-exported: one import for a recipe)
    ACTIVATIONS,
    CHOICES,
    DECODERS,
    ENCODERS,
    MIXES,
    MODEL_FAMILIES,
    MODEL_KEYS,
    RANGES,
    AugmentConfig,
    Config,
    ConfigError,
    DataConfig,
    DistillConfig,
    EvalConfig,
    ExportConfig,
    ModelConfig,
    PruneConfig,
    TrainConfig,
)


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
    import importlib.util

    installed = Path(__file__).resolve().parents[2] / "configs"  # a wheel: site-packages/navseg_keras/configs
    if installed.is_dir():
        return installed
    # An editable install maps the data package onto the checkout's configs/. (importlib.resources.files
    # gives a MultiplexedPath for it, whose str() is not a path: packaged names were not found from a wheel.)
    try:
        spec = importlib.util.find_spec("navseg_keras.configs")
    except ModuleNotFoundError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parents[3] / "configs"  # a checkout on sys.path without an install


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
                          "distill, export, eval), or leave --config out to train the quickstart")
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


def data_specs(value, config):
    """The datasets of an ``export.*_data`` or ``eval.datasets`` setting; null: ``data.dataset``, grouped."""
    from navseg_keras.lite.core.datasets import dataset_specs

    if value is None:
        return dataset_specs(config.data.dataset, config.data.ground_ids, config.data.void_ids)
    return dataset_specs(value)


def validate(config):
    from navseg_keras.lite.core.datasets import dataset_specs

    if config.model.name not in MODEL_KEYS:
        raise ConfigError(f"model.name must be one of {', '.join(MODEL_KEYS)}, got {config.model.name!r}")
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
        for value in (config.export.calib_data, config.export.verify_data, config.eval.datasets):
            if value is not None:
                dataset_specs(value)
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


def with_values(config, values):
    """A checked copy of ``config`` with the nested dict ``values`` merged over it (a command's own settings
    over a recipe: typed values, no text round trip)."""
    import copy

    merged = _merge(copy.deepcopy(config), values)
    validate(merged)
    return merged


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


def differences(saved, given, prefix=""):
    """The settings two :func:`comparable` dicts differ in, as ``"section.key: saved -> given"`` lines."""
    lines = []
    for key in sorted(set(saved) | set(given), key=str):
        a, b = saved.get(key), given.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            lines += differences(a, b, f"{prefix}{key}.")
        elif a != b:
            lines.append(f"{prefix}{key}: {a} -> {b}")
    return lines


def save_config(config, path):
    Path(path).write_text(yaml.safe_dump(to_dict(config), sort_keys=False))
