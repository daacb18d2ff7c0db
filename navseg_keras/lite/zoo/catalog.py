"""The shipped models as data: ``saved_models/zoo.yaml`` names each model's files, config, data and
licence, purpose, size and scores (with the evaluation that printed them), and everything a reader
sees of the zoo is rendered from it: each model card and saved_models/README.md (``render_card``,
``render_index``; the README's model table and docs/reports/generalization.md: ``zoo_report``). The ship step (experiments/ship.py) is
the one writer; ``navseg zoo`` lists it and ``navseg zoo --check`` says whether the files on disk
agree with it.

Scores are ``{quant: {dataset: {metric: value}}}``. A model of evaluation ``camvid`` states Table 2's
five columns on CamVid val; one of evaluation ``general`` states ground IoU on the general mix's
three val splits; both are scored at the labels' resolution (``navseg_keras.evaluate.rescore``
reruns either on a file).
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

from navseg_keras.lite.core.errors import UserError

TOLERANCE = 0.002  # ground IoU a re-measured score may move from its card (runtimes and CPUs round apart)
ZOO_FILE = "zoo.yaml"
QUANTS = {"fp32": "fp32 `.keras`", "int8": "int8 `.tflite`"}  # the score rows of a card, in order
CAMVID_METRICS = ("recall", "precision", "accuracy", "ground_iou", "mean_iou")
# evaluation: (its val splits, the metrics a card shows, the validation heading)
EVALUATIONS = {
    "camvid": (("camvid",), CAMVID_METRICS, "CamVid val, 101 frames, scored at the labels' 480x360"),
    "general": (("camvid", "lums_campus", "dhcn_indoor"), ("ground_iou",),
                "each dataset's val split, scored at its labels' resolution; ground IoU"),
}
METRIC_TITLES = {"recall": "recall", "precision": "precision", "accuracy": "accuracy", "ground_iou": "ground IoU",
                 "mean_iou": "mean IoU"}
PURPOSES = {
    "recommended": "use it on a robot (the README's model table says which for which need)",
    "paper reproduction": "the paper's networks as its Table 1 and Table 2 describe them, trained on CamVid",
    "peer comparison": "a light peer on the same data and schedule, to compare and pick on one harness "
                       "(bench/pareto.py)",
    "research control": "a comparison that isolates one choice; not meant for a robot",
    "measurement": "an estimate of a site the recipe never saw (leave-one-domain-out), and a parent to measure "
                   "adaptation with; use the general model on a robot",
}
# The fields of an entry, in the order zoo.yaml lists them (a Model or a Dataset has each, but the key).
MODEL_KEYS_ORDER = ("name", "title", "purpose", "files", "input_size", "parameters", "trainable_parameters", "gmacs",
                    "data", "unseen", "config", "reproduce", "about", "use", "evaluation", "scores")
DATASET_KEYS_ORDER = ("title", "source", "licence", "restricts", "what", "ground", "train_frames", "val_frames")
MODEL_KEYS, DATASET_KEYS = set(MODEL_KEYS_ORDER), set(DATASET_KEYS_ORDER)


@dataclass
class Dataset:
    key: str
    title: str  # its name in tables
    source: str  # who made it, the release
    licence: str
    restricts: str  # what the licence asks of a model that learned from it
    what: str
    ground: str  # which label values are ground
    train_frames: int
    val_frames: int


@dataclass
class Model:
    name: str
    title: str
    purpose: str
    files: list
    input_size: str
    parameters: int
    gmacs: float
    data: list  # dataset keys it learned from, directly or through the model it started from
    config: str
    reproduce: str
    about: str
    use: str
    evaluation: str
    scores: dict
    trainable_parameters: int | None = None
    unseen: list = field(default_factory=list)  # datasets left out on purpose (leave-one-domain-out)

    def int8_file(self):
        return next(f for f in self.files if f.endswith("_int8.tflite"))


@dataclass
class Zoo:
    datasets: dict
    models: list
    path: Path | None = None

    def model(self, name):
        for model in self.models:
            if model.name == name:
                return model
        raise UserError(f"{self.path}: no model {name!r}; the zoo has {', '.join(m.name for m in self.models)}")

    def folder(self):
        return self.path.parent if self.path else None


def _require(mapping, keys, where, optional=()):
    missing = sorted(set(keys) - set(optional) - set(mapping))
    unknown = sorted(set(mapping) - set(keys))
    if missing:
        raise UserError(f"{where}: missing {', '.join(missing)}")
    if unknown:
        raise UserError(f"{where}: unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(keys))}")


def _model(entry, datasets, where):
    if not isinstance(entry, dict):
        raise UserError(f"{where}: expected a mapping of a model's fields, got {type(entry).__name__}")
    _require(entry, MODEL_KEYS, where, optional=("trainable_parameters", "unseen"))
    model = Model(**entry)
    where = f"{where} ({model.name})"
    if model.purpose not in PURPOSES:
        raise UserError(f"{where}: purpose {model.purpose!r}; expected one of {', '.join(PURPOSES)}")
    if model.evaluation not in EVALUATIONS:
        raise UserError(f"{where}: evaluation {model.evaluation!r}; expected one of {', '.join(EVALUATIONS)}")
    for key in [*model.data, *model.unseen]:
        if key not in datasets:
            raise UserError(f"{where}: dataset {key!r} is not under datasets: ({', '.join(datasets)})")
    if not any(f.endswith("_int8.tflite") for f in model.files):
        raise UserError(f"{where}: no *_int8.tflite among its files; every shipped model has one")
    splits, metrics, _ = EVALUATIONS[model.evaluation]
    for quant in QUANTS:
        for split in splits:
            for metric in metrics:
                value = model.scores.get(quant, {}).get(split, {}).get(metric)
                if not isinstance(value, (int, float)) or not 0 <= value <= 1 or math.isnan(value):
                    raise UserError(f"{where}: scores.{quant}.{split}.{metric} must be a number in [0, 1], "
                                    f"got {value!r}")
    return model


def parse_model(entry, zoo, where):
    """One model's entry (a staged candidate) checked against ``zoo``'s datasets."""
    return _model(entry, zoo.datasets, where)


def parse_zoo(data, path=None):
    """A :class:`Zoo` from the parsed YAML ``data``; one-line errors name ``path`` and the field."""
    where = str(path or ZOO_FILE)
    if not isinstance(data, dict) or not isinstance(data.get("datasets"), dict) or \
            not isinstance(data.get("models"), list):
        raise UserError(f"{where}: expected a mapping with datasets: (a mapping) and models: (a list)")
    datasets = {}
    for key, entry in data["datasets"].items():
        if not isinstance(entry, dict):
            raise UserError(f"{where}: datasets.{key}: expected a mapping")
        _require(entry, DATASET_KEYS, f"{where}: datasets.{key}")
        datasets[key] = Dataset(key=key, **entry)
    models = [_model(entry, datasets, f"{where}: models[{i}]") for i, entry in enumerate(data["models"])]
    names = [m.name for m in models]
    if len(set(names)) != len(names):
        raise UserError(f"{where}: a model is listed twice: {sorted({n for n in names if names.count(n) > 1})}")
    return Zoo(datasets, models, Path(path) if path else None)


def load_zoo(path):
    """``saved_models/zoo.yaml`` (or a folder holding it) as a :class:`Zoo`."""
    from navseg_keras.lite.core.textfiles import read_yaml

    path = Path(path)
    if path.is_dir():
        path = path / ZOO_FILE
    return parse_zoo(read_yaml(path, "the zoo"), path)


def dump_zoo(zoo):
    """The YAML text of ``zoo``, in the order it lists things (what the ship step writes)."""
    import yaml

    data = {"datasets": {k: {f: getattr(d, f) for f in DATASET_KEYS_ORDER} for k, d in zoo.datasets.items()},
            "models": [model_dict(m) for m in zoo.models]}
    header = ("# The shipped models as data: experiments/ship.py writes this file and renders every card and\n"
              "# saved_models/README.md from it (navseg_keras/lite/zoo/catalog.py); edit a model by shipping it again.\n")
    return header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


def model_dict(model):
    out = {key: getattr(model, key) for key in MODEL_KEYS_ORDER}
    if out["trainable_parameters"] is None:
        del out["trainable_parameters"]
    if not out["unseen"]:
        del out["unseen"]
    return out


def with_model(zoo, model):
    """``zoo`` with ``model`` replacing the one of its name, or added at the end."""
    models = [model if m.name == model.name else m for m in zoo.models]
    if model.name not in [m.name for m in zoo.models]:
        models.append(model)
    return Zoo(zoo.datasets, models, zoo.path)


def card_scores(model):
    """``(evaluation, {key: score})`` a card states for its int8 file, in the keys
    ``navseg_keras.evaluate.rescore`` returns: ``camvid:<metric>`` for Table 2's five columns on
    CamVid val, ``<dataset>`` for ground IoU on the general mix's val splits."""
    int8 = model.scores["int8"]
    if model.evaluation == "camvid":
        return "camvid", {f"camvid:{metric}": int8["camvid"][metric] for metric in CAMVID_METRICS}
    return "general", {split: int8[split]["ground_iou"] for split in EVALUATIONS["general"][0]}


