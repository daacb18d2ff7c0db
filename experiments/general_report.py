"""Stages navseg_general (model files and zoo entry, in runs/zoo) and writes docs/reports/generalization.md from
the evaluations; experiments/ship.py ships a staged model into saved_models/.

    python experiments/general_report.py --run runs/general/navseg_general_512x256 --evals runs/general/eval \
        --command "bash experiments/general.sh"
    # a peer on the mix (experiments/general_peers.sh), shipped as lraspp_general:
    python experiments/general_report.py --run runs/general/lraspp_general_512x256 --evals runs/general/eval \
        --command "bash experiments/general_peers.sh lraspp" --peer lraspp
    # a leave-one-domain-out model (experiments/general_loo.sh), shipped as navseg_general_without_dhcn:
    python experiments/general_report.py --run runs/general/without_dhcn/navseg_general_512x256 \
        --evals runs/general/eval --command "bash experiments/general_loo.sh dhcn" --left-out dhcn
    # the unpruned control of experiments/general_robustness.sh, shipped as navseg128_general:
    python experiments/general_report.py --run runs/general/navseg128_512x256 --evals runs/general/eval \
        --command "bash experiments/general_robustness.sh" --control

The leave-one-domain-out rows of the doc are every ``without_<domain>_best_int8_tflite`` report
under ``--evals``; the peers' rows every ``<peer>_general_best_keras`` and ``_best_int8_tflite`` one.

Every figure comes from an ``evaluate --datasets-from configs/general_data.yaml`` report under
``--evals`` (one folder per model: ``<run or folder>_<file>``) and the run's metrics.json.
"""

import argparse
import json
import shutil
from pathlib import Path

import yaml

from navseg_keras.lite import zoo_entries

REPO = Path(__file__).resolve().parents[1]
DOMAINS = zoo_entries.DOMAINS
RECOMMENDED_PEERS = ("lraspp", "lraspp_minimalistic")  # docs/reports/navseg_v2.md: the Pareto front on the mix
# (evaluation folder, row label, trained on) in the order of the table.
ROWS = (
    ("saved_models_enet_int8_tflite", "ENet int8 (saved_models/enet)", "CamVid"),
    ("saved_models_navseg128_int8_tflite", "navseg-128 int8 (saved_models/navseg128)", "CamVid"),
    ("saved_models_navseg_pruned_int8_tflite", "navseg pruned int8 (saved_models/navseg_pruned)", "CamVid"),
    ("navseg_general_best_keras", "navseg_general fp32 (saved_models/navseg_general)", "mix"),
    ("navseg_general_best_int8_tflite", "navseg_general int8 (saved_models/navseg_general)", "mix"),
)

# --peer: (what it is, for the card and the table) of each model experiments/general_peers.sh trains on the mix
PEERS = {
    "lraspp": "LR-ASPP on MobileNetV3-Small (Howard et al. 2019)",
    "lraspp_minimalistic": "LR-ASPP on the minimalistic MobileNetV3-Small (ReLU, no squeeze-excite)",
    "fast_scnn": "Fast-SCNN (Poudel et al. 2019)",
    "enet": "ENet (Paszke et al. 2016), the paper's baseline",
    "navseg_v2": "navseg v2 (navseg_keras/model/navseg_v2.py: factorized blocks at 1/8 and 1/16, LR-ASPP's head)",
}


def table_rows(evals):
    """ROWS, then each peer on the mix that has been evaluated."""
    peers = tuple((f"{peer}_general_best_keras" if quant == "fp32" else f"{peer}_general_best_int8_tflite",
                   f"{what.split(' (')[0]} {quant} (saved_models/{peer}_general)", "mix")
                  for peer, what in PEERS.items() for quant in ("fp32", "int8"))
    return ROWS + tuple(row for row in peers if _report(evals, row[0]) is not None)


def _report(evals, folder):
    path = Path(evals) / folder / "report.json"
    return json.loads(path.read_text()) if path.exists() else None


