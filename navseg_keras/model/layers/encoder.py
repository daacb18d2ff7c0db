"""The encoder blocks: ENet's initial block and the paper's Factorized Convolution Block."""

from navseg_keras.model.layers.common import (
    SERIALIZATION_PACKAGE,
    batch_norm,
    check_activation,
    check_positive_int,
    check_rate,
    conv_macs,
    make_activation,
    pad_or_map_channels,
    pointwise_conv,
    spatial_dropout,
)
from navseg_keras.tfkeras import keras

ops = keras.ops
layers = keras.layers


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
class InitialBlock(layers.Layer):
    """ENet's initial block: a 3x3 stride-2 conv concatenated with a 2x2 max-pool of the input.

    The conv has ``filters - input_channels`` filters so that the concatenation has ``filters``
    channels (13 + 3 = 16 for RGB).

    Args:
        filters: output channels; must exceed the input's channels.
        activation: one of ``ACTIVATIONS``.
        use_bias: whether the conv has a bias (ENet's reference has one).

    Input shape:
        ``(batch, H, W, C)`` with even H and W.

    Output shape:
        ``(batch, H/2, W/2, filters)``.

    Raises:
        ValueError: on a non-positive ``filters`` or an unknown ``activation``; at build, when
            ``filters`` does not exceed the input channels.

    Example:
        >>> InitialBlock(16)(keras.ops.zeros((1, 32, 64, 3))).shape
        TensorShape([1, 16, 32, 16])
    """

    def __init__(self, filters=16, activation="relu", use_bias=True, **kwargs):
        super().__init__(**kwargs)
        check_positive_int("filters", filters)
        check_activation(activation)
        self.filters = filters
        self.activation = activation
        self.use_bias = use_bias
        self.conv = None
        self.pool = layers.MaxPooling2D(2, name=f"{self.name}_pool")
        self.concat = layers.Concatenate(name=f"{self.name}_concat")
        self.bn = batch_norm(f"{self.name}_bn")
        self.act = make_activation(activation, f"{self.name}_act")

    def build(self, input_shape):
        channels = input_shape[-1]
        if self.filters <= channels:
            raise ValueError(
                f"InitialBlock needs more filters than input channels. Received: "
                f"filters={self.filters} for an input with {channels} channels"
            )
        self.conv = layers.Conv2D(
            self.filters - channels, 3, strides=2, padding="same", use_bias=self.use_bias,
            name=f"{self.name}_conv",
        )
        self.conv.build(input_shape)
        out = (*self.compute_output_shape(input_shape)[:-1], self.filters)
        self.bn.build(out)
        self.act.build(out)

    def call(self, inputs, training=None):
        conv, pooled = self.conv(inputs), self.pool(inputs)
        if training:
            return self.act(self.bn(self.concat([conv, pooled]), training=True))
        # Inference: the same per-channel batch norm, applied to each branch before the concat.
        # An int8 concat gives its inputs one scale, so normalizing after it squeezed the pooled
        # [0, 1] image into the conv's far wider range (a few levels); per branch, the conv
        # part still folds into the conv and the pooled part keeps its own scale until normalized.
        scale = self.bn.gamma * ops.rsqrt(self.bn.moving_variance + self.bn.epsilon)
        shift = self.bn.beta - self.bn.moving_mean * scale
        n = conv.shape[-1]
        conv, pooled = conv * scale[:n] + shift[:n], pooled * scale[n:] + shift[n:]
        if self.activation == "prelu":  # one slope per channel of the concatenation
            return self.act(self.concat([conv, pooled]))
        # Element-wise activations go into each branch, where they fuse into the conv and the add
        # (XNNPACK does not take a standalone int8 RELU).
        return self.concat([self.act(conv), self.act(pooled)])

    def compute_output_shape(self, input_shape):
        batch, height, width, _ = input_shape
        return (batch, None if height is None else height // 2, None if width is None else width // 2,
                self.filters)

    def compute_macs(self, input_shape):
        return conv_macs(self.conv, input_shape)[0]

    def get_config(self):
        return {**super().get_config(), "filters": self.filters, "activation": self.activation,
                "use_bias": self.use_bias}