def other_scores(model):
    """``{dataset: int8 ground IoU}`` a CamVid card also states on the general mix's other val splits
    (re-measured by the ``general`` evaluation); empty for a general card."""
    if model.evaluation == "general":
        return {}
    int8 = model.scores["int8"]
    return {s: int8[s]["ground_iou"] for s in EVALUATIONS["general"][0] if s != "camvid" and s in int8}


def evaluation_args(kind, repo, shared):
    """``navseg evaluate``'s data arguments for an evaluation of ``kind``."""
    if kind == "camvid":
        return ["--data", f"camvid:{Path(shared) / 'datasets' / 'camvid'}"]
    return ["--datasets-from", str(Path(repo) / "configs" / "general_data.yaml")]


def evaluation_command(model):
    """The command that prints the int8 row of ``model``'s card."""
    data = ("--data camvid:../shared/datasets/camvid" if model.evaluation == "camvid"
            else "--datasets-from configs/general_data.yaml")
    return f"navseg evaluate --model saved_models/{model.int8_file()} {data} --split val --backend litert"


def differences(stated, measured):
    """``[(key, stated, measured)]`` where they differ by more than :data:`TOLERANCE`."""
    return [(name, value, measured.get(name)) for name, value in stated.items()
            if measured.get(name) is None or abs(measured[name] - value) > TOLERANCE]


