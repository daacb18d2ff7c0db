"""Layer behaviour: exact builtin-op unpooling, shapes, serialization, argument checks."""

import numpy as np
import pytest

from navseg_keras.model.layers import (
    ENetBottleneck,
    FactorizedBlock,
    InitialBlock,
    SkipUpsampleBlock,
    UpsampleBlock,
    conv_macs,
)
from navseg_keras.model.layers.unpooling import MaxUnpooling2D, first_max_mask, unpool_in_phase_space
from navseg_keras.tfkeras import keras, tf


def argmax_unpool_reference(updates, pool_input):
    """Unpooling with tf.nn.max_pool_with_argmax indices and a scatter: the definition."""
    _, argmax = tf.nn.max_pool_with_argmax(pool_input, 2, 2, "VALID", include_batch_in_index=True)
    size = int(np.prod(pool_input.shape))
    flat = tf.scatter_nd(tf.reshape(argmax, (-1, 1)), tf.reshape(updates, (-1,)), (size,))
    return tf.reshape(flat, pool_input.shape).numpy()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unpooling_equals_argmax_reference_with_ties(seed):
    rng = np.random.default_rng(seed)
    # ReLU of a normal sample (half zeros: many tied windows) plus exact duplicated values.
    x = np.maximum(rng.normal(size=(2, 16, 24, 8)), 0).astype(np.float32)
    x[:, ::2, ::2, :3] = x[:, 1::2, 1::2, :3]  # ties between top-left and bottom-right
    x[:, :, :, 5] = 0.0  # all-zero windows: the first position must win
    updates = rng.normal(size=(2, 8, 12, 8)).astype(np.float32)
    tied = np.mean(np.sum(tf.nn.space_to_depth(x, 2).numpy().reshape(2, 8, 12, 4, 8) ==
                          tf.nn.max_pool2d(x, 2, 2, "VALID").numpy()[:, :, :, None, :], axis=3) > 1)
    assert tied > 0.2, "the sample must contain many tied windows to test the tie rule"
    ours = MaxUnpooling2D()([updates, x]).numpy()
    np.testing.assert_array_equal(ours, argmax_unpool_reference(updates, x))


@pytest.mark.parametrize("seed", [0, 1])
def test_export_mask_without_equal_is_the_same_mask(seed):
    rng = np.random.default_rng(seed)
    x = np.maximum(rng.normal(size=(2, 16, 24, 8)), 0).astype(np.float32)
    x[:, ::2, ::2, :3] = x[:, 1::2, 1::2, :3]
    x[:, 1::2, ::2, 3] = np.nextafter(x[:, ::2, ::2, 3], np.float32(np.inf))  # a max one float step up
    x[..., 4] *= 1e-15  # tiny activations: gaps near 1e-16 must still count
    x[..., 6] *= 1e8
    np.testing.assert_array_equal(first_max_mask(x, sharpness=2.0 ** 64).numpy(), first_max_mask(x).numpy())


@pytest.mark.parametrize("seed", [0, 1])
def test_phase_space_unpooling_equals_the_argmax_reference(seed):
    rng = np.random.default_rng(seed)
    x = np.maximum(rng.normal(size=(2, 16, 24, 8)), 0).astype(np.float32)
    x[:, ::2, ::2, :3] = x[:, 1::2, 1::2, :3]
    x[:, 1::2, ::2, 3] = np.nextafter(x[:, ::2, ::2, 3], np.float32(np.inf))
    x[..., 4] *= 1e-15
    x[..., 5] = 0.0
    x[..., 6] *= 1e8
    updates = rng.normal(size=(2, 8, 12, 8)).astype(np.float32)
    ours = unpool_in_phase_space(updates, x, 2.0 ** 64).numpy()
    np.testing.assert_array_equal(ours, argmax_unpool_reference(updates, x))


def test_plain_equality_mask_would_be_wrong_on_ties():
    x = np.zeros((1, 2, 2, 1), np.float32)
    updates = np.ones((1, 1, 1, 1), np.float32)
    out = MaxUnpooling2D()([updates, x]).numpy()
    assert out.sum() == 1.0 and out[0, 0, 0, 0] == 1.0


def _check_roundtrip_and_save(layer, inputs, tmp_path):
    """Config round trip and .keras save/reload with safe_mode give identical outputs."""
    if isinstance(inputs, list):
        model_inputs = [keras.Input(t.shape[1:]) for t in inputs]
    else:
        model_inputs = keras.Input(inputs.shape[1:])
    model = keras.Model(model_inputs, layer(model_inputs))
    expected = model(inputs, training=False)
    clone = layer.__class__.from_config(layer.get_config())
    assert clone.get_config() == layer.get_config()
    path = tmp_path / "m.keras"
    model.save(path)
    reloaded = keras.saving.load_model(path, safe_mode=True)
    np.testing.assert_array_equal(reloaded(inputs, training=False), expected)
    shape = layer.compute_output_shape(
        [tuple(t.shape) for t in inputs] if isinstance(inputs, list) else tuple(inputs.shape))
    assert tuple(shape) == tuple(expected.shape)


