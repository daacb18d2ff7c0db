"""L1 filter pruning inside an ordinary ``model.fit``: a Keras callback, then an explicit compaction.

It follows tensorflow-model-optimization's shape (``prune_low_magnitude`` + ``UpdatePruningStep``,
then ``strip_pruning``), for structural pruning: at ``at_epoch`` the callback ranks filters by
L1 norm with :func:`navseg_keras.training.filter_pruning.make_plan` (the plan the training command uses)
and from then on holds the removed filters at exactly zero, so the rest of ``fit`` trains the
pruned network inside the wide one. After ``fit``, :meth:`L1FilterPruning.compact` builds the
genuinely narrower model with :func:`~navseg_keras.training.filter_pruning.apply_plan`.

    pruning = L1FilterPruning(at_epoch=10, stages=("stage3",), fraction=0.5, log_dir="runs/p")
    model.fit(train, epochs=30, callbacks=[pruning])
    small = pruning.compact()    # the parameter count of build_navseg(width=64)

The zeros are kept by variable constraints, which Keras applies inside the compiled train step
right after each optimizer update. The optimizer keeps moments for the removed entries, but
every update to them is undone in the same step, so nothing reaches the weights.
"""

import json
from pathlib import Path

import numpy as np

from navseg_keras.tfkeras import keras
from navseg_keras.training.filter_pruning import (
    METHODS,
    PruningError,
    apply_plan,
    l1_statistics,
    make_plan,
    plot_l1_distributions,
    removal_masks,
    stage_blocks,
)


class ZeroMask(keras.constraints.Constraint):
    """Multiplies a variable by a fixed 0/1 mask (after any constraint it already had)."""

    def __init__(self, mask, inner=None):
        self.mask = mask
        self.inner = inner

    def __call__(self, w):
        if self.inner is not None:
            w = self.inner(w)
        return w * keras.ops.convert_to_tensor(self.mask, dtype=w.dtype)


class L1FilterPruning(keras.callbacks.Callback):
    """Prunes a navseg model's filters by L1 norm at ``at_epoch`` and keeps them at zero after.

    Args:
        at_epoch: prune before this epoch (0-based; 0 prunes the initial model). A fit resumed
            past it (``initial_epoch > at_epoch``) prunes at its first epoch.
        stages: the stages to prune; ``stage3`` (Table 1's 128-channel stage) loses stream and
            internal channels, the others internal channels only.
        fraction: the share of each channel set removed, in (0, 1); 0.5 halves stage 3.
        method: ``l1`` (Li et al. 2016, the paper) or ``random`` (the ablation's control).
        seed: the random method's seed.
        log_dir: where to write ``l1_statistics.json``, ``l1_distributions.png`` and
            ``prune_plan.json`` at pruning time (nothing written when None).

    After pruning, ``plan`` holds the :class:`~navseg_keras.training.filter_pruning.PrunePlan`.
    """

    def __init__(self, at_epoch=0, stages=("stage3",), fraction=0.5, method="l1", seed=0, log_dir=None):
        super().__init__()
        if isinstance(at_epoch, bool) or not isinstance(at_epoch, int) or at_epoch < 0:
            raise PruningError(f"L1FilterPruning: at_epoch must be a non-negative integer, got {at_epoch!r}")
        if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0 < fraction < 1:
            raise PruningError(f"L1FilterPruning: fraction must be in (0, 1), got {fraction!r}")
        if method not in METHODS:
            raise PruningError(f"L1FilterPruning: method must be one of {', '.join(METHODS)}, got {method!r}")
        if isinstance(stages, str):
            stages = (stages,)
        self.at_epoch, self.stages, self.fraction = at_epoch, tuple(stages), float(fraction)
        self.method, self.seed = method, seed
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.plan = None

    def on_train_begin(self, logs=None):
        if self.plan is not None:
            return
        for stage in self.stages:
            if not stage_blocks(self.model, stage):
                found = sorted({layer.name.split("_")[0] for layer in self.model.layers if "_block" in layer.name})
                raise PruningError(f"L1FilterPruning: model {self.model.name!r} has no blocks in stage {stage!r} "
                                   f"(its stages: {', '.join(found) or 'none'}); it prunes navseg models "
                                   "from navseg_keras.build_navseg")
        epochs = (self.params or {}).get("epochs")
        if epochs is not None and self.at_epoch >= epochs:
            raise PruningError(f"L1FilterPruning: at_epoch={self.at_epoch} is not below fit's epochs={epochs}, "
                               "so it would never prune; lower at_epoch or train longer")

    def on_epoch_begin(self, epoch, logs=None):
        if self.plan is not None or epoch < self.at_epoch:
            return
        if self.log_dir is not None:
            self._write_statistics()
        self.plan = make_plan(self.model, self.fraction, self.stages, self.method, seed=self.seed)
        for variable, mask in removal_masks(self.model, self.plan):
            variable.assign(np.asarray(variable) * mask)
            variable.constraint = ZeroMask(mask, variable.constraint)
        # The compiled train step reads the constraints when it is traced: trace it again.
        self.model.make_train_function(force=True)
        kept = {stage: len(keep) for stage, keep in self.plan.stream_keep.items()}
        print(f"L1FilterPruning: pruned before epoch {epoch + 1} ({self.method}, fraction {self.fraction}); "
              f"stream channels kept {kept or 'none'}; internal channels pruned in "
              f"{len(self.plan.internal_keep)} blocks")
        if self.log_dir is not None:
            (self.log_dir / "prune_plan.json").write_text(json.dumps(
                {"at_epoch": epoch, "method": self.method, "fraction": self.fraction,
                 "stages": list(self.stages), "plan": self.plan.as_dict()}, indent=1))

    def _write_statistics(self):
        self.log_dir.mkdir(parents=True, exist_ok=True)
        rows = l1_statistics(self.model)
        (self.log_dir / "l1_statistics.json").write_text(json.dumps(rows))
        plot_l1_distributions(rows, self.log_dir / "l1_distributions.png")

    def compact(self):
        """The narrower dense model with the kept weights; it computes what the masked model does."""
        if self.plan is None:
            raise PruningError(f"L1FilterPruning: nothing pruned yet (at_epoch={self.at_epoch}); call compact() "
                               "after a fit that reached that epoch")
        return apply_plan(self.model, self.plan)