def licence_terms(zoo, model):
    """One sentence: the most restrictive terms of the data ``model`` learned from, and the attributions."""
    datasets = [zoo.datasets[key] for key in model.data]
    restricted = [d for d in datasets if d.restricts != "attribution"]
    attributed = [d for d in datasets if d.restricts == "attribution"]
    parts = []
    if restricted:
        parts.append("For research use only: " + "; ".join(f"{d.title}'s terms ({d.licence})" for d in restricted)
                     + " reach every model that learned from it, fine-tuned or not")
    if attributed:
        parts.append(("It" if restricted else "Free to use, change and ship (the code is MIT); it") +
                     " carries the attribution " + " and ".join(f"\"{d.source}\" ({d.licence})" for d in attributed))
    return ". ".join(parts) + ". docs/guides/licences.md lists every licence."


def licence_short(zoo, model):
    """``research use`` when any of its data restricts it so, else ``CC BY 4.0`` (attribution)."""
    return "research use" if any(zoo.datasets[k].restricts != "attribution" for k in model.data) else "CC BY 4.0"


def _score_cells(model, quant):
    splits, metrics, _ = EVALUATIONS[model.evaluation]
    scores = model.scores[quant]
    if model.evaluation == "camvid":
        return [f"{scores['camvid'][m]:.4f}" for m in metrics]
    values = [scores[s]["ground_iou"] for s in splits]
    return [f"{v:.4f}" for v in values] + [f"{sum(values) / len(values):.4f}"]


def _score_header(zoo, model):
    splits, metrics, _ = EVALUATIONS[model.evaluation]
    if model.evaluation == "camvid":
        return [METRIC_TITLES[m] for m in metrics]
    return [f"{zoo.datasets[s].title} ({zoo.datasets[s].val_frames})" for s in splits] + ["mean"]


def _files(model):
    described = []
    for name in model.files:
        if name.endswith(".keras"):
            described.append(f"`{name}` (Keras 3; load with `navseg_keras.load_keras_model(path)`, which registers "
                             "the custom layers and loads in safe mode)")
        elif name.endswith("_int8.tflite"):
            described.append(f"`{name}` (full-integer: int8 input and output)")
        else:
            described.append(f"`{name}`")
    return ", ".join(described)


