"""The corruption benchmark: ground IoU of several models under each corruption and severity.

Every image of the split is read once, corrupted once per (corruption, severity), and given to
every model, so the models see the same pixels. Scores are at each label's own resolution.
Reported per model: the clean score; per corruption and severity the ground IoU and the per-image
p10; the corrupted mIoU (mean over all corruptions and severities); relative robustness
(corrupted / clean); and, with a baseline model, the corruption error normalised by the
baseline's (CE per corruption, mCE their mean, as Hendrycks and Dietterich define it with
1 - IoU for the error).
"""

import textwrap

import numpy as np

from navseg_keras.lite.core.datasets import read_labels, read_rgb
from navseg_keras.lite.core.progress import progress
from navseg_keras.lite.scoring.corruptions import UNSEEN, apply_corruption
from navseg_keras.lite.scoring.scores import confusion_matrix, ground_iou, scores

CLEAN = "clean"


class _Tally:
    def __init__(self):
        self.cm = np.zeros((2, 2), np.int64)
        self.per_image = []

    def add(self, labels, predicted):
        image_cm = confusion_matrix(labels, predicted)
        self.cm += image_cm
        self.per_image.append(ground_iou(image_cm))

    def result(self):
        return {"ground_iou": round(float(scores(self.cm)["ground_iou"]), 6),
                "p10_image_ground_iou": round(float(np.percentile(self.per_image, 10)), 6)}


def run_benchmark(predictors, split, corruptions, severities, seed=0):
    """Scores every predictor (``{name: Predictor}``) clean and under every corruption and severity.

    Returns ``{name: {"clean": {...}, "corruptions": {corruption: {severity: {...}}}}}``.
    A terminal shows a bar over the (corruption, severity) cells.
    """
    cells = [(CLEAN, 0)] + [(c, s) for c in corruptions for s in severities]
    tallies = {name: {cell: _Tally() for cell in cells} for name in predictors}
    images = [(read_rgb(image_path), read_labels(mask_path, split)) for image_path, mask_path in split.pairs]
    for corruption, severity in progress(cells, "corruption x severity cells", unit="cell"):
        for index, (image, labels) in enumerate(images):
            if corruption != CLEAN:
                image, labels = apply_corruption(corruption, image, labels, severity, seed, index)
            for name, predictor in predictors.items():
                tallies[name][(corruption, severity)].add(labels, predictor.predict(image, output_size=labels.shape).mask)
    results = {}
    for name in predictors:
        per = {c: {s: tallies[name][(c, s)].result() for s in severities} for c in corruptions}
        results[name] = {"clean": tallies[name][(CLEAN, 0)].result(), "corruptions": per}
    return results


def _scores_at(per, severities):
    """Every corruption's ground IoU at these severities (keys int, or str as read back from JSON)."""
    return [cell["ground_iou"] for by_severity in per.values() for s, cell in by_severity.items()
            if int(s) in severities]


def summarize(results, baseline=None, groups=(("1-3", (1, 2, 3)), ("1-5", (1, 2, 3, 4, 5)))):
    """Adds to each model's results: the corrupted mIoU over all and per severity range, relative
    robustness, seen / unseen means, and CE / mCE against ``baseline`` (a model name) if given."""
    for result in results.values():
        per = result["corruptions"]
        values = [cell["ground_iou"] for by_severity in per.values() for cell in by_severity.values()]
        clean = result["clean"]["ground_iou"]
        summary = {"corrupted_miou": round(float(np.mean(values)), 6),
                   "relative_robustness": round(float(np.mean(values)) / clean, 6) if clean else None}
        for label, severities in groups:
            chosen = _scores_at(per, severities)
            if chosen and len(chosen) == len(per) * len(severities):
                summary[f"corrupted_miou_severity_{label}"] = round(float(np.mean(chosen)), 6)
        # Per severity, the mean over the corruptions: where a model passes or falls behind another.
        levels = sorted({int(s) for by_severity in per.values() for s in by_severity})
        summary["severity_miou"] = {level: round(float(np.mean(_scores_at(per, (level,)))), 6) for level in levels}
        for label, keep in (("seen", lambda c: c not in UNSEEN), ("unseen", lambda c: c in UNSEEN)):
            chosen = [cell["ground_iou"] for c, by_severity in per.items() if keep(c) for cell in by_severity.values()]
            if chosen:
                summary[f"{label}_miou"] = round(float(np.mean(chosen)), 6)
        if baseline is not None and baseline in results:
            base = results[baseline]["corruptions"]
            ce = {}
            for corruption, by_severity in per.items():
                base_error = sum(1 - cell["ground_iou"] for cell in base[corruption].values())
                error = sum(1 - cell["ground_iou"] for cell in by_severity.values())
                ce[corruption] = round(error / base_error, 4) if base_error else None
            result["ce"] = ce
            finite = [v for v in ce.values() if v is not None]
            summary["mce"] = round(float(np.mean(finite)), 4) if finite else None
            summary["mce_baseline"] = baseline
        result["summary"] = summary
    return results


def _score_cell(cell):
    """One scored cell read back from JSON: its scores, with a ground IoU in [0, 1]."""
    if not isinstance(cell, dict):
        raise ValueError(f"a cell is {type(cell).__name__}, not scores")
    value = cell["ground_iou"]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
        raise ValueError(f"ground_iou {value!r} is not a score in [0, 1]")
    return dict(cell)


