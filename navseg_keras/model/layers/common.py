"""What every block shares: activations, batch norm, argument checks, MAC counting, shortcuts."""

from navseg_keras.lite.recipe import ACTIVATIONS  # noqa: F401  (listed once, with the config schema)
from navseg_keras.tfkeras import keras, tf

ops = keras.ops
layers = keras.layers

SERIALIZATION_PACKAGE = "navseg_keras"
# Keras's momentum is the weight of the old statistic: Torch's ENet momentum 0.1 means 0.9 here.
BN_MOMENTUM = 0.9
BN_EPSILON = 1e-3


def check_positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"Expected a strictly positive integer. Received: {name}={value!r}")


def check_rate(name, value):
    if not isinstance(value, (int, float)) or not 0.0 <= value < 1.0:
        raise ValueError(f"Expected a rate in [0, 1). Received: {name}={value!r}")


def check_activation(value):
    if value not in ACTIVATIONS:
        raise ValueError(f"Expected one of {ACTIVATIONS}. Received: activation={value!r}")


def make_activation(kind, name):
    """Returns the activation layer for ``kind``; PReLU has one slope per channel, as in ENet."""
    check_activation(kind)
    if kind == "relu":
        return layers.ReLU(name=name)
    if kind == "prelu":
        return layers.PReLU(
            shared_axes=[1, 2], alpha_initializer=keras.initializers.Constant(0.25), name=name
        )
    return layers.Activation(kind, name=name)


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)  # navseg v2 uses it outside a block
class FusedBatchNormalization(layers.BatchNormalization):
    """Keras's BatchNormalization, whose training steps run TensorFlow's fused kernel.

    Keras 3 normalizes with separate moment and normalization ops; TensorFlow's FusedBatchNormV3
    does the forward and backward pass in one kernel each, which makes a whole navseg training
    step faster on CPU (bench/train_speed.py --variants). Inference, and what the fused kernel
    does not cover (masks, renorm, no scale or centre, anything but 4-D float32 with channels
    last), take Keras's own path, so evaluation and exports are unchanged. Block layers create
    their sublayers in ``__init__``, so saved models record the blocks, not this class: models
    saved before it load as they were.
    """

    def _fusable(self, inputs, mask):
        return (mask is None and not self.renorm and self.scale and self.center and len(inputs.shape) == 4
                and self.axis in (-1, 3) and inputs.dtype == tf.float32)

    def call(self, inputs, training=None, mask=None):
        if not (training and self.trainable and self._fusable(inputs, mask)):
            return super().call(inputs, training=training, mask=mask)
        empty = tf.constant([], tf.float32)
        outputs, mean, variance, *_ = tf.raw_ops.FusedBatchNormV3(
            x=inputs, scale=self.gamma, offset=self.beta, mean=empty, variance=empty, epsilon=self.epsilon,
            is_training=True, data_format="NHWC")
        # The kernel returns the Bessel-corrected variance; Keras keeps the population variance.
        count = tf.cast(tf.reduce_prod(tf.shape(inputs)[:3]), tf.float32)
        variance = variance * (count - 1.0) / count
        self.moving_mean.assign(self.moving_mean * self.momentum + mean * (1.0 - self.momentum))
        self.moving_variance.assign(self.moving_variance * self.momentum + variance * (1.0 - self.momentum))
        return outputs


class PointwiseConv2D(layers.Conv2D):
    """A 1x1 stride-1 Conv2D whose training steps run as one matrix product.

    The same weights and result as ``Conv2D(filters, 1)``; TensorFlow's CPU backward pass of a
    1x1 convolution is slower than that of the equal matrix product (bench/train_speed.py
    --variants). Inference keeps the convolution, so the TFLite export still holds CONV_2D.
    """

    def __init__(self, filters, **kwargs):
        kwargs.pop("kernel_size", None)
        super().__init__(filters, 1, **kwargs)

    def call(self, inputs, training=None):
        if not training or self.groups != 1 or tuple(self.strides) != (1, 1) or self.data_format != "channels_last":
            return super().call(inputs)
        outputs = tf.tensordot(inputs, self.kernel[0, 0], axes=[[3], [0]])
        if self.use_bias:
            outputs = outputs + self.bias
        return outputs if self.activation is None else self.activation(outputs)


def batch_norm(name):
    return FusedBatchNormalization(momentum=BN_MOMENTUM, epsilon=BN_EPSILON, name=name)


def pointwise_conv(filters, name, use_bias=True):
    return PointwiseConv2D(filters, use_bias=use_bias, name=name)


def conv_macs(layer, input_shape):
    """Multiply-accumulates of one convolution layer and its output shape (batch excluded)."""
    output_shape = layer.compute_output_shape((1, *input_shape[-3:]))[1:]
    kh, kw = layer.kernel_size
    if isinstance(layer, layers.DepthwiseConv2D):
        macs = output_shape[0] * output_shape[1] * kh * kw * input_shape[-1] * layer.depth_multiplier
    elif isinstance(layer, layers.Conv2DTranspose):
        macs = input_shape[-3] * input_shape[-2] * kh * kw * input_shape[-1] * layer.filters
    elif isinstance(layer, layers.Conv2D):
        macs = output_shape[0] * output_shape[1] * kh * kw * input_shape[-1] * layer.filters
    else:
        raise TypeError(f"conv_macs takes a convolution layer. Received: {type(layer).__name__}")
    return int(macs), tuple(output_shape)


def spatial_dropout(rate, name):
    return layers.SpatialDropout2D(rate, name=name) if rate > 0 else None


def pad_or_map_channels(x, filters, shortcut_map):
    """Zero-pads the shortcut to ``filters`` channels, or applies an explicit channel map.

    ``shortcut_map[j]`` is the input channel copied to output channel ``j`` (-1: zeros). Pruning
    writes one when the kept stream channels are not the first input channels; the map is a
    constant 0/1 1x1 convolution, exact in float and int8 and delegated by XNNPACK.
    """
    in_channels = x.shape[-1]
    if shortcut_map is None:
        if filters == in_channels:
            return x
        return ops.pad(x, [[0, 0], [0, 0], [0, 0], [0, filters - in_channels]])
    matrix = [[0.0] * filters for _ in range(in_channels)]
    for out_channel, in_channel in enumerate(shortcut_map):
        if in_channel >= 0:
            matrix[in_channel][out_channel] = 1.0
    kernel = ops.reshape(ops.convert_to_tensor(matrix, dtype=x.dtype), (1, 1, in_channels, filters))
    return ops.conv(x, kernel, strides=1, padding="valid")