def _cells(report):
    scores = [report["datasets"][d]["scores"]["ground_iou"] for d in DOMAINS]
    return " | ".join(f"{s:.4f}" for s in scores) + f" | {sum(scores) / len(scores):.4f}"



# the --left-out short name: (domain, its name in the table)
LEFT_OUT = {"dhcn": ("dhcn_indoor", "DHCN indoor"), "lums": ("lums_campus", "LUMS campus"), "camvid": ("camvid", "CamVid")}
# --model of a leave-one-domain-out run: (its evaluations' folder prefix, shipped name prefix, recipe name)
LOO_MODELS = {"navseg": ("", "navseg_general", "navseg_general"),
              "lraspp": ("lraspp_", "lraspp_general", "lraspp_general (LR-ASPP MobileNetV3-Small)")}


def config_of(run):
    """The file under configs/ whose train.run_dir is ``run``: the recipe's last step, for the card."""
    for path in sorted((REPO / "configs").glob("*.yaml")):
        train = (yaml.safe_load(path.read_text()) or {}).get("train") or {}
        if train.get("run_dir") == Path(run).as_posix():
            return path.relative_to(REPO).as_posix()
    raise SystemExit(f"error: no file under configs/ has train.run_dir: {run}")


def table(evals):
    lines = ["| model | trained on | CamVid val | LUMS campus val | DHCN indoor val | mean |",
             "|---|---|---|---|---|---|"]
    for folder, label, trained in table_rows(evals):
        report = _report(evals, folder)
        if report is not None:
            lines.append(f"| {label} | {trained} | {_cells(report)} |")
    return "\n".join(lines)


def loo_table(evals):
    """Rows of the leave-one-domain-out models, the left-out domain's cell in bold; and the navseg runs missing."""
    lines = ["| model (int8) | trained on | CamVid val | LUMS campus val | DHCN indoor val |", "|---|---|---|---|---|"]
    missing = []
    for model, (tag, _, recipe) in LOO_MODELS.items():
        for short, (domain, name) in LEFT_OUT.items():
            report = _report(evals, f"{tag}without_{short}_best_int8_tflite")
            if report is None:
                missing += [short] if model == "navseg" else []
                continue
            cells = [f"**{report['datasets'][d]['scores']['ground_iou']:.4f}**" if d == domain else
                     f"{report['datasets'][d]['scores']['ground_iou']:.4f}" for d in DOMAINS]
            kept = " + ".join(n for s_, (d, n) in LEFT_OUT.items() if s_ != short)
            lines.append(f"| {recipe} recipe without {name} | {kept} | {' | '.join(cells)} |")
    return "\n".join(lines), missing


def _run_facts(run):
    """``(config, complexity)`` of a run folder: its config.yaml and metrics.json's complexity counts."""
    config = yaml.safe_load((Path(run) / "config.yaml").read_text())
    return config, json.loads((Path(run) / "metrics.json").read_text())["complexity"]


def _scores(evals, stem):
    """The entry's scores, from the ``<stem>_best_keras`` and ``<stem>_best_int8_tflite`` reports."""
    return zoo_entries.general_scores(_report(evals, f"{stem}_best_keras"), _report(evals, f"{stem}_best_int8_tflite"))


def general_entry(run, evals, command):
    config, c = _run_facts(run)
    return zoo_entries.entry(
        "navseg_general", "the general model (city streets, campus roads, indoor floors)", "recommended", ("int8",),
        c, config["data"]["input_size"], DOMAINS, config_of(config["train"]["run_dir"]), command,
        zoo_entries.general_about(config["train"]["epochs"]), zoo_entries.GENERAL_USE, "general",
        _scores(evals, "navseg_general"))


def peer_entry(run, evals, command, peer):
    config, c = _run_facts(run)
    stem = f"{peer}_general"
    purpose = "recommended" if peer in RECOMMENDED_PEERS else "peer comparison"
    return zoo_entries.entry(
        stem, f"{PEERS[peer]} on the general mix", purpose, ("fp32", "int8"), c, config["data"]["input_size"],
        DOMAINS, config_of(config["train"]["run_dir"]), command,
        zoo_entries.peer_about(PEERS[peer].split(" (")[0], config["model"]["name"], peer), zoo_entries.PEER_USE,
        "general", _scores(evals, stem))


