"""Structural L1-norm filter pruning (Li et al. 2016) of navseg's factorized stages.

Filters are ranked by the L1 norm of their kernels; the weakest are removed together with the
feature maps they produce and the input channels of every layer that reads those maps. The
result is a narrower dense model (its config rebuilt with fewer channels and the kept weights
copied), not a masked one.

Two kinds of channels are pruned:

- A block's internal (projection) channels: projection filter ``k``, its batch norm, depthwise
  channel ``k`` and the expansion's input channel ``k``. Chosen per block.
- A stage's residual stream: every block of the stage adds into it, so the kept stream channels
  are chosen once for the stage, by the L1 norm of each stream channel's expansion filters summed
  over the stage's blocks, and applied to every block's expansion, batch norm, the identity
  shortcuts, the next block's projection input, and the decoder block that reads the stage.

Only stage 3 (the 128-channel stage of Table 1) has a prunable stream: the streams of stages 2,
4 and 5 are tied to the decoder's max-unpooling (or, with the skip decoder, its addition), which
pairs the encoder tensor's channels one to one. Their internal channels can still be pruned.

The downsampling block's shortcut (max-pool, then zero channel padding) copies stage-2 channel
``i`` into stream channel ``i``. After pruning, the kept stream channel ``j`` came from original
channel ``K[j]``, so the pruned block carries an explicit ``shortcut_map`` (``K[j]`` when it was a
padded input channel, else -1), which keeps the pruned model exactly equal to the original with
the removed filters zeroed.
"""

import copy
from dataclasses import dataclass, field

import numpy as np

from navseg_keras.lite.core.errors import UserError
from navseg_keras.model.layers import FactorizedBlock, SkipUpsampleBlock, UpsampleBlock
from navseg_keras.tfkeras import keras

STREAM_STAGES = ("stage3",)
METHODS = ("l1", "random")  # random: the ablation's control


class PruningError(UserError, ValueError):
    """A pruning request the model cannot take."""


@dataclass
class PrunePlan:
    """Which channels survive: per-stage stream channels and per-block internal channels."""

    stream_keep: dict = field(default_factory=dict)  # stage -> sorted kept stream channels
    internal_keep: dict = field(default_factory=dict)  # block name -> sorted kept internal channels

    def as_dict(self):
        return {"stream_keep": {k: list(map(int, v)) for k, v in self.stream_keep.items()},
                "internal_keep": {k: list(map(int, v)) for k, v in self.internal_keep.items()}}


def filter_l1(kernel):
    """Li et al.'s score: the L1 norm of each output filter of a conv kernel (last axis)."""
    kernel = np.asarray(kernel)
    return np.abs(kernel).reshape(-1, kernel.shape[-1]).sum(axis=0)


def stage_blocks(model, stage):
    return [layer for layer in model.layers if layer.name.startswith(f"{stage}_block")
            and isinstance(layer, (FactorizedBlock, UpsampleBlock))]


def _factorized(model, stage):
    blocks = [b for b in stage_blocks(model, stage) if isinstance(b, FactorizedBlock)]
    if not blocks:
        raise PruningError(f"model {model.name} has no factorized blocks in {stage!r}; pruning applies to "
                           "navseg models (stages stage2 .. stage5)")
    return blocks


def _keep(scores, fraction, method, rng):
    count = len(scores)
    kept = max(1, int(round(count * (1.0 - fraction))))
    if method == "l1":
        order = np.argsort(-np.asarray(scores), kind="stable")
    elif method == "random":
        order = rng.permutation(count)
    else:
        raise PruningError(f"unknown pruning method {method!r}; use {' or '.join(METHODS)}")
    return np.sort(order[:kept])


def make_plan(model, fraction=0.5, stages=("stage3",), method="l1", seed=0, prune_internal=True):
    """Chooses the channels to keep; see the module docstring for what is pruned where."""
    if not 0.0 < fraction < 1.0:
        raise PruningError(f"Expected a fraction in (0, 1). Received: fraction={fraction}")
    rng = np.random.default_rng(seed)
    plan = PrunePlan()
    for stage in stages:
        blocks = _factorized(model, stage)
        if stage in STREAM_STAGES:
            scores = sum(filter_l1(block.expand.kernel) for block in blocks)
            plan.stream_keep[stage] = _keep(scores, fraction, method, rng)
        if prune_internal:
            for block in blocks:
                plan.internal_keep[block.name] = _keep(filter_l1(block.project.kernel), fraction, method, rng)
    return plan


def _take(array, axis, index):
    return array if index is None else np.take(array, index, axis=axis)


def _per_channel(layer, index):
    """Slices every weight of a per-channel layer (BN, PReLU) on its last axis."""
    return [_take(w, -1, index) for w in layer.get_weights()]


