"""Stages a model trained on the general mix (its files and zoo entry, in runs/zoo) from its run and evaluations;
`python experiments/ship.py NAME` ships it into saved_models/ and renders its card and docs/reports/generalization.md.

    python experiments/stage_general.py --run runs/general/navseg_general_512x256 --evals runs/general/eval \
        --command "bash experiments/general.sh"
    # a peer on the mix (experiments/general_peers.sh), shipped as lraspp_general:
    python experiments/stage_general.py --run runs/general/lraspp_general_512x256 --evals runs/general/eval \
        --command "bash experiments/general_peers.sh lraspp" --peer lraspp
    # a leave-one-domain-out model (experiments/general_loo.sh), shipped as navseg_general_without_dhcn:
    python experiments/stage_general.py --run runs/general/without_dhcn/navseg_general_512x256 \
        --evals runs/general/eval --command "bash experiments/general_loo.sh dhcn" --left-out dhcn
    # the unpruned control of experiments/general_robustness.sh, shipped as navseg128_general:
    python experiments/stage_general.py --run runs/general/navseg128_512x256 --evals runs/general/eval \
        --command "bash experiments/general_robustness.sh" --control

Every figure comes from an ``evaluate --datasets-from configs/general_data.yaml`` report under
``--evals`` (one folder per model: ``<run or folder>_<file>``) and the run's metrics.json.
"""

import argparse
import json
import shutil
from pathlib import Path

import yaml

from navseg_keras.lite.recipe import load_config, to_dict
from navseg_keras.lite.zoo import entries as zoo_entries

REPO = Path(__file__).resolve().parents[1]
DOMAINS = zoo_entries.DOMAINS
RECOMMENDED_PEERS = ("lraspp", "lraspp_minimalistic")  # docs/reports/navseg_v2.md: the Pareto front on the mix

# --peer: (what it is, for the card and the table) of each model experiments/general_peers.sh trains on the mix
PEERS = {
    "lraspp": "LR-ASPP on MobileNetV3-Small (Howard et al. 2019)",
    "lraspp_minimalistic": "LR-ASPP on the minimalistic MobileNetV3-Small (ReLU, no squeeze-excite)",
    "fast_scnn": "Fast-SCNN (Poudel et al. 2019)",
    "enet": "ENet (Paszke et al. 2016), the paper's baseline",
    "navseg_v2": "navseg v2 (navseg_keras/model/navseg_v2.py: factorized blocks at 1/8 and 1/16, LR-ASPP's head)",
}


def _report(evals, folder):
    path = Path(evals) / folder / "report.json"
    return json.loads(path.read_text()) if path.exists() else None


# the --left-out short name: (domain, its name in the table)
LEFT_OUT = {"dhcn": ("dhcn_indoor", "DHCN indoor"), "lums": ("lums_campus", "LUMS campus"), "camvid": ("camvid", "CamVid")}
# --model of a leave-one-domain-out run: (its evaluations' folder prefix, shipped name prefix, recipe name)
LOO_MODELS = {"navseg": ("", "navseg_general", "navseg_general"),
              "lraspp": ("lraspp_", "lraspp_general", "lraspp_general (LR-ASPP MobileNetV3-Small)")}


def config_of(run):
    """The file under configs/ whose train.run_dir is ``run``: the recipe's last step, for the card."""
    for path in sorted((REPO / "configs").glob("*.yaml")):
        if load_config(path).train.run_dir == Path(run).as_posix():
            return path.relative_to(REPO).as_posix()
    raise SystemExit(f"error: no file under configs/ has train.run_dir: {run}")


def _run_facts(run):
    """``(config, complexity)`` of a run folder: its config.yaml and metrics.json's complexity counts."""
    config = to_dict(load_config(Path(run) / "config.yaml"))  # the run's resolved recipe, through the one loader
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


def main():

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--evals", required=True)
    parser.add_argument("--command", required=True)
    parser.add_argument("--models", default=str(REPO / "runs" / "zoo"),
                        help="where the candidate models and zoo entries go (experiments/ship.py ships them)")
    parser.add_argument("--left-out", choices=sorted(LEFT_OUT), help="stage the leave-one-domain-out model of --run")
    parser.add_argument("--model", choices=sorted(LOO_MODELS), default="navseg", help="the recipe of --left-out's run")
    parser.add_argument("--peer", choices=sorted(PEERS), help="stage the peer trained on the mix in --run")
    parser.add_argument("--control", action="store_true",
                        help="stage --run as navseg128_general, the unpruned control of experiments/general_robustness.sh")
    args = parser.parse_args()
    run, models = Path(args.run), Path(args.models)
    if args.control:
        stage(run, models, control_entry(run, args.evals, args.command), ("int8",))
    elif args.left_out:
        stage(run, models, loo_entry(run, args.evals, args.command, args.left_out, args.model), ("int8",))
    elif args.peer:
        stage(run, models, peer_entry(run, args.evals, args.command, args.peer), ("fp32", "int8"))
    else:
        stage(run, models, general_entry(run, args.evals, args.command), ("int8",))


if __name__ == "__main__":
    main()