def loo_entry(run, evals, command, left_out, model="navseg"):
    config, c = _run_facts(run)
    domain, name = LEFT_OUT[left_out]
    tag, shipped, recipe = LOO_MODELS[model]
    return zoo_entries.entry(
        f"{shipped}_without_{left_out}", f"the {recipe} recipe without {name} (leave-one-domain-out)", "measurement",
        ("int8",), c, config["data"]["input_size"], [d for d in DOMAINS if d != domain], config_of(config["train"]["run_dir"]), command,
        zoo_entries.loo_about(shipped, left_out), zoo_entries.loo_use(shipped), "general",
        _scores(evals, f"{tag}without_{left_out}"), unseen=[domain])


def control_entry(run, evals, command):
    """The unpruned navseg-128 given navseg_general's mix fine-tuning (the robustness control)."""
    config, c = _run_facts(run)
    return zoo_entries.entry(
        "navseg128_general", "the unpruned navseg-128 given navseg_general's mix fine-tuning (a control)",
        "research control", ("int8",), c, config["data"]["input_size"], DOMAINS, config_of(config["train"]["run_dir"]), command,
        zoo_entries.control_about(config["train"]["epochs"]),
        "A measurement model. Never use the mask as the only safety layer.", "general",
        _scores(evals, "navseg128_general"))


def stage(run, models, entry, quants):
    """``run``'s best.keras (without optimizer state) and its ``quants`` .tflite files as the candidate
    ``models``/NAME* (runs/zoo by default), with its zoo entry as NAME.yaml; ``python experiments/ship.py
    NAME`` then checks it, merges the entry into saved_models/zoo.yaml and renders its card."""
    from navseg_keras.model.io import load_keras_model

    name = entry["name"]
    models.mkdir(parents=True, exist_ok=True)
    load_keras_model(run / "best.keras", compile=False).save(models / f"{name}.keras")
    for quant in quants:
        shutil.copy(run / "tflite" / f"best_{quant}.tflite", models / f"{name}_{quant}.tflite")
    (models / f"{name}.yaml").write_text(yaml.safe_dump(entry, sort_keys=False, width=100))
    print(f"staged {name} in {models} (python experiments/ship.py {name} ships it)")


def write_doc(evals, command, doc):
    loo, missing = loo_table(evals)
    rerun = (f"Not run yet: {', '.join(f'without {LEFT_OUT[m][1]}' for m in missing)} "
             f"(`bash experiments/general_loo.sh {' '.join(missing)}`, about an hour each here)." if missing else "")
    epochs = yaml.safe_load((REPO / "configs" / "general_navseg_pruned.yaml").read_text())["train"]["epochs"]
    Path(doc).write_text(DOC.format(table=table(evals), command=command, loo=loo, rerun=rerun, epochs=epochs,
                                    loo_dhcn=_dhcn(evals, "without_dhcn_best_int8_tflite"),
                                    pruned_dhcn=_dhcn(evals, "saved_models_navseg_pruned_int8_tflite")))


def _dhcn(evals, folder):
    """The DHCN indoor ground IoU of ``folder``'s report, for the doc's text ("not evaluated" without one)."""
    report = _report(evals, folder)
    return f"{report['datasets']['dhcn_indoor']['scores']['ground_iou']:.4f}" if report else "(not evaluated)"