def _also_scored(zoo, model):
    others = other_scores(model)
    if not others:
        return ""
    cells = ", ".join(f"{zoo.datasets[s].title} {v:.4f}" for s, v in others.items())
    return (f"\n\nAlso scored on the general mix's other val splits (int8 ground IoU; "
            f"`--datasets-from configs/general_data.yaml`): {cells}.")


def render_card(zoo, model):
    """The Markdown card of ``model``: every line from its zoo entry."""
    _, _, heading = EVALUATIONS[model.evaluation]
    unseen = "; " + ", ".join(f"{zoo.datasets[k].title} unseen" for k in model.unseen) if model.unseen else ""
    header = _score_header(zoo, model)
    trainable = f" (trainable {model.trainable_parameters:,})" if model.trainable_parameters is not None else ""
    config_name = Path(model.config).stem
    data = "\n".join(f"- {d.title} ({d.source}; {d.train_frames} train frames): {d.what}; ground = {d.ground}. "
                     f"Licence: {d.licence}." for d in (zoo.datasets[k] for k in model.data))
    rows = "\n".join(f"| {label} | {' | '.join(_score_cells(model, quant))} |" for quant, label in QUANTS.items())
    return f"""# {model.name}: {model.title}

- Purpose: {model.purpose}: {PURPOSES[model.purpose]}.
- Files: {_files(model)}. Run a `.tflite` file with `navseg_keras.lite.runtime.SegmentationRuntime` (or `navseg stream`), no TensorFlow needed.
- Input: RGB, {model.input_size} (width x height), values in [0, 1] for `.keras`; any frame size through the runtime, which resizes. Output: 2-class logits (0 not ground, 1 ground).
- Parameters: {model.parameters:,}{trainable}; {model.gmacs:.3f} GMACs.
- How it was made: {model.about}
- Config: `{model.config}` (`navseg train --config {config_name}` trains it). Reproduce: `{model.reproduce}`, then `python experiments/ship.py {model.name}`.

## Data and licence

What it learned from, directly or through the model it started from:

{data}

{licence_terms(zoo, model)}

## Validation ({heading}{unseen})

| file | {' | '.join(header)} |
|---|{'---|' * len(header)}
{rows}

The int8 row: `{evaluation_command(model)}` (the fp32 row with the `.keras` file); tests/test_shipped_scores.py re-measures it.{_also_scored(zoo, model)}

## Intended use and limits

{model.use}
"""


def render_index(zoo):
    """saved_models/README.md: one row a model."""
    rows = [f"| [{m.name}]({m.name}.md) | {m.title} | {m.purpose} | {', '.join(f'`{f}`' for f in m.files)} |"
            for m in zoo.models]
    return ("# Trained models\n\n"
            "Generated from [zoo.yaml](zoo.yaml) by experiments/ship.py (the one step that writes this folder); "
            "each card names its data, licence, config and the command that printed its scores.\n\n"
            "| model | what it is | purpose | files |\n|---|---|---|---|\n" + "\n".join(rows) + "\n")


def rendered(zoo):
    """``{path relative to the zoo's folder: text}`` of every file rendered from ``zoo``."""
    out = {f"{m.name}.md": render_card(zoo, m) for m in zoo.models}
    out["README.md"] = render_index(zoo)
    return out


def check(zoo, repo=None):
    """What in the zoo's folder disagrees with ``zoo`` (and, with ``repo``, which configs are missing):
    ``[line]``, empty when all agree. The checkout's README and report: ``zoo_report.repo_problems``."""
    folder = zoo.folder()
    problems = []
    for model in zoo.models:
        problems += [f"{model.name}: {name} is missing" for name in model.files if not (folder / name).is_file()]
        if repo is not None and not (Path(repo) / model.config).is_file():
            problems.append(f"{model.name}: its config {model.config} is missing")
    for name, text in rendered(zoo).items():
        path = folder / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            problems.append(f"{path} is not what {ZOO_FILE} renders (experiments/ship.py --render rewrites it)")
    listed = {name for m in zoo.models for name in m.files} | set(rendered(zoo)) | {ZOO_FILE}
    problems += [f"{p} is not in {ZOO_FILE}" for p in sorted(folder.iterdir())
                 if p.is_file() and p.name not in listed and not p.name.startswith(".")]
    return problems
