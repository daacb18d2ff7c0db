"""Latency against accuracy for every trained model: which sit on the Pareto front.

    python bench/pareto.py --runs-dir runs/camvid_512x256 [--threads 2] [--runs-per-model 100]
                           [--backend litert] [--out runs/pareto]
    python bench/pareto.py --runs-dir runs/general --evals runs/general/eval   # the models of the general mix
    python bench/pareto.py --zoo saved_models [--publish docs/reports/navseg_v2.md#zoo_pareto]   # the shipped general models
    python bench/pareto.py --render-from docs/reports/data/zoo_pareto.json            # prints that table again

Reads every run folder under ``--runs`` that experiments/camvid.sh (or experiments/peers.sh)
finished: ``tflite/best_fp32.tflite`` and ``tflite/best_int8.tflite``, and the CamVid val ground
IoU of each (``eval_best_keras/report.json`` for fp32, ``eval_best_int8_tflite/report.json`` for
int8, scored at the labels' resolution). Times all the files side by side in this process
(navseg_keras.profile), prints a table with parameters, MACs, latency, its ratio to ENet fp32 and
the IoU, names the models on the front (no other model is both faster and more accurate), and
plots latency against IoU.

With ``--evals``, the models of the general mix instead (experiments/general.sh and general_peers.sh):
every ``<name>_512x256`` run folder under ``--runs`` with ``tflite/best_*.tflite``, scored by the
``evaluate --datasets-from`` reports ``<name>_best_keras`` (fp32) and ``<name>_best_int8_tflite``
(int8) under ``--evals``; the front is drawn on the mean over the datasets, and CamVid's column is
printed beside it.

With ``--zoo saved_models``, the shipped models of its zoo.yaml that learned from the whole general mix: each
``<name>_fp32.tflite`` (scored by its card's fp32 scores, which the export matches to 1e-4) and int8 file
(its card's int8 scores). ``--publish DOC#NAME`` writes the table into DOC's generated block NAME and keeps
its data in docs/reports/data/NAME.json.
"""

import argparse
import json
from pathlib import Path

from navseg_keras.lite.cli import (
    add_publish_flag,
    add_threads_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)


def collect(runs):
    entries = []
    for run in sorted(p for p in Path(runs).iterdir() if p.is_dir()):
        for quant, report in (("fp32", "eval_best_keras"), ("int8", "eval_best_int8_tflite")):
            model, scores = run / "tflite" / f"best_{quant}.tflite", run / report / "report.json"
            if model.exists() and scores.exists():
                entries.append({"run": run.name, "quant": quant, "path": str(model),
                                "ground_iou": json.loads(scores.read_text())["scores"]["ground_iou"]})
    return entries


def collect_general(runs, evals):
    """The general mix's runs, each scored by the mean ground IoU over the datasets (and CamVid's)."""
    entries = []
    for run in sorted(p for p in Path(runs).glob("*_512x256") if p.is_dir()):
        name = run.name.removesuffix("_512x256")
        for quant, report in (("fp32", f"{name}_best_keras"), ("int8", f"{name}_best_int8_tflite")):
            model, scores = run / "tflite" / f"best_{quant}.tflite", Path(evals) / report / "report.json"
            if model.exists() and scores.exists():
                domains = json.loads(scores.read_text())["datasets"]
                ious = [d["scores"]["ground_iou"] for d in domains.values()]
                entries.append({"run": name, "quant": quant, "path": str(model), "ground_iou": sum(ious) / len(ious),
                                "camvid_iou": domains["camvid"]["scores"]["ground_iou"] if "camvid" in domains else None})
    return entries


def collect_zoo(zoo_dir):
    """The shipped models that learned from every dataset of the general mix, with their cards' scores."""
    from navseg_keras.lite.zoo.catalog import EVALUATIONS, load_zoo

    domains = EVALUATIONS["general"][0]
    entries = []
    for model in load_zoo(zoo_dir).models:
        if model.evaluation != "general" or sorted(model.data) != sorted(domains):
            continue
        for quant in ("fp32", "int8"):
            path = Path(zoo_dir) / f"{model.name}_{quant}.tflite"
            if path.exists() and quant in model.scores:
                ious = [model.scores[quant][d]["ground_iou"] for d in domains]
                entries.append({"run": model.name, "quant": quant, "path": str(path),
                                "ground_iou": sum(ious) / len(ious), "camvid_iou": model.scores[quant]["camvid"]["ground_iou"]})
    return entries


def render(data):
    """The table of a run's kept data (the zoo's general models), Markdown."""
    entries = sorted(data["entries"], key=lambda e: e["ms"])
    enet = next(e["ms"] for e in entries if e["run"] == "enet_general" and e["quant"] == "fp32")
    on_front = {(e["run"], e["quant"]) for e in front(entries)}
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: {data['backend']}, "
             f"{data['threads']} thread{'s' if data['threads'] > 1 else ''}, 512x256, the files timed side by side "
             f"(mean of {data['runs']} runs); ground IoU is each card's, the mean over the three val splits, "
             "CamVid's beside it.", "",
             "| model | quant | params | GMACs | ms | / ENet fp32 | ground IoU (mean) | CamVid | on the front |",
             "|---|---|---|---|---|---|---|---|---|"]
    for e in entries:
        lines.append(f"| {e['run']} | {e['quant']} | {e['params']:,} | {e['macs'] / 1e9:.3f} | {e['ms']:.2f} | "
                     f"{e['ms'] / enet:.3f} | {e['ground_iou']:.4f} | {e['camvid_iou']:.4f} | "
                     f"{'yes' if (e['run'], e['quant']) in on_front else ''} |")
    lines += ["", "The front (no other file both faster and more accurate): "
              + ", ".join(f"{e['run']} {e['quant']}" for e in sorted(front(entries), key=lambda e: e["ms"])) + "."]
    return "\n".join(lines) + "\n"


