"""The experiment scripts' report code: what experiments/prune_ablation.py writes,
experiments/camvid_report.py renders (no training: the arms' scores are made up here)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def load_script(name):
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def arm(final, after, digest):
    return {"right_after_pruning": None if after is None else {"ground_iou": after, "accuracy": 0.5},
            "final": {"ground_iou": final, "accuracy": 0.97}, "params": 75173, "final_model_digest": digest}


def fake_seed(l1, random, scratch, digests=("a", "b", "c")):
    return {"L1 pruning + fine-tune": arm(l1, 0.48, digests[0]),
            "random pruning + fine-tune": arm(random, 0.44, digests[1]),
            "width 64 from scratch": arm(scratch, None, digests[2])}


def test_ablation_over_seeds_renders_mean_std_and_each_seed(tmp_path):
    ablation = load_script("prune_ablation")
    per_seed = {0: fake_seed(0.92, 0.91, 0.93), 1: fake_seed(0.93, 0.90, 0.94), 2: fake_seed(0.94, 0.92, 0.92)}
    overlap = {seed: {"shared": 30 + seed, "of": 64} for seed in per_seed}
    summary = ablation.summarize("python experiments/prune_ablation.py --seeds 0,1,2", "240x176", 18, 12,
                                 per_seed, overlap)
    assert summary["arms"]["L1 pruning + fine-tune"]["ground_iou_mean"] == pytest.approx(0.93)
    assert summary["arms"]["L1 pruning + fine-tune"]["ground_iou_std"] == pytest.approx(0.01)
    assert summary["arms"]["width 64 from scratch"]["right_after_pruning_mean"] is None
    text = ablation.render(json.loads(json.dumps(summary)))  # through JSON, as the report reads it: seed keys become strings
    assert "seeds 0, 1, 2" in text
    assert "| random pruning + fine-tune | 75,173 | 0.4400 | 0.9100 ± 0.0100 | 0.9100 / 0.9000 / 0.9200 | -2.00 |" in text
    assert "| width 64 from scratch | 75,173 | - | 0.9300 ± 0.0100 |" in text
    assert "random pruning + fine-tune -2.00 (beyond 1.00)" in text
    assert "width 64 from scratch +0.00 (within 1.00)" in text
    assert "keep 30 of 64, 31 of 64, 32 of 64 stage-3 stream channels" in text
    assert "Every arm ends with its own weights" in text


def test_ablation_report_says_when_two_arms_end_with_the_same_weights(tmp_path):
    ablation = load_script("prune_ablation")
    summary = ablation.summarize("python experiments/prune_ablation.py", "240x176", 30, 20,
                                 {0: fake_seed(0.9279, 0.9279, 0.93, digests=("a", "a", "c"))},
                                 {0: {"shared": 40, "of": 64}})
    assert summary["arms"]["L1 pruning + fine-tune"]["ground_iou_std"] is None
    text = ablation.render(json.loads(json.dumps(summary)))
    assert "one seed" in text and "Some arms end with the same weights" in text


def test_model_card_titles_say_how_each_pruned_model_was_made():
    cards = load_script("stage_camvid")

    def config(epoch, init_from, teacher, decoder="enet"):
        return {"model": {"decoder": decoder}, "prune": {"enabled": True, "epoch": epoch},
                "train": {"init_from": init_from},
                "distill": {"teacher": teacher}}

    assert cards.pruned_title(config(10, None, "runs/camvid_512x256/enet/best.keras")) == (
        "navseg-128 trained for 10 epochs, then pruned to 64 channels in stage 3 by L1, fine-tuned with ENet "
        "as distillation teacher")
    assert cards.pruned_title(config(0, "saved_models/navseg128.keras", "before_prune")) == (
        "navseg-128 trained, then pruned to 64 channels in stage 3 by L1, fine-tuned with the model before "
        "pruning as distillation teacher")
    skip = cards.pruned_title(config(10, None, None, decoder="skip"))
    assert skip.startswith("navseg-128 with the skip decoder (not the paper's), trained for 10 epochs")
    assert skip.endswith("fine-tuned on the labels")


def _domain_report(path, ious):
    path.mkdir(parents=True)
    path.joinpath("report.json").write_text(json.dumps(
        {"datasets": {d: {"scores": {"ground_iou": v}} for d, v in ious.items()}}))


def test_pareto_on_the_general_mix_scores_each_run_by_its_mean_over_the_domains(tmp_path):
    """bench/pareto.py --evals: each <name>_512x256 run with exported files, fp32 scored by its
    .keras report and int8 by its int8 report, ranked on the mean over the datasets; a run
    without reports is left out."""
    spec = importlib.util.spec_from_file_location("pareto", EXPERIMENTS.parent / "bench" / "pareto.py")
    pareto = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pareto)
    runs, evals = tmp_path / "runs", tmp_path / "eval"
    for run in ("lraspp_general_512x256", "navseg_v2_general_512x256", "lraspp_256x128"):
        (runs / run / "tflite").mkdir(parents=True)
        for quant in ("fp32", "int8"):
            (runs / run / "tflite" / f"best_{quant}.tflite").write_bytes(b"")
    _domain_report(evals / "lraspp_general_best_keras", {"camvid": 0.90, "lums_campus": 0.96, "dhcn_indoor": 0.93})
    _domain_report(evals / "lraspp_general_best_int8_tflite", {"camvid": 0.89, "lums_campus": 0.95, "dhcn_indoor": 0.92})
    _domain_report(evals / "navseg_v2_general_best_keras", {"camvid": 0.93, "lums_campus": 0.96, "dhcn_indoor": 0.96})
    entries = pareto.collect_general(runs, evals)
    assert [(e["run"], e["quant"]) for e in entries] == [
        ("lraspp_general", "fp32"), ("lraspp_general", "int8"), ("navseg_v2_general", "fp32")]
    assert entries[0]["ground_iou"] == pytest.approx(0.93) and entries[0]["camvid_iou"] == 0.90
    for entry, ms in zip(entries, (4.0, 9.0, 5.0), strict=True):
        entry["ms"] = ms
    assert [(e["run"], e["quant"]) for e in pareto.front(entries)] == [("lraspp_general", "fp32"),
                                                                       ("navseg_v2_general", "fp32")]


def _shipped_run(tmp_path, config_text, params, stem, keras_scores, int8_scores):
    """A run folder (config.yaml, metrics.json) and the fp32 and int8 evaluations of ``stem``."""
    run, evals = tmp_path / "run", tmp_path / "eval"
    run.mkdir()
    run.joinpath("config.yaml").write_text(config_text)
    run.joinpath("metrics.json").write_text(json.dumps(
        {"complexity": {"total_params": params, "trainable_params": params - 8000, "macs": 95_000_000}}))
    for folder, scores in ((f"{stem}_best_keras", keras_scores), (f"{stem}_best_int8_tflite", int8_scores)):
        _domain_report(evals / folder, dict(zip(("camvid", "lums_campus", "dhcn_indoor"), scores, strict=True)))
    return run, evals


def _rendered(entry):
    """The card the zoo renders from a staged entry (checked against the shipped zoo's datasets)."""
    from navseg_keras.lite.zoo.catalog import load_zoo, parse_model, render_card

    zoo = load_zoo(EXPERIMENTS.parent / "saved_models")
    return render_card(zoo, parse_model(entry, zoo, "the staged entry"))


def test_a_peer_on_the_mix_is_staged_with_its_scores_data_and_config(tmp_path):
    report = load_script("stage_general")
    run, evals = _shipped_run(tmp_path, "model: {name: lraspp_mobilenetv3_small}\ndata: {input_size: 512x256}\n"
                              "train: {run_dir: runs/general/lraspp_general_512x256}\n",
                              208380, "lraspp_general", (0.9, 0.96, 0.93), (0.89, 0.95, 0.92))
    entry = report.peer_entry(run, evals, "bash experiments/general_peers.sh lraspp", "lraspp")
    assert entry["scores"]["int8"]["lums_campus"] == {"ground_iou": 0.95} and entry["purpose"] == "recommended"
    card = _rendered(entry)
    assert "| int8 `.tflite` | 0.8900 | 0.9500 | 0.9200 | 0.9200 |" in card
    assert "- Config: `configs/general_lraspp_512.yaml`" in card and "CC BY 4.0" in card
    assert "For research use only: CamVid's terms" in card
    assert "load with `navseg_keras.load_keras_model(path)`" in card
    assert (EXPERIMENTS.parent / "configs" / "general_lraspp_512.yaml").is_file()

    from navseg_keras.model.builders import build_model

    build_model("lraspp_mobilenetv3_small", input_shape=(64, 128, 3)).save(run / "best.keras")
    (run / "tflite").mkdir()
    for quant in ("fp32", "int8"):
        (run / "tflite" / f"best_{quant}.tflite").write_bytes(quant.encode())
    models = tmp_path / "models"
    for _ in range(2):  # staging again replaces the files
        report.stage(run, models, entry, ("fp32", "int8"))
    assert (models / "lraspp_general_int8.tflite").read_bytes() == b"int8" and (models / "lraspp_general.keras").is_file()
    assert yaml.safe_load((models / "lraspp_general.yaml").read_text()) == entry


def test_a_left_out_domain_is_named_unseen_and_left_out_of_the_data(tmp_path):
    report = load_script("stage_general")
    run, evals = _shipped_run(tmp_path, "data: {input_size: 512x256}\n"
                              "train: {run_dir: runs/general/without_dhcn/navseg_general_512x256}\n",
                              75173, "without_dhcn", (0.94, 0.95, 0.84), (0.939, 0.949, 0.8366))
    entry = report.loo_entry(run, evals, "bash experiments/general_loo.sh dhcn", "dhcn")
    assert entry["name"] == "navseg_general_without_dhcn" and entry["unseen"] == ["dhcn_indoor"]
    assert entry["data"] == ["camvid", "lums_campus"]
    card = _rendered(entry)
    assert "ground IoU; DHCN indoor unseen)" in card and "DHCN dataset" not in card


def test_each_general_card_names_the_config_that_trains_its_run():
    report = load_script("stage_general")
    assert report.config_of("runs/general/navseg_general_512x256") == "configs/general_navseg_pruned.yaml"
    assert report.config_of("runs/general/without_camvid/navseg_general_512x256") == \
        "configs/general_without_camvid_navseg_pruned_512.yaml"
    with pytest.raises(SystemExit, match="no file under configs/ has train.run_dir: runs/nowhere"):
        report.config_of("runs/nowhere")


def test_the_generalization_doc_is_rendered_from_the_zoo_with_the_unseen_domain_in_bold():
    from navseg_keras.lite.zoo.catalog import load_zoo
    from navseg_keras.lite.zoo.report import render_generalization

    zoo = load_zoo(EXPERIMENTS.parent / "saved_models")
    zoo.model("navseg_general_without_dhcn").scores["int8"]["dhcn_indoor"]["ground_iou"] = 0.8531
    text = render_generalization(zoo)
    assert ("| [navseg_general_without_dhcn](../../saved_models/navseg_general_without_dhcn.md) | CamVid + LUMS "
            "campus | 0.9392 | 0.9496 | **0.8531** |") in text
    assert "without DHCN scores 0.8531" in text and "(saved_models/navseg_pruned) 0.8702" in text


def test_the_unpruned_control_gets_an_entry_that_names_its_config_and_its_scores(tmp_path):
    report = load_script("stage_general")
    run, evals = _shipped_run(tmp_path, "data: {input_size: 512x256}\ntrain: {epochs: 3, run_dir: runs/general/navseg128_512x256}\n",
                              198341, "navseg128_general", (0.938, 0.945, 0.938), (0.937, 0.944, 0.936))
    card = _rendered(report.control_entry(run, evals, "bash experiments/general_robustness.sh"))
    assert "| int8 `.tflite` | 0.9370 | 0.9440 | 0.9360 | 0.9390 |" in card
    assert "- Config: `configs/general_navseg128.yaml`" in card and "(3 epochs at 512x256 on the mix)" in card
    assert "CC BY 4.0" in card


def test_a_camvid_entry_states_its_int8_scores_on_the_general_mixs_other_domains(tmp_path):
    """stage_camvid measures the int8 file on the general mix (ship.py re-measures the same figures): a
    reshipped CamVid card keeps its lums_campus and dhcn_indoor scores instead of losing them."""
    from navseg_keras.lite.zoo.catalog import load_zoo, other_scores, parse_model

    cards = load_script("stage_camvid")
    run = tmp_path / "run"
    scores = {"recall": 0.98, "precision": 0.94, "accuracy": 0.97, "ground_iou": 0.93, "mean_iou": 0.94}
    for folder in ("eval_best_keras", "eval_best_int8_tflite"):
        (run / folder).mkdir(parents=True)
        (run / folder / "report.json").write_text(json.dumps({"scores": scores}))
    (run / "metrics.json").write_text(json.dumps({"epochs": 3, "complexity": {"total_params": 75173,
                                                                              "trainable_params": 69893,
                                                                              "macs": 271e6}}))
    config = {"data": {"input_size": "512x256"}, "model": {"decoder": "enet"}, "prune": {}, "train": {},
              "distill": {"teacher": None}}
    staged = cards.entry("navseg128", "navseg-128", run, "bash experiments/camvid.sh", config,
                         {"camvid": 0.9288, "lums_campus": 0.9282, "dhcn_indoor": 0.8702})
    model = parse_model(staged, load_zoo(EXPERIMENTS.parent / "saved_models" / "zoo.yaml"), "the staged entry")
    assert other_scores(model) == {"lums_campus": 0.9282, "dhcn_indoor": 0.8702}


def _camvid_runs(root):
    """A made-up experiments/camvid.sh run folder: every file camvid_report.py reads, no model trained."""
    from navseg_keras.lite.recipe import load_config, save_config

    scores = {"recall": 0.98, "precision": 0.95, "accuracy": 0.97, "ground_iou": 0.93, "mean_iou": 0.94}
    profile = []
    for i, key in enumerate(("enet", "navseg128", "navseg_pruned", "navseg_skip_pruned")):
        run = root / key
        (run / "tflite").mkdir(parents=True)
        config = load_config(overrides=["data.input_size=512x256", "distill.teacher=runs/x/enet/best.keras",
                                        "prune.epoch=10"])
        save_config(config, run / "config.yaml")
        run.joinpath("metrics.json").write_text(json.dumps({"epochs": 30, "complexity": {
            "total_params": 300_000 - 100_000 * i, "trainable_params": 290_000 - 100_000 * i, "macs": 9e8 - 2e8 * i}}))
        run.joinpath("best.keras").write_bytes(b"k" * (4096 - 1024 * i))
        for tag, shift in (("best_keras", 0.0), ("best_int8_tflite", -0.001)):
            (run / f"eval_{tag}").mkdir()
            (run / f"eval_{tag}" / "report.json").write_text(json.dumps(
                {"scores": {k: v + shift - 0.01 * i for k, v in scores.items()}}))
        files = {}
        for quant in ("fp32", "int8"):
            (run / "tflite" / f"best_{quant}.tflite").write_bytes(quant.encode())
            files[quant] = {"pixel_agreement": 0.999, "ground_iou_keras": 0.93, "ground_iou_tflite": 0.929,
                            "xnnpack": {"delegated": 10, "nodes": 12, "not_delegated_ops": ["PRELU"]}}
            profile.append({"model": str(run / "tflite" / f"best_{quant}.tflite"), "kind": quant, "threads": 1,
                            "params": 1000 * (i + 1), "macs": 5e8, "size_kb": 100.0 * (i + 1),
                            "mean_ms": 20.0 + 10 * i, "p50_ms": 20.0 + 10 * i, "p90_ms": 21.0 + 10 * i,
                            "fps": 50.0, "peak_rss_mb": 100.0})
        (run / "tflite" / "export_report.json").write_text(json.dumps({"files": files}))
    profile = [row for row in profile if "skip" not in row["model"]]  # camvid.sh profiles the paper's three
    (root / "profile").mkdir()
    (root / "profile" / "profile.json").write_text(json.dumps(profile))
    stage = {"complexity": {"total_params": 75173, "macs": 2.8e8}, "file_kb": 1144.7,
             "val": {"ground_iou": 0.45, "accuracy": 0.53}}
    (root / "navseg_pruned" / "prune_report.json").write_text(json.dumps(
        {"at_epoch": 10, "before": stage, "after_pruning": stage, "after_finetune": stage}))


def test_the_camvid_report_renders_from_its_kept_data_as_from_the_runs(tmp_path):
    """camvid_report.py keeps every figure it reads (results.json): rendering that JSON again writes the same
    page, and a score changed in a run's report is a changed page."""
    report = load_script("camvid_report")
    runs = tmp_path / "camvid_512x256"
    _camvid_runs(runs)
    data = report.collect(runs, "bash experiments/camvid.sh", 0, "camvid")
    page = report.markdown(data)
    assert page == report.markdown(json.loads(json.dumps(data)))
    assert "| ENet | fp32 .keras | 0.9800 | 0.9500 | 0.9700 | 0.9300 | 0.9400 |" in page
    assert "| navseg-128 | int8 | 1 | 30.00 | 31.00 | 50.0 | 2,000 | 0.500 | 200.0 | 100.0 | 1.500 | 2.000 |" in page
    assert "- navseg skip pruned vs navseg pruned, ground IoU: 0.9000 vs 0.9100 (-1.00 points" in page
    assert "- enet int8 vs fp32 ground IoU: -0.10 points" in page
    assert "| ENet | int8 | 0.99900 | 0.9300 | 0.9290 | 10/12 | PRELU |" in page
    assert "(pruning.md)" in page and len(data["files"]) == 12
    evaluation = runs / "navseg128" / "eval_best_keras" / "report.json"
    moved = json.loads(evaluation.read_text())
    moved["scores"]["ground_iou"] += 0.01
    evaluation.write_text(json.dumps(moved))
    again = report.collect(runs, "bash experiments/camvid.sh", 0, "camvid")
    assert report.markdown(again) != page


def test_decoder_compare_names_run_folders_scores_their_int8_export_and_keeps_each_files_digest(tmp_path):
    """experiments/shallow.sh hands decoder_compare.py run folders' best.keras: each row is named by its folder,
    the int8 file export left in the run's tflite/ is scored too, and the data keeps the SHA-256 of each
    scored file (what a reader checks a row against)."""
    import subprocess
    import sys

    from conftest import random_navseg64
    from fixtures import folder_dataset

    from navseg_keras.export import convert
    from navseg_keras.lite.core.provenance import sha256

    model = random_navseg64((32, 64))
    for run in ("skip", "paper"):
        (tmp_path / run / "tflite").mkdir(parents=True)
        model.save(tmp_path / run / "best.keras")
    int8 = tmp_path / "skip" / "tflite" / "best_int8.tflite"
    int8.write_bytes(convert(model, "int8", np.random.default_rng(0).random((4, 32, 64, 3), dtype=np.float32)))
    scenes = folder_dataset(tmp_path / "scenes", count=3, height=32, width=64)
    page = tmp_path / "page.md"
    page.write_text("<!-- generated: t -->\n<!-- /generated: t -->\n")
    done = subprocess.run([sys.executable, str(EXPERIMENTS / "decoder_compare.py"), "--models",
                           str(tmp_path / "skip" / "best.keras"), str(tmp_path / "paper" / "best.keras"),
                           "--data", f"folder:{scenes}", "--runs", "2", "--publish", f"{page}#t"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = json.loads((tmp_path / "data" / "t.json").read_text())["rows"]
    assert [(r["name"], r["file"]) for r in rows] == [("skip", "fp32"), ("skip", "int8"), ("paper", "fp32")]
    assert rows[1]["scored_file"] == str(int8) and rows[1]["sha256"] == sha256(int8)
    assert rows[2]["sha256"] == sha256(tmp_path / "paper" / "best.keras")
    assert "| skip | int8 |" in page.read_text()
