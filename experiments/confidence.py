"""Does the confidence predict failure on a domain the model never saw? Writes docs/reports/confidence.md.

    python experiments/confidence.py [--threads 2] [--out runs/confidence] [--publish]
    python experiments/confidence.py --render-from docs/reports/data/confidence.json --doc OUT.md

For each leave-one-domain-out model of saved_models/ (the general recipe without CamVid, without
LUMS, without DHCN; int8), on its left-out domain's val split:

- per frame, the true ground IoU (at the label's resolution) and four candidate confidences, each on the
  probability at the model's size as navseg stream computes it: the
  mean of max(p, 1-p) (``max_prob``), the same after temperature scaling (``calibrated``), the
  sharpness of the free-space boundary (``boundary``: the mean over columns of |2p-1| within four
  rows of it) and the agreement with the mirrored frame's mask (``flip``: 1 - mean |p - p_flip|,
  a second inference);
- how well each ranks the frames: Spearman against the IoU, and AUROC for catching frames under
  0.80 IoU;
- the temperature, fitted on the val splits of the two domains the model saw (pixels' NLL), and the
  pixels' expected calibration error before and after it, on those splits and on the left-out one.

The default confidence is chosen per left-out domain on the other two domains' AUROC, then reported
on the held-out one (three folds), so no figure below picks its own winner.
"""

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.outputs import PUBLISH_HELP, docs_target, write_report_data

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "datasets"
DOMAINS = {"camvid": f"camvid:{SHARED / 'camvid'}", "lums": f"folder:{SHARED / 'lums_campus'}",
           "dhcn": f"folder:{SHARED / 'dhcn_indoor'}"}
MODELS = {"camvid": "navseg_general_without_camvid_int8.tflite", "lums": "navseg_general_without_lums_int8.tflite",
          "dhcn": "navseg_general_without_dhcn_int8.tflite"}
FAILED_BELOW = 0.80
SEEN_FRAMES = 60  # val frames of each seen domain the temperature is fitted on
CANDIDATES = ("max_prob", "calibrated", "boundary", "flip")


def frames(spec, limit=None):
    from navseg_keras.lite.core.datasets import find_split, read_labels, read_rgb, validate_split

    split = validate_split(find_split(spec, "val"))
    pairs = split.pairs
    if limit is not None and len(pairs) > limit:
        pairs = [pairs[i] for i in np.linspace(0, len(pairs) - 1, limit).round().astype(int)]
    for image_path, mask_path in pairs:
        yield read_rgb(image_path), read_labels(mask_path, split)


def ground_iou(mask, labels):
    valid = labels != 255
    predicted, truth = (mask == 1) & valid, (labels == 1) & valid
    union = np.count_nonzero(predicted | truth)
    return np.count_nonzero(predicted & truth) / union if union else 1.0


def score_domain(runtime, spec, temperature):
    """Per frame its IoU and the candidates, each computed on the probability at the model's size, as
    navseg stream computes its confidence; and the pixel sample (at the labels' size) the calibration
    error is measured on."""
    from navseg_keras.lite.masks.confidence import boundary_confidence, frame_confidence, pixel_sample
    from navseg_keras.lite.runtime.predictor import resize_to

    rows, probabilities, all_labels = [], [], []
    for image, labels in frames(spec):
        p = runtime.predict(image, output_size="model").ground_probability
        mirrored = runtime.predict(np.ascontiguousarray(image[:, ::-1]), output_size="model").ground_probability
        at_labels = resize_to(p, labels.shape)  # what predict(output_size=labels.shape) gives
        probabilities.append(at_labels)
        all_labels.append(labels)
        rows.append({"iou": ground_iou((at_labels > 0.5).astype(np.uint8), labels), "max_prob": frame_confidence(p),
                     "calibrated": frame_confidence(p, temperature), "boundary": boundary_confidence(p),
                     "flip": float(1 - np.mean(np.abs(p - mirrored[:, ::-1])))})
    return rows, pixel_sample(probabilities, all_labels)