def _conv(layer, in_index, out_index, depthwise=False):
    weights = layer.get_weights()
    kernel = _take(weights[0], 2, in_index if not depthwise else out_index)
    if not depthwise:
        kernel = _take(kernel, 3, out_index)
    return [kernel] + [_take(b, 0, out_index) for b in weights[1:]]


def _block_weights(old, stream_in, internal, stream_out):
    """New weights for each sublayer of a FactorizedBlock, keyed by sublayer attribute."""
    return {
        "project": _conv(old.project, stream_in, internal),
        "project_bn": _per_channel(old.project_bn, internal),
        "project_act": _per_channel(old.project_act, internal),
        "dw": _conv(old.dw, None, internal, depthwise=True),
        "dw_bn": _per_channel(old.dw_bn, internal),
        "dw_act": _per_channel(old.dw_act, internal),
        "expand": _conv(old.expand, internal, stream_out),
        "expand_bn": _per_channel(old.expand_bn, stream_out),
        "out_act": _per_channel(old.out_act, stream_out),
    }


def _shortcut_map(keep, in_channels):
    mapping = [int(c) if c < in_channels else -1 for c in keep]
    padded_prefix = list(range(min(in_channels, len(keep))))
    if mapping[: len(padded_prefix)] == padded_prefix and all(m == -1 for m in mapping[len(padded_prefix):]):
        return None  # plain zero padding already places every channel
    return mapping


def _stream_readers(decoder_block):
    """The convolutions of a decoder entry block that read the pruned stage's stream."""
    return ("main",) if isinstance(decoder_block, SkipUpsampleBlock) else ("main", "project")


def _reader_rest(decoder_block):
    """A decoder entry block's other weighted sublayers, copied unchanged."""
    if isinstance(decoder_block, SkipUpsampleBlock):
        return ("main_bn", "out_act")
    return ("main_bn", "project_bn", "project_act", "up", "up_bn", "up_act", "expand", "expand_bn",
            "out_act")


def apply_plan(model, plan):
    """Builds the narrower model of ``plan`` and copies the kept weights into it."""
    config = copy.deepcopy(model.get_config())
    by_name = {layer.name: layer for layer in model.layers}
    stream_of_block, reader_of_stage = {}, {}
    for stage, keep in plan.stream_keep.items():
        for block in _factorized(model, stage):
            stream_of_block[block.name] = (stage, keep)
        next_stage = f"stage{int(stage[-1]) + 1}_block00"
        reader_of_stage[next_stage] = keep
    for entry in config["layers"]:
        # Rebuilt from the new inputs rather than the recorded (unpruned) input shapes.
        entry.pop("build_config", None)
        name, layer_config = entry["config"]["name"], entry["config"]
        if name in plan.internal_keep:
            layer_config["internal_channels"] = len(plan.internal_keep[name])
        if name in stream_of_block:
            _, keep = stream_of_block[name]
            layer_config["filters"] = len(keep)
            if layer_config.get("downsample"):
                in_channels = by_name[name].input.shape[-1]
                layer_config["shortcut_map"] = _shortcut_map(keep, in_channels)
    pruned = keras.Model.from_config(config)
    for layer in pruned.layers:
        old = by_name[layer.name]
        if layer.name in stream_of_block or layer.name in plan.internal_keep:
            keep = stream_of_block.get(layer.name, (None, None))[1]
            stream_in = None if getattr(old, "downsample", False) else keep
            weights = _block_weights(old, stream_in, plan.internal_keep.get(layer.name), keep)
            for attribute, values in weights.items():
                getattr(layer, attribute).set_weights(values)
        elif layer.name in reader_of_stage:
            keep = reader_of_stage[layer.name]
            for attribute in _stream_readers(old):
                getattr(layer, attribute).set_weights(_conv(getattr(old, attribute), keep, None))
            for attribute in _reader_rest(old):
                getattr(layer, attribute).set_weights(getattr(old, attribute).get_weights())
        else:
            layer.set_weights(old.get_weights())
    return pruned