@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
class FactorizedBlock(layers.Layer):
    """The paper's Factorized Convolution Block (Figure 2): a depthwise-separable residual block.

    Main branch: 1x1 projection to ``internal_channels``, BN, activation; 3x3 depthwise conv
    (stride 2 when downsampling, optional dilation), BN, activation; 1x1 expansion to
    ``filters``, BN, optional spatial dropout. Shortcut: identity, or for a downsampling block a
    2x2 max-pool followed by zero channel padding (or ``shortcut_map``). The two are added and
    passed through the activation.

    Args:
        filters: output channels. A standard (non-downsampling) block keeps its input width.
        internal_channels: width of the projection; default ``max(1, filters // ratio)``.
        ratio: projection ratio used when ``internal_channels`` is not given.
        downsample: halve the resolution (depthwise stride 2, max-pool shortcut).
        dilation_rate: dilation of the depthwise conv (standard blocks only).
        dropout_rate: spatial dropout rate on the main branch.
        activation: one of ``ACTIVATIONS``.
        use_bias: biases on the convolutions (redundant before BN; off by default).
        shortcut_map: for downsampling blocks, the input channel for each output channel
            (-1 for zeros); ``None`` means zero padding after the input's channels.

    Input shape:
        ``(batch, H, W, C)``.

    Output shape:
        ``(batch, H, W, filters)``, or ``(batch, H/2, W/2, filters)`` when downsampling.

    Raises:
        ValueError: on a bad argument, naming it and the value received; at build, when a
            standard block's input width differs from ``filters``.

    Example:
        >>> FactorizedBlock(64, downsample=True)(keras.ops.zeros((1, 32, 64, 16))).shape
        TensorShape([1, 16, 32, 64])
    """

    def __init__(self, filters, internal_channels=None, ratio=4, downsample=False, dilation_rate=1,
                 dropout_rate=0.0, activation="relu", use_bias=False, shortcut_map=None, **kwargs):
        super().__init__(**kwargs)
        check_positive_int("filters", filters)
        check_positive_int("ratio", ratio)
        check_positive_int("dilation_rate", dilation_rate)
        if internal_channels is not None:
            check_positive_int("internal_channels", internal_channels)
        check_rate("dropout_rate", dropout_rate)
        check_activation(activation)
        if downsample and dilation_rate != 1:
            raise ValueError(
                f"A downsampling block cannot be dilated. Received: dilation_rate={dilation_rate}"
            )
        if shortcut_map is not None:
            if not downsample:
                raise ValueError("shortcut_map applies to downsampling blocks only. Received: "
                                 f"shortcut_map of length {len(shortcut_map)} with downsample=False")
            if len(shortcut_map) != filters:
                raise ValueError(f"shortcut_map needs one entry per output channel ({filters}). "
                                 f"Received: shortcut_map of length {len(shortcut_map)}")
            shortcut_map = [int(c) for c in shortcut_map]
        self.filters = filters
        self.internal_channels = internal_channels
        self.ratio = ratio
        self.downsample = downsample
        self.dilation_rate = dilation_rate
        self.dropout_rate = dropout_rate
        self.activation = activation
        self.use_bias = use_bias
        self.shortcut_map = shortcut_map
        internal = internal_channels or max(1, filters // ratio)
        self.internal = internal
        n = self.name
        self.project = pointwise_conv(internal, f"{n}_project", use_bias=use_bias)
        self.project_bn = batch_norm(f"{n}_project_bn")
        self.project_act = make_activation(activation, f"{n}_project_act")
        self.dw = layers.DepthwiseConv2D(
            3, strides=2 if downsample else 1, padding="same", dilation_rate=dilation_rate,
            use_bias=use_bias, name=f"{n}_dw",
        )
        self.dw_bn = batch_norm(f"{n}_dw_bn")
        self.dw_act = make_activation(activation, f"{n}_dw_act")
        self.expand = pointwise_conv(filters, f"{n}_expand", use_bias=use_bias)
        self.expand_bn = batch_norm(f"{n}_expand_bn")
        self.dropout = spatial_dropout(dropout_rate, f"{n}_dropout")
        self.pool = layers.MaxPooling2D(2, name=f"{n}_pool") if downsample else None
        self.add = layers.Add(name=f"{n}_add")
        self.out_act = make_activation(activation, f"{n}_act")

    def build(self, input_shape):
        channels = input_shape[-1]
        if not self.downsample and channels != self.filters:
            raise ValueError(
                f"A standard FactorizedBlock keeps its width (identity shortcut). Received: "
                f"filters={self.filters} for an input with {channels} channels"
            )
        if self.downsample and self.shortcut_map is None and channels > self.filters:
            raise ValueError(f"A downsampling block cannot narrow without shortcut_map. Received: "
                             f"filters={self.filters} for an input with {channels} channels")
        if self.shortcut_map is not None and max(self.shortcut_map) >= channels:
            raise ValueError(f"shortcut_map names input channel {max(self.shortcut_map)}, but the "
                             f"input has {channels} channels")
        inner = (*input_shape[:-1], self.internal)
        self.project.build(input_shape)
        self.project_bn.build(inner)
        self.project_act.build(inner)
        self.dw.build(inner)
        inner = self.dw.compute_output_shape(inner)
        self.dw_bn.build(inner)
        self.dw_act.build(inner)
        self.expand.build(inner)
        out = self.expand.compute_output_shape(inner)
        self.expand_bn.build(out)
        self.out_act.build(out)

    def call(self, inputs, training=None):
        x = self.project_act(self.project_bn(self.project(inputs), training=training))
        x = self.dw_act(self.dw_bn(self.dw(x), training=training))
        x = self.expand_bn(self.expand(x), training=training)
        if self.dropout is not None:
            x = self.dropout(x, training=training)
        shortcut = inputs
        if self.downsample:
            shortcut = pad_or_map_channels(self.pool(inputs), self.filters, self.shortcut_map)
        return self.out_act(self.add([x, shortcut]))

    def compute_output_shape(self, input_shape):
        batch, height, width, _ = input_shape
        if self.downsample:
            height = None if height is None else height // 2
            width = None if width is None else width // 2
        return (batch, height, width, self.filters)

    def compute_macs(self, input_shape):
        macs, shape = conv_macs(self.project, input_shape)
        more, shape = conv_macs(self.dw, shape)
        macs += more
        macs += conv_macs(self.expand, shape)[0]
        if self.shortcut_map is not None:
            macs += shape[0] * shape[1] * input_shape[-1] * self.filters
        return macs

    def get_config(self):
        return {**super().get_config(), "filters": self.filters,
                "internal_channels": self.internal_channels, "ratio": self.ratio,
                "downsample": self.downsample, "dilation_rate": self.dilation_rate,
                "dropout_rate": self.dropout_rate, "activation": self.activation,
                "use_bias": self.use_bias, "shortcut_map": self.shortcut_map}
