"""Structural L1 pruning: exactness against zeroed filters, sizes, the training integration."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from navseg_keras.model.builders import build_navseg
from navseg_keras.model.complexity import complexity
from navseg_keras.training.filter_pruning import (
    PruningError,
    apply_plan,
    filter_l1,
    l1_statistics,
    make_plan,
    zero_removed,
)

SHAPE = (64, 128, 3)


def _randomized(model, seed=0):
    """Non-trivial batch-norm statistics and scales, so that leaks would show."""
    rng = np.random.default_rng(seed)
    for weight in model.weights:
        path = weight.path
        if "moving_variance" in path or "gamma" in path:
            weight.assign(rng.uniform(0.5, 1.5, weight.shape))
        elif "moving_mean" in path or "beta" in path:
            weight.assign(rng.normal(0, 0.2, weight.shape))
    return model


@pytest.mark.parametrize("method, decoder", [("l1", "enet"), ("random", "enet"), ("l1", "skip")])
def test_pruned_model_equals_original_with_removed_filters_zeroed(method, decoder):
    model = _randomized(build_navseg(SHAPE, width=128, decoder=decoder))
    stages = ("stage3", "stage4") if decoder == "enet" else ("stage3",)
    plan = make_plan(model, 0.5, stages, method, seed=3)
    pruned = apply_plan(model, plan)
    reference = zero_removed(model, plan)
    x = np.random.default_rng(1).uniform(size=(2, *SHAPE)).astype(np.float32)
    np.testing.assert_allclose(pruned(x, training=False), reference(x, training=False), atol=1e-5)
    # Without zeroing, the removed filters mattered: the check above is not vacuous.
    assert np.abs(np.asarray(model(x, training=False)) - np.asarray(reference(x, training=False))).max() > 1e-3


def test_default_plan_gives_the_width64_layout():
    model = build_navseg((256, 512, 3), width=128)
    pruned = apply_plan(model, make_plan(model))
    target = complexity(build_navseg((256, 512, 3), width=64))
    got = complexity(pruned)
    assert got.total_params == target.total_params
    # The downsampling shortcut's channel map (a constant 1x1 conv) is the only extra cost.
    map_macs = 32 * 64 * 64 * 64
    assert target.macs <= got.macs <= target.macs + map_macs
    assert pruned.get_layer("stage3_block07").filters == 64
    assert pruned.get_layer("stage3_block07").internal == 16
    assert pruned.get_layer("stage4_block00").input[0].shape[-1] == 64


def test_default_plan_gives_the_width64_skip_decoder_layout():
    model = build_navseg((256, 512, 3), width=128, decoder="skip")
    pruned = apply_plan(model, make_plan(model))
    assert complexity(pruned).total_params == complexity(build_navseg((256, 512, 3), width=64,
                                                                      decoder="skip")).total_params
    assert pruned.get_layer("stage4_block00").main.kernel.shape == (1, 1, 64, 64)


def test_l1_plan_keeps_the_strongest_stream_channels():
    model = build_navseg(SHAPE, width=128)
    blocks = [model.get_layer(f"stage3_block{i:02d}") for i in range(18)]
    strong = [5, 77, 100]
    for block in blocks:
        kernel = np.asarray(block.expand.kernel) * 0.01
        kernel[..., strong] = 1.0
        block.expand.kernel.assign(kernel)
    plan = make_plan(model, 0.5)
    assert set(strong) <= set(plan.stream_keep["stage3"].tolist())
    assert len(plan.stream_keep["stage3"]) == 64


def test_pruned_model_saves_and_exports(tmp_path):
    from navseg_keras.export import convert
    from navseg_keras.tfkeras import keras

    model = _randomized(build_navseg(SHAPE, width=128))
    pruned = apply_plan(model, make_plan(model))
    pruned.save(tmp_path / "p.keras")
    reloaded = keras.saving.load_model(tmp_path / "p.keras", safe_mode=True)
    x = np.random.default_rng(2).uniform(size=(1, *SHAPE)).astype(np.float32)
    np.testing.assert_array_equal(reloaded(x, training=False), pruned(x, training=False))
    assert len(convert(pruned, "fp32")) > 0


def test_bad_requests():
    model = build_navseg(SHAPE, width=128)
    with pytest.raises(PruningError, match="fraction=1.5"):
        make_plan(model, 1.5)
    with pytest.raises(PruningError, match="no factorized blocks in 'stage9'"):
        make_plan(model, 0.5, ("stage9",))
    with pytest.raises(PruningError, match="unknown pruning method"):
        make_plan(model, 0.5, method="taylor")


def test_l1_statistics_cover_every_stage():
    rows = l1_statistics(build_navseg(SHAPE, width=128))
    assert {r["stage"] for r in rows} == {"stage2", "stage3", "stage4", "stage5"}
    row = next(r for r in rows if r["layer"] == "stage3_block01_expand")
    assert row["filters"] == 128
    assert filter_l1(np.ones((1, 1, 4, 3))).tolist() == [4.0, 4.0, 4.0]


@pytest.mark.slow
def test_training_run_prunes_and_fine_tunes_distilling_the_model_before_pruning(tmp_path, capsys):
    """One run covers pruning inside training, distillation in fine-tuning, and resuming it."""
    from navseg_keras.train import main
    from navseg_keras.training.distill import DistillationLoss
    from navseg_keras.training.run_dir import load_checkpoint

    run = tmp_path / "run"
    sets = ["model.width=128", "data.input_size=128x64", "data.synthetic_train=8", "data.synthetic_val=4",
            "train.batch_size=4", "train.tensorboard=false", "train.epochs=2", "prune.enabled=true",
            "prune.epoch=1", "distill.teacher=before_prune", f"train.run_dir={run}",
            f"data.dataset=synthetic:{tmp_path / 'cache'}"]
    assert main([arg for s in sets for arg in ("--set", s)]) == 0
    assert f"distilling from {run / 'before_prune.keras'}" in capsys.readouterr().out
    for name in ("before_prune.keras", "pruned.keras", "best.keras", "prune_report.json", "metrics.json"):
        assert (run / name).exists(), name
    report = json.loads((run / "prune_report.json").read_text())
    assert report["after_pruning"]["complexity"]["total_params"] < 0.5 * report["before"]["complexity"]["total_params"]
    assert "after_finetune" in report
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["complexity"]["total_params"] == report["after_pruning"]["complexity"]["total_params"]
    assert isinstance(load_checkpoint(run / "last.keras").loss, DistillationLoss)
    assert json.loads((run / "state.json").read_text())["phase"] == "finetune"
    # A fresh process (evaluate, export, a resumed run) loads the distilled checkpoint too.
    probe = ("from navseg_keras.training.run_dir import load_checkpoint; import sys; "
             "print(type(load_checkpoint(sys.argv[1]).loss).__name__)")
    loaded = subprocess.run([sys.executable, "-c", probe, str(run / "last.keras")], capture_output=True, text=True,
                            cwd=REPO)
    assert loaded.stdout.strip().splitlines()[-1:] == ["DistillationLoss"], loaded.stderr[-2000:]
    # Repeating the command resumes the finished run instead of refusing its config.
    assert main([arg for s in sets for arg in ("--set", s)]) == 0
    assert "already finished 2 epochs" in capsys.readouterr().out


@pytest.mark.slow
def test_prune_cli_analyze_and_apply(tmp_path, capsys):
    from navseg_keras.prune import main

    build_navseg(SHAPE, width=128).save(tmp_path / "m.keras")
    assert main(["analyze", "--model", str(tmp_path / "m.keras"), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "stage3_block01_expand" in out and "stage3" in out
    assert (tmp_path / "l1_distributions.png").stat().st_size > 1000
    assert main(["apply", "--model", str(tmp_path / "m.keras"), "--out", str(tmp_path / "p.keras")]) == 0
    assert (tmp_path / "p.keras").exists()
    assert main(["apply", "--model", str(tmp_path / "m.keras"), "--out", str(tmp_path / "q.keras"),
                 "--stages", "stage9"]) == 2