def removal_masks(model, plan):
    """``(variable, 0/1 mask)`` pairs of ``model`` that zero what ``plan`` removes: the removed
    filters, their biases and batch-norm scale and shift, and the input channels that read
    removed maps. With them applied the model computes what the pruned model computes."""
    masks = []

    def mask(variable, axis, drop):
        values = np.ones(variable.shape, np.float32)
        index = [slice(None)] * len(variable.shape)
        index[axis] = drop
        values[tuple(index)] = 0.0
        masks.append((variable, values))

    def conv(layer, axis, drop, bias=False):
        mask(layer.kernel, axis, drop)
        if bias and layer.use_bias:
            mask(layer.bias, 0, drop)

    def batch_norm(layer, drop):
        mask(layer.gamma, 0, drop)
        mask(layer.beta, 0, drop)

    for name, keep in plan.internal_keep.items():
        block = model.get_layer(name)
        drop = np.setdiff1d(np.arange(block.internal), keep)
        conv(block.project, 3, drop, bias=True)
        batch_norm(block.project_bn, drop)
        conv(block.dw, 2, drop, bias=True)
        batch_norm(block.dw_bn, drop)
        conv(block.expand, 2, drop)
    for stage, keep in plan.stream_keep.items():
        blocks = _factorized(model, stage)
        drop = np.setdiff1d(np.arange(blocks[0].filters), keep)
        for block in blocks:
            conv(block.expand, 3, drop, bias=True)
            batch_norm(block.expand_bn, drop)
            if not block.downsample:
                conv(block.project, 2, drop)
        reader = model.get_layer(f"stage{int(stage[-1]) + 1}_block00")
        for attribute in _stream_readers(reader):
            conv(getattr(reader, attribute), 2, drop)
    return masks


def zero_removed(model, plan):
    """A copy of ``model`` with :func:`removal_masks` applied: what the pruned model computes, at
    the original width."""
    clone = keras.Model.from_config(model.get_config())
    clone.set_weights(model.get_weights())
    for variable, values in removal_masks(clone, plan):
        variable.assign(np.asarray(variable) * values)
    return clone


def l1_statistics(model):
    """Per-layer filter L1 statistics of every factorized and upsample block's convolutions."""
    rows = []
    for layer in model.layers:
        if not isinstance(layer, (FactorizedBlock, UpsampleBlock)):
            continue
        stage = layer.name.split("_")[0]
        convs = [("project", layer.project), ("expand", layer.expand)]
        convs += [("dw", layer.dw)] if isinstance(layer, FactorizedBlock) else [("main", layer.main)]
        for role, conv in convs:
            norms = filter_l1(conv.kernel)
            if role == "dw":
                norms = np.abs(np.asarray(conv.kernel)).reshape(-1, conv.kernel.shape[2]).sum(0)
            rows.append({"layer": conv.name, "stage": stage, "role": role, "filters": int(norms.size),
                         "channels": int(layer.filters), "mean": float(norms.mean()),
                         "median": float(np.median(norms)), "min": float(norms.min()),
                         "max": float(norms.max()), "norms": norms.tolist()})
    return rows


def plot_l1_distributions(rows, path):
    """Histograms of projection/expansion filter L1 norms, one panel per stage."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = sorted({r["stage"] for r in rows})
    fig, axes = plt.subplots(1, len(stages), figsize=(3.2 * len(stages), 3), sharey=False)
    for ax, stage in zip(np.atleast_1d(axes), stages, strict=True):
        for role in ("project", "expand"):
            values = np.concatenate([r["norms"] for r in rows if r["stage"] == stage and r["role"] == role] or [[]])
            if values.size:
                ax.hist(values, bins=30, alpha=0.6, label=role)
        width = next(r["channels"] for r in rows if r["stage"] == stage)
        ax.set(title=f"{stage} ({width} ch)", xlabel="filter L1 norm")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def prune_and_report(model, config, data, run_dir):
    """The training run's pruning step: checkpoint, score, prune, score; returns the pruned model."""
    import json
    from pathlib import Path

    from navseg_keras.model.complexity import complexity
    from navseg_keras.training.validation import evaluate_datasets

    run_dir = Path(run_dir)
    before_path = run_dir / "before_prune.keras"
    model.save(before_path)
    p = config.prune
    plan = make_plan(model, p.fraction, tuple(p.stages), p.method, seed=config.train.seed)
    pruned = apply_plan(model, plan)
    pruned_path = run_dir / "pruned.keras"
    pruned.save(pruned_path)
    report = {
        "method": p.method, "fraction": p.fraction, "stages": list(p.stages), "at_epoch": p.epoch,
        "before": {"complexity": complexity(model).as_dict(), "file_kb": round(before_path.stat().st_size / 1024, 1),
                   "val": evaluate_datasets(model, data.val, config.train.batch_size)["scores"]},
        "after_pruning": {"complexity": complexity(pruned).as_dict(),
                          "file_kb": round(pruned_path.stat().st_size / 1024, 1),
                          "val": evaluate_datasets(pruned, data.val, config.train.batch_size)["scores"]},
        "plan": plan.as_dict(),
    }
    (run_dir / "prune_report.json").write_text(json.dumps(report, indent=2))
    print(f"pruned {model.count_params():,} -> {pruned.count_params():,} parameters; val ground IoU "
          f"{report['before']['val']['ground_iou']:.4f} -> {report['after_pruning']['val']['ground_iou']:.4f} "
          "before fine-tuning")
    return pruned