def seen_pixels(runtime, specs):
    """The pixel sample of up to SEEN_FRAMES val frames of each seen domain: what the temperature is fitted on."""
    from navseg_keras.lite.masks.confidence import pixel_sample

    probabilities, labels = [], []
    for spec in specs:
        for image, label in frames(spec, SEEN_FRAMES):
            probabilities.append(runtime.predict(image, output_size=label.shape).ground_probability)
            labels.append(label)
    return pixel_sample(probabilities, labels)


def ranking(rows, name):
    from navseg_keras.lite.masks.confidence import auroc, spearman

    iou = np.array([r["iou"] for r in rows])
    score = np.array([r[name] for r in rows])
    area = auroc(-score, iou < FAILED_BELOW)  # a low confidence should flag a failed frame
    return spearman(score, iou), area


def reliability_plot(path, curves):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.6), squeeze=False)
    for axis, (title, before, after) in zip(axes[0], curves, strict=True):
        for rows, label, style in ((before, "T = 1", "o-"), (after, "fitted T", "s-")):
            axis.plot([r[0] for r in rows], [r[1] for r in rows], style, label=label, markersize=3)
        axis.plot([0.5, 1], [0.5, 1], "k:", linewidth=1)
        axis.set_title(title, fontsize=9)
        axis.set_xlabel("pixel confidence")
        axis.set_ylabel("pixel accuracy")
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=90)


def main():
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.masks.confidence import fit_temperature, reliability
    from navseg_keras.lite.runtime import SegmentationRuntime

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", default=str(REPO / "runs" / "confidence"))
    parser.add_argument("--doc", help="default: docs/reports/confidence.md under runs/, or docs/ with --publish")
    parser.add_argument("--plot", help="default: docs/img/confidence_reliability.png under runs/, or docs/ with --publish")
    parser.add_argument("--publish", action="store_true", help=PUBLISH_HELP)
    parser.add_argument("--render-from", metavar="JSON", help="write --doc from a run's confidence.json; measure nothing")
    args = parser.parse_args()
    args.doc = args.doc or docs_target(REPO, "docs/reports/confidence.md", args.publish)
    args.plot = args.plot or docs_target(REPO, "docs/img/confidence_reliability.png", args.publish)
    if args.render_from:  # the report from a run's JSON: no model runs (tests/test_report_data.py)
        Path(args.doc).write_text(render(json.loads(Path(args.render_from).read_text())))
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    results, curves = {}, []
    for left_out, model in MODELS.items():
        runtime = SegmentationRuntime(REPO / "saved_models" / model, num_threads=args.threads)
        seen = [spec for name, spec in DOMAINS.items() if name != left_out]
        p_seen, y_seen = seen_pixels(runtime, seen)
        temperature = fit_temperature(p_seen, y_seen)
        rows, (p_unseen, y_unseen) = score_domain(runtime, DOMAINS[left_out], temperature)
        before_seen, after_seen = reliability(p_seen, y_seen)[1], reliability(p_seen, y_seen, temperature)[1]
        before, ece_before = reliability(p_unseen, y_unseen)
        after, ece_after = reliability(p_unseen, y_unseen, temperature)
        curves.append((f"{model.removesuffix('_int8.tflite')} on {left_out} (unseen)", before, after))
        results[left_out] = {"model": model, "frames": len(rows), "temperature": round(temperature, 4),
                             "failed_frames": int(sum(r["iou"] < FAILED_BELOW for r in rows)),
                             "mean_iou": round(float(np.mean([r["iou"] for r in rows])), 4),
                             "ece_seen": [round(before_seen, 4), round(after_seen, 4)],
                             "ece_unseen": [round(ece_before, 4), round(ece_after, 4)],
                             "ranking": {name: [round(v, 4) if v is not None else None for v in ranking(rows, name)]
                                         for name in CANDIDATES}}
        (out / f"{left_out}_frames.json").write_text(json.dumps(rows))
        print(f"{left_out}: {json.dumps(results[left_out])}", flush=True)
    folds = {}
    for held_out in MODELS:
        others = [d for d in MODELS if d != held_out and results[d]["ranking"]["max_prob"][1] is not None]
        chosen = max(CANDIDATES, key=lambda name: np.mean([results[d]["ranking"][name][1] or 0 for d in others]))
        folds[held_out] = {"chosen_on": others, "confidence": chosen, "auroc": results[held_out]["ranking"][chosen][1],
                           "spearman": results[held_out]["ranking"][chosen][0]}
    data = {"date": time.strftime("%Y-%m-%d"), "machine": machine_line(), "seconds": round(time.time() - started),
            "results": results, "folds": folds}
    (out / "confidence.json").write_text(json.dumps(data, indent=2))
    reliability_plot(args.plot, curves)
    publish(args, data)
    print(f"wrote {args.doc}, {args.plot} and {out / 'confidence.json'}")