def front(entries):
    """Entries no other entry beats on both latency and IoU (ties kept)."""
    return [e for e in entries if not any(o["ms"] <= e["ms"] and o["ground_iou"] >= e["ground_iou"]
                                          and (o["ms"] < e["ms"] or o["ground_iou"] > e["ground_iou"])
                                          for o in entries)]


def camvid_cell(entry):
    return f"  {entry['camvid_iou']:.4f}" if entry["camvid_iou"] is not None else "     n/a"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is timed
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs-dir", help="folder of run folders (experiments/camvid.sh's OUT)")
    parser.add_argument("--zoo", metavar="DIR", help="the zoo folder (saved_models) whose models of the general mix "
                                                    "are timed, instead of run folders")
    add_publish_flag(parser, "with --zoo: docs/reports/navseg_v2.md#zoo_pareto")
    add_threads_flag(parser)
    parser.add_argument("--runs-per-model", type=int, default=100, help="timed runs of each model")
    parser.add_argument("--backend", default="litert", help="the runtime the models are timed on (litert, openvino)")
    parser.add_argument("--out", default="runs/pareto", help="folder for the table and the plot")
    parser.add_argument("--evals", help="the general mix: the evaluate --datasets-from reports (runs/general/eval)")
    args = parser.parse_args()
    if bool(args.zoo) == bool(args.runs_dir):
        parser.error("give --runs-dir (run folders) or --zoo (the shipped models), one of them")
    if args.publish and not args.zoo:
        parser.error("--publish takes the zoo's table: add --zoo")
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    from navseg_keras.timing import profile_models

    if args.zoo:
        entries = collect_zoo(args.zoo)
    else:
        entries = collect_general(args.runs_dir, args.evals) if args.evals else collect(args.runs_dir)
    if not entries:
        raise SystemExit(f"error: no finished runs with tflite/best_*.tflite and eval reports under {args.runs_dir}")
    rows = profile_models([e["path"] for e in entries], (args.threads,), args.runs_per_model, warmup=10,
                          measure_memory=False, backends=(args.backend,))
    for entry, row in zip(entries, rows, strict=True):
        entry.update(ms=row.mean_ms, params=row.params, macs=row.macs, kind=row.kind)
    enet = next((e["ms"] for e in entries if e["run"] in ("enet", "enet_general") and e["quant"] == "fp32"), None)
    on_front = {id(e) for e in front(entries)}
    print(f"{'run':<38} {'quant':<5} {'params':>9} {'GMACs':>6} {'ms':>7} {'GMAC/s':>6} {'/ENet fp32':>10} "
          f"{'ground IoU':>10}{'  CamVid' if args.evals else ''}  front")
    for e in sorted(entries, key=lambda e: e["ms"]):
        ratio = f"{e['ms'] / enet:.3f}" if enet else "n/a"
        e["gmac_per_s"] = round(e["macs"] / 1e6 / e["ms"], 1)  # the rate the CPU sustains on this model
        print(f"{e['run']:<38} {e['quant']:<5} {e['params']:>9,} {e['macs'] / 1e9:>6.3f} {e['ms']:>7.2f} "
              f"{e['gmac_per_s']:>6.1f} {ratio:>10} "
              f"{e['ground_iou']:>10.4f}{camvid_cell(e) if args.evals else ''}  {'yes' if id(e) in on_front else ''}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "pareto.json").write_text(json.dumps({"threads": args.threads, "backend": args.backend,
                                                 "entries": entries, "front": [e["run"] + " " + e["quant"]
                                                                               for e in front(entries)]}, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for quant, marker in (("fp32", "o"), ("int8", "s")):
        chosen = [e for e in entries if e["quant"] == quant]
        ax.scatter([e["ms"] for e in chosen], [e["ground_iou"] for e in chosen], marker=marker, label=quant)
        for e in chosen:
            ax.annotate(e["run"], (e["ms"], e["ground_iou"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    line = sorted(front(entries), key=lambda e: e["ms"])
    ax.plot([e["ms"] for e in line], [e["ground_iou"] for e in line], "k--", lw=0.8, label="Pareto front")
    ax.set_xscale("log")  # int8 files on reference kernels run 5x slower than the rest
    ax.set(xlabel=f"ms per 512x256 frame ({args.backend}, {args.threads} threads; log scale)",
           ylabel="mean val ground IoU over the mix" if args.evals else "CamVid val ground IoU")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "pareto.png", dpi=120)
    print(f"wrote {out / 'pareto.json'} and {out / 'pareto.png'}")
    if args.publish:
        import sys
        import time

        from navseg_keras.lite.core.machine import machine_line

        keep = ("run", "quant", "ground_iou", "camvid_iou", "ms", "params", "macs")
        data = {"command": "python bench/pareto.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
                "date": time.strftime("%Y-%m-%d"), "backend": args.backend, "threads": args.threads,
                "runs": args.runs_per_model,
                "entries": [{k: (round(e[k], 4) if k == "ms" else e[k]) for k in keep} for e in entries]}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
