"""Latency against accuracy for every trained model: which sit on the Pareto front.

    python bench/pareto.py --runs runs/camvid_512x256 [--threads 2] [--runs-per-model 100]
                           [--backend litert] [--out runs/pareto]

Reads every run folder under ``--runs`` that experiments/camvid.sh (or experiments/peers.sh)
finished: ``tflite/best_fp32.tflite`` and ``tflite/best_int8.tflite``, and the CamVid val ground
IoU of each (``eval_best_keras/report.json`` for fp32, ``eval_best_int8_tflite/report.json`` for
int8, scored at the labels' resolution). Times all the files side by side in this process
(navseg_keras.profile), prints a table with parameters, MACs, latency, its ratio to ENet fp32 and
the IoU, names the models on the front (no other model is both faster and more accurate), and
plots latency against IoU.
"""

import argparse
import json
from pathlib import Path


def collect(runs):
    entries = []
    for run in sorted(p for p in Path(runs).iterdir() if p.is_dir()):
        for quant, report in (("fp32", "eval_best_keras"), ("int8", "eval_best_int8_tflite")):
            model, scores = run / "tflite" / f"best_{quant}.tflite", run / report / "report.json"
            if model.exists() and scores.exists():
                entries.append({"run": run.name, "quant": quant, "path": str(model),
                                "ground_iou": json.loads(scores.read_text())["scores"]["ground_iou"]})
    return entries


def front(entries):
    """Entries no other entry beats on both latency and IoU (ties kept)."""
    return [e for e in entries if not any(o["ms"] <= e["ms"] and o["ground_iou"] >= e["ground_iou"]
                                          and (o["ms"] < e["ms"] or o["ground_iou"] > e["ground_iou"])
                                          for o in entries)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", required=True, help="folder of run folders (experiments/camvid.sh's OUT)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs-per-model", type=int, default=100)
    parser.add_argument("--backend", default="litert")
    parser.add_argument("--out", default="runs/pareto")
    args = parser.parse_args()
    from navseg_keras.profiling import profile_models

    entries = collect(args.runs)
    if not entries:
        raise SystemExit(f"error: no finished runs with tflite/best_*.tflite and eval reports under {args.runs}")
    rows = profile_models([e["path"] for e in entries], (args.threads,), args.runs_per_model, warmup=10,
                          measure_memory=False, backends=(args.backend,))
    for entry, row in zip(entries, rows, strict=True):
        entry.update(ms=row.mean_ms, params=row.params, macs=row.macs, kind=row.kind)
    enet = next((e["ms"] for e in entries if e["run"] == "enet" and e["quant"] == "fp32"), None)
    on_front = {id(e) for e in front(entries)}
    print(f"{'run':<22} {'quant':<5} {'params':>9} {'GMACs':>6} {'ms':>7} {'/ENet fp32':>10} {'ground IoU':>10}  front")
    for e in sorted(entries, key=lambda e: e["ms"]):
        ratio = f"{e['ms'] / enet:.3f}" if enet else "n/a"
        print(f"{e['run']:<22} {e['quant']:<5} {e['params']:>9,} {e['macs'] / 1e9:>6.3f} {e['ms']:>7.2f} {ratio:>10} "
              f"{e['ground_iou']:>10.4f}  {'yes' if id(e) in on_front else ''}")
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
           ylabel="CamVid val ground IoU")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "pareto.png", dpi=120)
    print(f"wrote {out / 'pareto.json'} and {out / 'pareto.png'}")


if __name__ == "__main__":
    main()