def results_from_json(payload):
    """``(severities, results)`` of a robustness.json read back (its severity keys are text there),
    checked to be a full table (every cell of every model) and summarized again (:func:`summarize`,
    against its ``baseline``). Raises ValueError, KeyError or TypeError on anything else."""
    severities = sorted({int(s) for s in payload["severities"]})
    results = {str(name): {"clean": _score_cell(r["clean"]),
                           "corruptions": {str(c): {int(s): _score_cell(cell) for s, cell in by.items()}
                                           for c, by in r["corruptions"].items()}}
               for name, r in payload["results"].items()}
    if not results or not severities:
        raise ValueError("no models or no severities in it")
    corruptions = set(next(iter(results.values()))["corruptions"])
    for name, result in results.items():
        if set(result["corruptions"]) != corruptions or not corruptions:
            raise ValueError(f"model {name} was scored on other corruptions than the first")
        for corruption, by_severity in result["corruptions"].items():
            if sorted(by_severity) != severities:
                raise ValueError(f"model {name}, {corruption}: severities {sorted(by_severity)}, not {severities}")
    baseline = payload.get("baseline")
    if not (baseline is None or isinstance(baseline, str)):
        raise ValueError("its baseline is not text")
    return severities, summarize(results, baseline)


def _cell(value, digits=4):
    return "" if value is None else f"{value:.{digits}f}"


def summary_tables(results, severities):
    """The lines of the three tables over all models: the summary, the mean per severity and the mean
    per corruption (the best model in bold in the last two)."""
    cell = _cell
    lines = ["| model | clean | corrupted mIoU | severities 1-3 | relative | seen | unseen | mCE |",
             "|---|---|---|---|---|---|---|---|"]
    for name, result in results.items():
        s = result["summary"]
        lines.append(f"| {name} | {cell(result['clean']['ground_iou'])} | {cell(s['corrupted_miou'])} | "
                     f"{cell(s.get('corrupted_miou_severity_1-3'))} | {cell(s['relative_robustness'], 3)} | "
                     f"{cell(s.get('seen_miou'))} | {cell(s.get('unseen_miou'))} | {cell(s.get('mce'), 3)} |")
    lines += ["", "Mean ground IoU over the corruptions, per severity (the best model in bold):", "",
              "| model | " + " | ".join(f"sev {s}" for s in severities) + " |", "|---|" + "---|" * len(severities)]
    best = {s: max(result["summary"]["severity_miou"][s] for result in results.values()) for s in severities}
    for name, result in results.items():
        by_level = result["summary"]["severity_miou"]
        lines.append(f"| {name} | " + " | ".join(f"**{by_level[s]:.4f}**" if by_level[s] == best[s]
                                                 else f"{by_level[s]:.4f}" for s in severities) + " |")
    lines += ["", "Mean ground IoU over the severities, per corruption (the best model in bold):", "",
              "| corruption | " + " | ".join(results) + " |", "|---|" + "---|" * len(results)]
    for corruption in next(iter(results.values()))["corruptions"]:
        means = [float(np.mean([result["corruptions"][corruption][s]["ground_iou"] for s in severities]))
                 for result in results.values()]
        unseen = " (unseen)" if corruption in UNSEEN else ""
        lines.append(f"| {corruption}{unseen} | " + " | ".join(f"**{m:.4f}**" if m == max(means) else f"{m:.4f}"
                                                             for m in means) + " |")
    return lines


def format_markdown(results, severities, header=""):
    """The summary tables (:func:`summary_tables`) and one table per model (corruption x severity ground
    IoU, mean, worst-image p10, CE)."""
    cell = _cell
    lines = [header, ""] if header else []
    lines += summary_tables(results, severities)
    for name, result in results.items():
        lines += ["", f"### {name}", "",
                  "| corruption | " + " | ".join(f"sev {s}" for s in severities) + " | mean | worst-image p10 at sev 3 | CE |",
                  "|---|" + "---|" * (len(severities) + 3)]
        for corruption, by_severity in result["corruptions"].items():
            ious = [by_severity[s]["ground_iou"] for s in severities]
            p10 = by_severity.get(3, {}).get("p10_image_ground_iou")
            unseen = " (unseen)" if corruption in UNSEEN else ""
            lines.append(f"| {corruption}{unseen} | " + " | ".join(f"{v:.4f}" for v in ious) +
                         f" | {np.mean(ious):.4f} | {cell(p10)} | {cell(result.get('ce', {}).get(corruption), 3)} |")
    return "\n".join(lines) + "\n"


def plot_heatmap(results, severities, path):
    """Ground IoU per corruption (rows) and severity (columns), one panel per model; False without matplotlib."""
    try:
        import matplotlib
    except ImportError:
        return False
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    corruptions = list(next(iter(results.values()))["corruptions"])
    fig, axes = plt.subplots(1, len(names), figsize=(2.2 + 2.0 * len(names), 0.28 * len(corruptions) + 1.5),
                             squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        grid = np.array([[results[name]["corruptions"][c][s]["ground_iou"] for s in severities] for c in corruptions])
        image = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(severities)), [str(s) for s in severities])
        ax.set_yticks(range(len(corruptions)), corruptions if ax is axes[0][0] else [""] * len(corruptions), fontsize=7)
        # Long file names break at their underscores, so that neighbouring panels' titles do not overlap.
        ax.set_title("\n".join(textwrap.wrap(name.replace("_", " "), 16)).replace(" ", "_"), fontsize=9)
        ax.set(xlabel="severity")
        for (row, col), value in np.ndenumerate(grid):
            ax.text(col, row, f"{value:.2f}", ha="center", va="center", fontsize=6,
                    color="white" if value < 0.6 else "black")
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.6, label="ground IoU")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return True