LAYER_CASES = {
    "initial": (lambda: InitialBlock(16, name="initial"), [(1, 32, 64, 3)]),
    "initial_rgba": (lambda: InitialBlock(16, activation="prelu"), [(1, 32, 64, 4)]),
    "factorized": (lambda: FactorizedBlock(32, dilation_rate=2, dropout_rate=0.1), [(1, 16, 32, 32)]),
    "factorized_down": (lambda: FactorizedBlock(64, downsample=True), [(1, 16, 32, 16)]),
    "factorized_map": (lambda: FactorizedBlock(8, downsample=True, shortcut_map=[3, -1, 0, -1, 1, -1, -1, 2]),
                       [(1, 16, 32, 4)]),
    "upsample": (lambda: UpsampleBlock(16), [(1, 8, 16, 32), (1, 16, 32, 16)]),
    "skip_upsample": (lambda: SkipUpsampleBlock(16), [(1, 8, 16, 32), (1, 16, 32, 16)]),
    "enet_down": (lambda: ENetBottleneck(64, kind="downsample"), [(1, 16, 32, 16)]),
    "enet_asym": (lambda: ENetBottleneck(32, kind="asymmetric"), [(1, 16, 32, 32)]),
    "enet_dilated": (lambda: ENetBottleneck(32, kind="dilated", dilation_rate=4, activation="relu"),
                     [(1, 16, 32, 32)]),
    "unpool": (lambda: MaxUnpooling2D(), [(1, 4, 8, 6), (1, 8, 16, 6)]),
}


@pytest.mark.parametrize("case", sorted(LAYER_CASES))
def test_layer_roundtrip_save_reload(case, tmp_path):
    make, shapes = LAYER_CASES[case]
    rng = np.random.default_rng(7)
    tensors = [rng.normal(size=s).astype(np.float32) for s in shapes]
    _check_roundtrip_and_save(make(), tensors if len(tensors) > 1 else tensors[0], tmp_path)


def test_shortcut_map_places_input_channels():
    block = FactorizedBlock(4, downsample=True, shortcut_map=[2, -1, 0, 1])
    x = np.random.default_rng(0).normal(size=(1, 4, 4, 3)).astype(np.float32)
    block(x)
    for weight in block.expand_bn.weights:  # make the main branch exactly zero
        if "gamma" in weight.path or "beta" in weight.path:
            weight.assign(np.zeros(weight.shape))
    out = block(x, training=False).numpy()
    pooled = np.maximum(tf.nn.max_pool2d(x, 2, 2, "VALID").numpy(), 0)
    np.testing.assert_allclose(out[..., 0], pooled[..., 2], rtol=1e-6)
    np.testing.assert_allclose(out[..., 2], pooled[..., 0], rtol=1e-6)
    np.testing.assert_allclose(out[..., 3], pooled[..., 1], rtol=1e-6)
    assert np.all(out[..., 1] == 0)