def publish(args, data):
    """The report from ``data``; with --publish also its data, so that --render-from re-makes it."""
    Path(args.doc).write_text(render(data))
    if args.publish:  # docs/reports/data/confidence.json, beside the page
        write_report_data(args.doc, data)


def render(data):
    """docs/reports/confidence.md from the JSON a run wrote (nothing measured here)."""
    results, folds = data["results"], data["folds"]
    command = "python experiments/confidence.py --publish"
    lines = [
        "# Does the confidence predict failure on a domain the model never saw?", "",
        f"{data['date']}, {data['machine']}, `{command}` ({data['seconds']:.0f} s). Each "
        "leave-one-domain-out model (int8) on the val split of the domain it never saw; a frame has failed "
        f"below {FAILED_BELOW:.2f} ground IoU. The candidates: `max_prob`, the mean of max(p, 1-p) over the "
        "frame; `calibrated`, the same at the temperature fitted on the two seen domains' val pixels; "
        "`boundary`, the free-space boundary's sharpness; `flip`, agreement with the mirrored frame "
        "(a second inference).", "",
        "| left out | model | frames | failed | mean IoU | " + " | ".join(f"{c} Spearman / AUROC" for c in CANDIDATES)
        + " |", "|---|---|---|---|---|" + "---|" * len(CANDIDATES)]
    for left_out, r in results.items():
        cells = " | ".join(f"{s:.3f} / {'n/a' if a is None else f'{a:.3f}'}" for s, a in
                           (r["ranking"][c] for c in CANDIDATES))
        lines.append(f"| {left_out} | {r['model'].removesuffix('_int8.tflite')} | {r['frames']} | {r['failed_frames']} | "
                     f"{r['mean_iou']:.4f} | {cells} |")
    lines += ["", "Chosen on two domains, reported on the third (the default for `navseg stream`'s `confidence` "
              "is the one chosen most often):", "", "| held out | chosen on | confidence | AUROC | Spearman |",
              "|---|---|---|---|---|"]
    for held_out, fold in folds.items():
        area = "n/a" if fold["auroc"] is None else f"{fold['auroc']:.3f}"
        lines.append(f"| {held_out} | {', '.join(fold['chosen_on'])} | {fold['confidence']} | {area} | "
                     f"{fold['spearman']:.3f} |")
    chosen = [fold["confidence"] for fold in folds.values()]
    mode = max(set(chosen), key=chosen.count)
    held_out = " / ".join(f"{results[d]['ranking']['boundary'][1]:.3f}" for d in MODELS)
    lines += ["", f"Chosen most often: `{mode}`; `navseg stream` reports `boundary` "
              f"({'the same' if mode == 'boundary' else 'not the one chosen here: revisit the default'}). "
              f"Its AUROC on {' / '.join(MODELS)}: {held_out}, against a target of 0.90 on each."]
    lines += ["", "Calibration of the pixels' confidence (expected calibration error, 15 bins; the temperature "
              "fitted on the seen domains):", "", "| left out | T | ECE seen, T = 1 | ECE seen, fitted | "
              "ECE unseen, T = 1 | ECE unseen, fitted |", "|---|---|---|---|---|---|"]
    for left_out, r in results.items():
        lines.append(f"| {left_out} | {r['temperature']:.3f} | {r['ece_seen'][0]:.4f} | {r['ece_seen'][1]:.4f} | "
                     f"{r['ece_unseen'][0]:.4f} | {r['ece_unseen'][1]:.4f} |")
    lines += ["", "![reliability diagrams](../img/confidence_reliability.png)", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    cv2.setNumThreads(1)
    main()
