"""The paper's Table 2 and Table 3 on the shipped models, beside the paper's figures: docs/reports/paper_tables.md.

    python experiments/paper_tables.py --report docs/reports/paper_tables.md      # measures, then writes the page and its data
    python experiments/paper_tables.py --render-from docs/reports/data/paper_tables.json --report docs/reports/paper_tables.md

Table 2 and the model sizes are the cards' (saved_models/zoo.yaml: `navseg evaluate` on CamVid val, which
the slow re-scoring test checks against the files). Table 3 is measured here: each shipped `.keras` is
exported to fp32 (`navseg export`, verified against Keras on all of CamVid val) beside its shipped int8
file, and `navseg profile` times all of them interleaved in one process. Each step's result is kept under
``--out`` with the SHA-256 of its input files (navseg_keras.lite.core.provenance): a rerun redoes only what
changed.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from navseg_keras.lite.cli import add_report_flags, measure_or_render
from navseg_keras.lite.core.outputs import folded

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
# The zoo's entries of the paper's two networks (navseg pruned is Table 1's, pruned as the paper prunes it).
MODELS = (("enet", "ENet"), ("navseg128", "navseg-128"), ("navseg_pruned", "navseg pruned to 64"))
PAPER = {  # Asadi et al. 2019, Tables 2 and 3 (their own 150-image test set, a Tesla K40)
    "ENet": {"recall": 0.9890, "precision": 0.8855, "accuracy": 0.9435, "params": 371116, "size_kb": 2225, "ms": 44.7},
    "proposed": {"recall": 0.9908, "precision": 0.8384, "accuracy": 0.9231, "params": 227393, "size_kb": 1068,
                 "ms": 36.5},
}
METRICS = ("recall", "precision", "accuracy", "ground_iou", "mean_iou")


def run_step(out, name, files, settings, command):
    """``command``'s kept result under ``out/name``: reused when its files' SHA-256 and settings match."""
    from navseg_keras.lite.core.provenance import content_key, load_current, save_keyed

    key = content_key(files, **settings)
    kept = load_current(out / f"{name}.result.json", key)
    if kept is None:
        print("$ python", " ".join(command), flush=True)
        subprocess.run([sys.executable, *command], cwd=REPO, check=True)
        kept = command_result(out, name)
        save_keyed(out / f"{name}.result.json", key, kept)
    return kept


def command_result(out, name):
    if name == "profile":
        rows = json.loads((out / "profile" / "profile.json").read_text())
        keep = ("model", "kind", "threads", "params", "macs", "size_kb", "mean_ms", "p50_ms", "p90_ms", "fps",
                "peak_rss_mb", "amx")
        return [{k: row[k] for k in keep} for row in rows]
    report = json.loads((out / name / "export_report.json").read_text())
    entry = report["files"]["fp32"]
    return {"verification": report["verification"], "size_kb": entry["size_kb"],
            "pixel_agreement": entry["pixel_agreement"], "ground_iou_keras": entry["ground_iou_keras"],
            "ground_iou_tflite": entry["ground_iou_tflite"],
            "xnnpack": {k: entry["xnnpack"][k] for k in ("delegated", "nodes", "not_delegated_ops")}}


def measure(args):
    from navseg_keras.lite.core.machine import machine_line

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    camvid = f"camvid:{args.camvid}"
    exports, files = {}, []
    for key, _ in MODELS:
        keras_file = REPO / "saved_models" / f"{key}.keras"
        exports[key] = run_step(out, key, [keras_file], {"verify": camvid, "verify_n": 101},
                                ["-m", "navseg_keras.export", "--model", str(keras_file), "--out", str(out / key),
                                 "--quant", "fp32", "--verify-data", camvid, "--verify-n", "101"])
        files += [out / key / f"{key}_fp32.tflite", REPO / "saved_models" / f"{key}_int8.tflite"]
    profile = run_step(out, "profile", files, {"thread_counts": args.thread_counts, "runs": args.runs},
                       ["-m", "navseg_keras.profile", "--models", *map(str, files), "--thread-counts",
                        args.thread_counts, "--runs", str(args.runs), "--out", str(out / "profile")])
    for row in profile:  # the page names the files, not this machine's folders
        row["model"] = Path(row["model"]).name
    keras_kb = {key: round((REPO / "saved_models" / f"{key}.keras").stat().st_size / 1024, 1) for key, _ in MODELS}
    return {"date": time.strftime("%Y-%m-%d"), "machine": machine_line(), "runs": args.runs,
            "thread_counts": args.thread_counts, "exports": exports, "keras_kb": keras_kb, "profile": profile}


def zoo_entries():
    from navseg_keras.lite.zoo.catalog import load_zoo

    zoo = load_zoo(REPO / "saved_models")
    return {m.name: m for m in zoo.models}


def _row(profile, name, threads):
    return next(r for r in profile if r["model"] == name and r["threads"] == threads)


def markdown(data):
    """The page: Table 2 and the sizes from the zoo, Table 3 and the export check from ``data``."""
    zoo = zoo_entries()
    entries = {key: zoo[key] for key, _ in MODELS}
    label = dict(MODELS)
    profile = data["profile"]
    threads = sorted({r["threads"] for r in profile})
    lines = [
        "# The paper's Table 2 and Table 3 on the shipped models", "",
        "What it shows: the two networks of Asadi et al. (2019), ENet and Table 1's navseg, as this project ships "
        "them (trained on CamVid at 512x256; their cards say how), measured as the paper's Tables 2 and 3 measure "
        "them, with the paper's figures beside ours. The paper's come from its own 150-image construction-site "
        "test set and a Tesla K40: they are quoted, not comparable number for number. Ours: CamVid val (101 "
        "frames, scored at the labels' 480x360; ground is Road + Pavement, Unlabelled is void) and LiteRT on "
        f"{data['machine']}, {data['date']}.", "",
        "```bash",
        "python experiments/paper_tables.py --report docs/reports/paper_tables.md",
        "```", "",
        "which exports each shipped `.keras` to fp32 (`navseg export --quant fp32 --verify-data "
        "camvid:../shared/datasets/camvid --verify-n 101`) and times it beside the shipped int8 file (`navseg "
        f"profile --thread-counts {data['thread_counts']} --runs {data['runs']}`, every file interleaved in one "
        "process after warm-up; peak RSS is each file alone in a fresh process).", "",
        "## Table 2: accuracy on CamVid val", "",
        "The cards' scores (`navseg evaluate --model FILE --data camvid:../shared/datasets/camvid --split val`; "
        "tests/test_shipped_scores.py re-scores every shipped int8 file and fails when one moves more than 0.002).", "",
        "| model | file | recall | precision | accuracy | ground IoU | mean IoU |", "|---|---|---|---|---|---|---|"]
    for key, model in entries.items():
        for quant, shown in (("fp32", "fp32 .keras"), ("int8", "int8 .tflite")):
            scores = model.scores[quant]["camvid"]
            lines.append(f"| {label[key]} | {shown} | " + " | ".join(f"{scores[m]:.4f}" for m in METRICS) + " |")
    for name, paper in (("ENet (paper, own test set)", PAPER["ENet"]), ("proposed (paper, own test set)", PAPER["proposed"])):
        lines.append(f"| {name} | | {paper['recall']:.4f} | {paper['precision']:.4f} | {paper['accuracy']:.4f} | | |")
    enet = entries["enet"]
    lines += ["", "## Model size", "",
              "| model | parameters | trainable | GMACs | .keras KB | fp32 .tflite KB | int8 .tflite KB | parameters / ENet |",
              "|---|---|---|---|---|---|---|---|"]
    for key, model in entries.items():
        int8_kb = _row(profile, f"{key}_int8.tflite", threads[0])["size_kb"]
        lines.append(f"| {label[key]} | {model.parameters:,} | {model.trainable_parameters:,} | {model.gmacs:.3f} | "
                     f"{data['keras_kb'][key]:.1f} | {data['exports'][key]['size_kb']:.1f} | {int8_kb:.1f} | "
                     f"{model.parameters / enet.parameters:.3f} |")
    for name, paper in (("ENet (paper)", PAPER["ENet"]), ("proposed (paper)", PAPER["proposed"])):
        lines.append(f"| {name} | {paper['params']:,} | | | {paper['size_kb']} | | | "
                     f"{paper['params'] / PAPER['ENet']['params']:.3f} |")
    lines += ["", "Parameters are Keras's count (batch-norm statistics included); the `.keras` file holds the "
              "weights and the model's layout.", "",
              "## Table 3: speed on LiteRT (XNNPACK, batch 1)", "",
              "| model | file | threads | ms p50 | ms p90 | fps | peak RSS MB | latency / ENet fp32 |",
              "|---|---|---|---|---|---|---|---|"]
    for count in threads:
        base = _row(profile, "enet_fp32.tflite", count)
        for key in entries:
            for quant in ("fp32", "int8"):
                r = _row(profile, f"{key}_{quant}.tflite", count)
                lines.append(f"| {label[key]} | {quant} | {count} | {r['p50_ms']:.2f} | {r['p90_ms']:.2f} | "
                             f"{r['fps']:.1f} | {r['peak_rss_mb']:.1f} | {r['mean_ms'] / base['mean_ms']:.3f} |")
    lines += [f"| ENet (paper, K40) | | | {PAPER['ENet']['ms']} | | | | 1.000 |",
              f"| proposed (paper, K40) | | | {PAPER['proposed']['ms']} | | | | "
              f"{PAPER['proposed']['ms'] / PAPER['ENet']['ms']:.3f} |", ""]
    if all(_row(profile, "enet_int8.tflite", n)["mean_ms"] > _row(profile, "enet_fp32.tflite", n)["mean_ms"]
           for n in threads):
        lines += ["ENet's int8 file is slower than its fp32 one here: XNNPACK does not take int8 PRELU, which runs "
                  "on LiteRT's reference kernels.", ""]
    lines += tradeoffs(entries, data, threads)
    lines += ["", "## The fp32 exports against Keras (CamVid val, all 101 frames)", "",
              "| model | pixel agreement | ground IoU Keras | ground IoU .tflite | XNNPACK nodes | not delegated |",
              "|---|---|---|---|---|---|"]
    for key in entries:
        e = data["exports"][key]
        lines.append(f"| {label[key]} | {e['pixel_agreement']:.5f} | {e['ground_iou_keras']:.4f} | "
                     f"{e['ground_iou_tflite']:.4f} | {e['xnnpack']['delegated']}/{e['xnnpack']['nodes']} | "
                     f"{', '.join(e['xnnpack']['not_delegated_ops']) or 'none'} |")
    lines += ["", "The Keras scores here are at the model's input size, as export verifies; Table 2's are at the "
              "labels' resolution. How the models were trained and pruned: results.md; the pruning ablation: pruning.md.", ""]
    return "\n".join(folded(lines))


def tradeoffs(entries, data, threads):
    """The paper's trade-off (proposed against ENet) beside ours (navseg pruned against ENet)."""
    ours, enet, paper = entries["navseg_pruned"], entries["enet"], PAPER
    profile = data["profile"]
    rows = [("parameters, ratio", paper["proposed"]["params"] / paper["ENet"]["params"],
             ours.parameters / enet.parameters, "lower"),
            ("model file, ratio (fp32 .tflite here)", paper["proposed"]["size_kb"] / paper["ENet"]["size_kb"],
             data["exports"]["navseg_pruned"]["size_kb"] / data["exports"]["enet"]["size_kb"], "lower")]
    for count in threads:
        ratio = (_row(profile, "navseg_pruned_fp32.tflite", count)["mean_ms"]
                 / _row(profile, "enet_fp32.tflite", count)["mean_ms"])
        rows.append((f"latency, ratio (fp32, {count} thread{'s' if count > 1 else ''} here)",
                     paper["proposed"]["ms"] / paper["ENet"]["ms"], ratio, "lower"))
    for metric in ("recall", "precision", "accuracy"):
        rows.append((f"{metric}, points", (paper["proposed"][metric] - paper["ENet"][metric]) * 100,
                     (ours.scores["fp32"]["camvid"][metric] - enet.scores["fp32"]["camvid"][metric]) * 100, "higher"))
    lines = ["## Against the paper's trade-off", "",
             "The paper's proposed network against its ENet, and the shipped navseg pruned against the shipped ENet "
             "(fp32): each trade-off is beaten when ours is lower (ratios) or higher (points).", "",
             "| quantity | paper: proposed vs ENet | here: navseg pruned vs ENet | beaten |", "|---|---|---|---|"]
    for name, theirs, mine, better in rows:
        digits = 3 if "ratio" in name else 2
        beaten = mine < theirs if better == "lower" else mine > theirs
        lines.append(f"| {name} | {theirs:+.{digits}f} | {mine:+.{digits}f} | {'yes' if beaten else 'no'} |"
                     if "points" in name else
                     f"| {name} | {theirs:.{digits}f} | {mine:.{digits}f} | {'yes' if beaten else 'no'} |")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camvid", default=str(SHARED / "datasets" / "camvid"), help="the CamVid folder")
    parser.add_argument("--thread-counts", default="1,2", help="thread counts timed, e.g. 1,2")
    parser.add_argument("--runs", type=int, default=100, help="timed runs per file and thread count")
    parser.add_argument("--out", default=str(REPO / "runs" / "paper_tables"), help="folder for the steps' results")
    add_report_flags(parser, "docs/reports/paper_tables.md")
    measure_or_render(parser.parse_args(), parser, measure, markdown)


if __name__ == "__main__":
    main()
