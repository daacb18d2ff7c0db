"""L1FilterPruning in a plain model.fit: zeros held through training, compaction, bad arguments."""

import numpy as np
import pytest

from navseg_keras.model.builders import build_enet, build_navseg
from navseg_keras.model.complexity import complexity
from navseg_keras.tfkeras import keras, tf
from navseg_keras.training.filter_pruning import PruningError, removal_masks
from navseg_keras.training.losses import MaskedSparseCrossEntropy
from navseg_keras.training.prune_callback import L1FilterPruning

SHAPE = (32, 64, 3)


def _data(count=8):
    rng = np.random.default_rng(0)
    images = rng.uniform(size=(count, *SHAPE)).astype(np.float32)
    labels = (images[..., 0] > images[..., 1]).astype(np.uint8)
    return tf.data.Dataset.from_tensor_slices((images, labels)).batch(4)


def _compiled(model):
    model.compile(keras.optimizers.Adam(1e-2), MaskedSparseCrossEntropy())
    return model


@pytest.mark.slow
def test_callback_prunes_in_fit_keeps_zeros_and_compacts_to_the_narrow_layout(tmp_path):
    keras.utils.set_random_seed(0)
    model = _compiled(build_navseg(SHAPE, width=128))
    pruning = L1FilterPruning(at_epoch=1, log_dir=tmp_path)
    model.fit(_data(), epochs=3, callbacks=[pruning], shuffle=False, verbose=0)
    assert pruning.plan is not None and len(pruning.plan.stream_keep["stage3"]) == 64
    masks = removal_masks(model, pruning.plan)
    assert masks
    for variable, mask in masks:  # two epochs of Adam updates later, the removed entries are still zero
        assert np.all(np.asarray(variable)[mask == 0] == 0.0), variable.path
    kept = [np.asarray(v)[m == 1] for v, m in masks]
    assert np.abs(np.concatenate(kept)).sum() > 0
    small = pruning.compact()
    assert complexity(small).total_params == complexity(build_navseg(SHAPE, width=64)).total_params
    x = np.random.default_rng(2).uniform(size=(2, *SHAPE)).astype(np.float32)
    np.testing.assert_allclose(small(x, training=False), model(x, training=False), atol=1e-5)
    for name in ("l1_statistics.json", "l1_distributions.png", "prune_plan.json"):
        assert (tmp_path / name).stat().st_size > 0


@pytest.mark.slow
def test_callback_prunes_a_resumed_fit_that_starts_past_at_epoch():
    model = _compiled(build_navseg(SHAPE, width=128))
    pruning = L1FilterPruning(at_epoch=1)
    model.fit(_data(), initial_epoch=2, epochs=3, callbacks=[pruning], shuffle=False, verbose=0)
    assert pruning.plan is not None


@pytest.mark.parametrize("kwargs, message", [
    ({"fraction": 0.0}, "fraction must be in (0, 1), got 0.0"),
    ({"fraction": 1.5}, "fraction must be in (0, 1), got 1.5"),
    ({"method": "magnitude"}, "method must be one of l1, random, got 'magnitude'"),
    ({"at_epoch": -1}, "at_epoch must be a non-negative integer, got -1"),
])
def test_bad_arguments_are_refused_by_name(kwargs, message):
    with pytest.raises(PruningError, match=message.replace("(", r"\(").replace(")", r"\)")):
        L1FilterPruning(**kwargs)


@pytest.mark.parametrize("build, kwargs, message", [
    (lambda: build_navseg(SHAPE, width=128), {"stages": ("stage9",)}, "no blocks in stage 'stage9'"),
    (lambda: build_navseg(SHAPE, width=128), {"at_epoch": 3}, "at_epoch=3 is not below fit's epochs=2"),
    (lambda: build_enet(SHAPE), {}, "it prunes navseg models"),
])
def test_bad_model_or_schedule_is_refused_by_name(build, kwargs, message):
    model = _compiled(build())
    with pytest.raises(PruningError, match=message):
        model.fit(_data(), epochs=2, callbacks=[L1FilterPruning(**kwargs)], shuffle=False, verbose=0)


def test_compact_before_pruning_says_so():
    with pytest.raises(PruningError, match="nothing pruned yet"):
        L1FilterPruning(at_epoch=4).compact()
