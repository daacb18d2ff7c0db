"""The decoder entry blocks: ENet's unpooling upsample block and the lighter skip block."""

from navseg_keras.model.layers.common import (
    SERIALIZATION_PACKAGE,
    batch_norm,
    check_activation,
    check_positive_int,
    conv_macs,
    make_activation,
    pointwise_conv,
)
from navseg_keras.model.layers.unpooling import MaxUnpooling2D, nearest_upsample2x
from navseg_keras.tfkeras import keras

ops = keras.ops
layers = keras.layers


def _check_decoder_inputs(block, x_shape, encoder_shape, verb, noun):
    """A decoder entry block's two inputs: the encoder tensor has ``filters`` channels and twice
    the resolution of ``x``."""
    kind = type(block).__name__
    if encoder_shape[-1] != block.filters:
        raise ValueError(f"{kind} {verb} the encoder tensor, which must have filters channels. "
                         f"Received: filters={block.filters}, {noun} with {encoder_shape[-1]} channels")
    for axis in (1, 2):
        if None not in (x_shape[axis], encoder_shape[axis]) and encoder_shape[axis] != 2 * x_shape[axis]:
            raise ValueError(f"{kind} needs the {noun} at twice the input size. "
                             f"Received: input {tuple(x_shape)}, {noun} {tuple(encoder_shape)}")


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
class UpsampleBlock(layers.Layer):
    """ENet's upsampling bottleneck: doubles the resolution, guided by the encoder's max-pool.

    Main branch: 1x1 conv to ``filters``, BN, max-unpooling at the positions of the matching
    encoder max-pool. Extension: 1x1 to ``internal_channels``, BN, activation; 3x3 transposed
    conv stride 2, BN, activation; 1x1 to ``filters``, BN. Added, then the activation.

    Args:
        filters: output channels; must equal the channels of the pooled encoder tensor.
        internal_channels: extension width; default ``max(1, filters // ratio)``.
        ratio: used when ``internal_channels`` is not given.
        activation: one of ``ACTIVATIONS`` (ENet's decoder uses ReLU).
        use_bias: bias on the transposed conv (ENet's reference has one).

    Input shape:
        ``[x, pool_input]``: ``(batch, H, W, C)`` and the encoder tensor that was max-pooled,
        ``(batch, 2H, 2W, filters)``.

    Output shape:
        ``(batch, 2H, 2W, filters)``.

    Raises:
        ValueError: on a bad argument; at build, when ``pool_input`` does not have ``filters``
            channels or twice the resolution of ``x``.

    Example:
        >>> x, skip = keras.ops.zeros((1, 8, 16, 128)), keras.ops.zeros((1, 16, 32, 64))
        >>> UpsampleBlock(64)([x, skip]).shape
        TensorShape([1, 16, 32, 64])
    """

    def __init__(self, filters, internal_channels=None, ratio=4, activation="relu", use_bias=False,
                 **kwargs):
        super().__init__(**kwargs)
        check_positive_int("filters", filters)
        check_positive_int("ratio", ratio)
        if internal_channels is not None:
            check_positive_int("internal_channels", internal_channels)
        check_activation(activation)
        self.filters = filters
        self.internal_channels = internal_channels
        self.ratio = ratio
        self.activation = activation
        self.use_bias = use_bias
        internal = internal_channels or max(1, filters // ratio)
        self.internal = internal
        n = self.name
        self.main = pointwise_conv(filters, f"{n}_main", use_bias=False)
        self.main_bn = batch_norm(f"{n}_main_bn")
        self.unpool = MaxUnpooling2D(name=f"{n}_unpool")
        self.project = pointwise_conv(internal, f"{n}_project", use_bias=False)
        self.project_bn = batch_norm(f"{n}_project_bn")
        self.project_act = make_activation(activation, f"{n}_project_act")
        self.up = layers.Conv2DTranspose(internal, 3, strides=2, padding="same", use_bias=use_bias,
                                         name=f"{n}_up")
        self.up_bn = batch_norm(f"{n}_up_bn")
        self.up_act = make_activation(activation, f"{n}_up_act")
        self.expand = pointwise_conv(filters, f"{n}_expand", use_bias=False)
        self.expand_bn = batch_norm(f"{n}_expand_bn")
        self.add = layers.Add(name=f"{n}_add")
        self.out_act = make_activation(activation, f"{n}_act")

    def build(self, input_shape):
        x_shape, pool_shape = input_shape
        _check_decoder_inputs(self, x_shape, pool_shape, "unpools into", "pooled tensor")
        self.main.build(x_shape)
        low = (*x_shape[:-1], self.filters)
        self.main_bn.build(low)
        inner = (*x_shape[:-1], self.internal)
        self.project.build(x_shape)
        self.project_bn.build(inner)
        self.project_act.build(inner)
        self.up.build(inner)
        inner = self.up.compute_output_shape(inner)
        self.up_bn.build(inner)
        self.up_act.build(inner)
        self.expand.build(inner)
        out = self.expand.compute_output_shape(inner)
        self.expand_bn.build(out)
        self.out_act.build(out)

    def call(self, inputs, training=None):
        x, pool_input = inputs
        main = self.unpool([self.main_bn(self.main(x), training=training), pool_input])
        ext = self.project_act(self.project_bn(self.project(x), training=training))
        ext = self.up_act(self.up_bn(self.up(ext), training=training))
        ext = self.expand_bn(self.expand(ext), training=training)
        return self.out_act(self.add([main, ext]))

    def compute_output_shape(self, input_shape):
        return (*input_shape[1][:-1], self.filters)

    def compute_macs(self, input_shape):
        x_shape = input_shape[0]
        macs = conv_macs(self.main, x_shape)[0]
        more, shape = conv_macs(self.project, x_shape)
        macs += more
        more, shape = conv_macs(self.up, shape)
        macs += more
        return macs + conv_macs(self.expand, shape)[0]

    def get_config(self):
        return {**super().get_config(), "filters": self.filters,
                "internal_channels": self.internal_channels, "ratio": self.ratio,
                "activation": self.activation, "use_bias": self.use_bias}


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
class SkipUpsampleBlock(layers.Layer):
    """A light decoder entry (LinkNet-style): doubles the resolution and adds the encoder tensor.

    1x1 conv to ``filters``, BN, nearest 2x upsampling (CONCATENATION + DEPTH_TO_SPACE, both
    XNNPACK-delegated), plus the encoder tensor at that resolution, then the activation. Not the
    paper's decoder (``UpsampleBlock``): it drops the argmax-unpooling mask and the transposed-conv
    branch, which at 2x the resolution are most of the decoder's memory traffic.

    Args:
        filters: output channels; must equal the channels of the encoder tensor.
        activation: one of ``ACTIVATIONS``.

    Input shape:
        ``[x, skip]``: ``(batch, H, W, C)`` and the encoder tensor ``(batch, 2H, 2W, filters)``.

    Output shape:
        ``(batch, 2H, 2W, filters)``.

    Raises:
        ValueError: on a bad argument; at build, when ``skip`` does not have ``filters`` channels
            or twice the resolution of ``x``.

    Example:
        >>> x, skip = keras.ops.zeros((1, 8, 16, 128)), keras.ops.zeros((1, 16, 32, 64))
        >>> SkipUpsampleBlock(64)([x, skip]).shape
        TensorShape([1, 16, 32, 64])
    """

    def __init__(self, filters, activation="relu", **kwargs):
        super().__init__(**kwargs)
        check_positive_int("filters", filters)
        check_activation(activation)
        self.filters = filters
        self.activation = activation
        n = self.name
        self.main = pointwise_conv(filters, f"{n}_main", use_bias=False)
        self.main_bn = batch_norm(f"{n}_main_bn")
        self.add = layers.Add(name=f"{n}_add")
        self.out_act = make_activation(activation, f"{n}_act")

    def build(self, input_shape):
        x_shape, skip_shape = input_shape
        _check_decoder_inputs(self, x_shape, skip_shape, "adds", "encoder tensor")
        self.main.build(x_shape)
        self.main_bn.build((*x_shape[:-1], self.filters))
        self.out_act.build(skip_shape)

    def call(self, inputs, training=None):
        x, skip = inputs
        up = nearest_upsample2x(self.main_bn(self.main(x), training=training))
        return self.out_act(self.add([up, skip]))

    def compute_output_shape(self, input_shape):
        return (*input_shape[1][:-1], self.filters)

    def compute_macs(self, input_shape):
        return conv_macs(self.main, input_shape[0])[0]

    def get_config(self):
        return {**super().get_config(), "filters": self.filters, "activation": self.activation}