@pytest.mark.parametrize("make, message", [
    (lambda: FactorizedBlock(0), "filters=0"),
    (lambda: FactorizedBlock(64, ratio=-1), "ratio=-1"),
    (lambda: FactorizedBlock(64, dropout_rate=1.5), "dropout_rate=1.5"),
    (lambda: FactorizedBlock(64, activation="tanhh"), "activation='tanhh'"),
    (lambda: FactorizedBlock(64, downsample=True, dilation_rate=2), "dilation_rate=2"),
    (lambda: InitialBlock(-16), "filters=-16"),
    (lambda: UpsampleBlock(16, internal_channels=0), "internal_channels=0"),
    (lambda: ENetBottleneck(64, kind="dilate"), "kind='dilate'"),
    (lambda: SkipUpsampleBlock(16, activation="gelu"), "activation='gelu'"),
])
def test_bad_arguments_name_argument_and_value(make, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make()


def test_build_time_checks_name_the_mismatch():
    with pytest.raises(ValueError, match="filters=3 for an input with 3 channels"):
        InitialBlock(3)(np.zeros((1, 8, 8, 3), np.float32))
    with pytest.raises(ValueError, match="filters=32 for an input with 16 channels"):
        FactorizedBlock(32)(np.zeros((1, 8, 8, 16), np.float32))
    with pytest.raises(ValueError, match="filters=16, pooled tensor with 8 channels"):
        UpsampleBlock(16)([np.zeros((1, 4, 4, 32), np.float32), np.zeros((1, 8, 8, 8), np.float32)])
    with pytest.raises(ValueError, match="filters=16, encoder tensor with 8 channels"):
        SkipUpsampleBlock(16)([np.zeros((1, 4, 4, 32), np.float32), np.zeros((1, 8, 8, 8), np.float32)])
    with pytest.raises(ValueError, match="twice the input size"):
        SkipUpsampleBlock(8)([np.zeros((1, 4, 4, 32), np.float32), np.zeros((1, 4, 8, 8), np.float32)])


def test_skip_upsample_is_nearest_upsampling_of_the_projection_plus_the_skip():
    rng = np.random.default_rng(3)
    x, skip = rng.normal(size=(1, 4, 6, 8)).astype(np.float32), rng.normal(size=(1, 8, 12, 4)).astype(np.float32)
    block = SkipUpsampleBlock(4)
    block([x, skip])
    projected = block.main_bn(block.main(x), training=False).numpy()
    expected = np.maximum(np.repeat(np.repeat(projected, 2, axis=1), 2, axis=2) + skip, 0)
    np.testing.assert_allclose(block([x, skip], training=False), expected, rtol=1e-5, atol=1e-6)


def test_initial_block_inference_equals_batch_norm_of_the_concat():
    # At inference the block normalizes each branch before concatenating (for int8); it must
    # compute exactly what batch norm of the concatenation computes.
    block = InitialBlock(16)
    x = np.random.default_rng(0).uniform(size=(2, 16, 32, 3)).astype(np.float32)
    block(x)
    rng = np.random.default_rng(1)
    for weight in block.bn.weights:
        weight.assign(rng.uniform(0.2, 3.0, weight.shape).astype(np.float32))
    reference = block.act(block.bn(block.concat([block.conv(x), block.pool(x)]), training=False))
    np.testing.assert_allclose(block(x, training=False), reference, atol=1e-5)


def test_equation4_depthwise_separable_cost_ratio():
    """The paper's Eq. 4: separable / standard 3x3 cost = 1/N + 1/k^2 with N = 64 outputs."""
    shape = (64, 128, 32)
    depthwise = keras.layers.DepthwiseConv2D(3, padding="same")
    pointwise = keras.layers.Conv2D(64, 1)
    standard = keras.layers.Conv2D(64, 3, padding="same")
    dw_macs, dw_out = conv_macs(depthwise, shape)
    separable = dw_macs + conv_macs(pointwise, dw_out)[0]
    ratio = separable / conv_macs(standard, shape)[0]
    assert ratio == pytest.approx(1 / 64 + 1 / 9, rel=1e-12)
    assert ratio == pytest.approx(0.1267, abs=1e-4)


def test_fused_batch_norm_trains_as_keras_batch_norm():
    """Same outputs, gradients and moving statistics as Keras's layer; inference takes Keras's path."""
    from navseg_keras.model.layers.common import BN_EPSILON, BN_MOMENTUM, FusedBatchNormalization

    x = tf.random.stateless_normal((4, 6, 10, 5), seed=(1, 2)) * 3.0 + 1.5
    fused = FusedBatchNormalization(momentum=BN_MOMENTUM, epsilon=BN_EPSILON)
    plain = keras.layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=BN_EPSILON)
    for layer in (fused, plain):
        layer.build(x.shape)
        layer.gamma.assign(tf.linspace(0.5, 1.5, 5))
        layer.beta.assign(tf.linspace(-1.0, 1.0, 5))
    results = []
    for layer in (fused, plain):
        with tf.GradientTape() as tape:
            tape.watch(x)
            y = layer(x, training=True)
            loss = tf.reduce_sum(y * tf.sin(y))
        results.append((y, *tape.gradient(loss, [x, layer.gamma, layer.beta]), layer.moving_mean,
                        layer.moving_variance))
    for got, want in zip(*results, strict=True):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(fused(x, training=False), plain(x, training=False), rtol=1e-5, atol=1e-5)


def test_pointwise_conv_trains_and_infers_as_conv2d():
    from navseg_keras.model.layers.common import PointwiseConv2D

    x = tf.random.stateless_normal((2, 5, 7, 6), seed=(3, 4))
    pointwise, conv = PointwiseConv2D(4), keras.layers.Conv2D(4, 1)
    pointwise.build(x.shape)
    conv.build(x.shape)
    conv.set_weights(pointwise.get_weights())
    for training in (True, False):
        grads = []
        for layer in (pointwise, conv):
            with tf.GradientTape() as tape:
                y = layer(x, training=training)
                loss = tf.reduce_sum(y ** 2)
            grads.append((y, *tape.gradient(loss, layer.trainable_variables)))
        for got, want in zip(*grads, strict=True):
            np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-5, atol=1e-5)