def main():

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--evals", required=True)
    parser.add_argument("--command", required=True)
    parser.add_argument("--models", default=str(REPO / "runs" / "zoo"),
                        help="where the candidate models and zoo entries go (experiments/ship.py ships them)")
    parser.add_argument("--doc", default=str(REPO / "docs" / "reports" / "generalization.md"))
    parser.add_argument("--left-out", choices=sorted(LEFT_OUT), help="ship the leave-one-domain-out model of --run")
    parser.add_argument("--model", choices=sorted(LOO_MODELS), default="navseg", help="the recipe of --left-out's run")
    parser.add_argument("--peer", choices=sorted(PEERS), help="ship the peer trained on the mix in --run")
    parser.add_argument("--control", action="store_true",
                        help="ship --run as navseg128_general, the unpruned control of experiments/general_robustness.sh")
    parser.add_argument("--doc-only", action="store_true", help="rewrite the doc, ship nothing")
    args = parser.parse_args()
    run, models = Path(args.run), Path(args.models)
    general_command = "bash experiments/general.sh"
    if args.control:
        stage(run, models, control_entry(run, args.evals, args.command), ("int8",))
        return
    if args.doc_only or args.left_out or args.peer:
        if args.left_out:
            stage(run, models, loo_entry(run, args.evals, args.command, args.left_out, args.model), ("int8",))
        if args.peer:
            stage(run, models, peer_entry(run, args.evals, args.command, args.peer), ("fp32", "int8"))
        write_doc(args.evals, general_command, args.doc)
        print(f"wrote {args.doc}")
        return
    stage(run, models, general_entry(run, args.evals, args.command), ("int8",))
    write_doc(args.evals, args.command, args.doc)
    print(f"wrote {args.doc}")


DOC = """# Generalization: one model for streets, campus roads and indoor floors

What it shows: how well each shipped model finds the ground on three real domains, scored on each
domain's own val split (ground IoU at the labels' resolution), and what training on all three
together buys. Printed by `{command}`, and for the peers and navseg v2 on the mix by
`bash experiments/general_peers.sh` (experiments/general_report.py reads the
`evaluate --datasets-from configs/general_data.yaml` reports they write).

{table}

- The CamVid models learned from one city; navseg_general learned from the three datasets together,
  each an equal share of the batches (`data.mix: balanced`, so LUMS's 420 frames are not drowned by
  the others), its best epoch chosen on the mean over the three val splits.
- navseg_general is the CamVid navseg_pruned (saved_models/navseg_pruned: navseg-128 trained 30
  epochs at 512x256 on CamVid's train split, L1-pruned to 64 channels in stage 3, then 20 epochs
  taught by itself before pruning) fine-tuned as it is {epochs} epochs on the mix at 512x256
  (configs/general_navseg_pruned.yaml): pruning and distillation happen on CamVid, the mix only
  fine-tunes the finished pruned model. The leave-CamVid-out row below must not start from a CamVid
  model, so it trains from scratch (12 epochs at 256x128, pruned and self-distilled 3, one at 512x256).
- The peers on the mix (experiments/general_peers.sh) learned from the same data from scratch (12
  epochs at 256x128, one at 512x256); their cards are in saved_models/. navseg_general had 50
  CamVid epochs at 512x256 before the mix, so beside them it had more training: the peers started
  from CamVid models were not run.

## A site the model never saw: leave one domain out

The val splits above come from the same places as their train splits (DHCN's are frames of the
same video), so every row but the CamVid ones is an in-domain score. The honest estimate of a new
site is a leave-one-domain-out run: navseg_general's recipe trained on two datasets, scored on the
third (in bold), int8. Printed by `bash experiments/general_loo.sh` (configs/general_without_*;
the same report script). Without CamVid the recipe trains from scratch (its CamVid start would
leak the left-out domain).

{loo}

- A new site that looks like a domain the model learned from costs a few points against the
  in-domain score above: streets without CamVid (learned from campus roads and floors), campus
  roads without LUMS. Indoor floors cost more: the recipe without DHCN scores {loo_dhcn} on the unseen
  building, its CamVid-only start (saved_models/navseg_pruned) {pruned_dhcn}: the difference is what
  fine-tuning on CamVid and campus roads does to a building neither shows. Ten labelled frames of
  the building close the gap (docs/reports/adaptation.md).

{rerun}
"""


if __name__ == "__main__":
    main()
