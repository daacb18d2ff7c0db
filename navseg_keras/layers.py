"""The paper's building blocks and ENet's bottlenecks, as serializable Keras 3 layers.

Every block is a Layer that owns named sublayers (``{block}_project``, ``{block}_dw``, ...), so
pruning, export and profiling can find each convolution from the block's name. Each block also
reports its multiply-accumulate count (``compute_macs``) from its own sublayers.

Max-unpooling, written with TFLite builtin ops only, is in :mod:`navseg_keras.unpooling`.
"""

from navseg_keras._backend import keras
from navseg_keras.unpooling import MaxUnpooling2D, nearest_upsample2x

ops = keras.ops
layers = keras.layers

_PACKAGE = "navseg_keras"
# Keras's momentum is the weight of the old statistic: Torch's ENet momentum 0.1 means 0.9 here.
BN_MOMENTUM = 0.9
BN_EPSILON = 1e-3
ACTIVATIONS = ("relu", "prelu", "relu6", "elu", "swish", "hard_swish")


def _check_positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"Expected a strictly positive integer. Received: {name}={value!r}")


def _check_rate(name, value):
    if not isinstance(value, (int, float)) or not 0.0 <= value < 1.0:
        raise ValueError(f"Expected a rate in [0, 1). Received: {name}={value!r}")


def _check_activation(value):
    if value not in ACTIVATIONS:
        raise ValueError(f"Expected one of {ACTIVATIONS}. Received: activation={value!r}")


def make_activation(kind, name):
    """Returns the activation layer for ``kind``; PReLU has one slope per channel, as in ENet."""
    _check_activation(kind)
    if kind == "relu":
        return layers.ReLU(name=name)
    if kind == "prelu":
        return layers.PReLU(
            shared_axes=[1, 2], alpha_initializer=keras.initializers.Constant(0.25), name=name
        )
    return layers.Activation(kind, name=name)


def batch_norm(name):
    return layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=BN_EPSILON, name=name)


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


def _spatial_dropout(rate, name):
    return layers.SpatialDropout2D(rate, name=name) if rate > 0 else None


@keras.saving.register_keras_serializable(package=_PACKAGE)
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
        _check_positive_int("filters", filters)
        _check_activation(activation)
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


def _pad_or_map_channels(x, filters, shortcut_map):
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


@keras.saving.register_keras_serializable(package=_PACKAGE)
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
        _check_positive_int("filters", filters)
        _check_positive_int("ratio", ratio)
        _check_positive_int("dilation_rate", dilation_rate)
        if internal_channels is not None:
            _check_positive_int("internal_channels", internal_channels)
        _check_rate("dropout_rate", dropout_rate)
        _check_activation(activation)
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
        self.project = layers.Conv2D(internal, 1, use_bias=use_bias, name=f"{n}_project")
        self.project_bn = batch_norm(f"{n}_project_bn")
        self.project_act = make_activation(activation, f"{n}_project_act")
        self.dw = layers.DepthwiseConv2D(
            3, strides=2 if downsample else 1, padding="same", dilation_rate=dilation_rate,
            use_bias=use_bias, name=f"{n}_dw",
        )
        self.dw_bn = batch_norm(f"{n}_dw_bn")
        self.dw_act = make_activation(activation, f"{n}_dw_act")
        self.expand = layers.Conv2D(filters, 1, use_bias=use_bias, name=f"{n}_expand")
        self.expand_bn = batch_norm(f"{n}_expand_bn")
        self.dropout = _spatial_dropout(dropout_rate, f"{n}_dropout")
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
            shortcut = _pad_or_map_channels(self.pool(inputs), self.filters, self.shortcut_map)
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


@keras.saving.register_keras_serializable(package=_PACKAGE)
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
        _check_positive_int("filters", filters)
        _check_positive_int("ratio", ratio)
        if internal_channels is not None:
            _check_positive_int("internal_channels", internal_channels)
        _check_activation(activation)
        self.filters = filters
        self.internal_channels = internal_channels
        self.ratio = ratio
        self.activation = activation
        self.use_bias = use_bias
        internal = internal_channels or max(1, filters // ratio)
        self.internal = internal
        n = self.name
        self.main = layers.Conv2D(filters, 1, use_bias=False, name=f"{n}_main")
        self.main_bn = batch_norm(f"{n}_main_bn")
        self.unpool = MaxUnpooling2D(name=f"{n}_unpool")
        self.project = layers.Conv2D(internal, 1, use_bias=False, name=f"{n}_project")
        self.project_bn = batch_norm(f"{n}_project_bn")
        self.project_act = make_activation(activation, f"{n}_project_act")
        self.up = layers.Conv2DTranspose(internal, 3, strides=2, padding="same", use_bias=use_bias,
                                         name=f"{n}_up")
        self.up_bn = batch_norm(f"{n}_up_bn")
        self.up_act = make_activation(activation, f"{n}_up_act")
        self.expand = layers.Conv2D(filters, 1, use_bias=False, name=f"{n}_expand")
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


@keras.saving.register_keras_serializable(package=_PACKAGE)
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
        _check_positive_int("filters", filters)
        _check_activation(activation)
        self.filters = filters
        self.activation = activation
        n = self.name
        self.main = layers.Conv2D(filters, 1, use_bias=False, name=f"{n}_main")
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


ENET_KINDS = ("regular", "dilated", "asymmetric", "downsample")


@keras.saving.register_keras_serializable(package=_PACKAGE)
class ENetBottleneck(layers.Layer):
    """ENet's encoder/decoder bottleneck (Paszke et al. 2016), as in e-lab/ENet-training.

    Main branch: projection (1x1, or 2x2 stride 2 when downsampling; no bias), BN, activation;
    the middle conv (3x3 ``regular``, 3x3 ``dilated``, or ``asymmetric`` 5x1 then 1x5), BN,
    activation; 1x1 expansion (no bias), BN, spatial dropout. Shortcut: identity, or max-pool and
    zero channel padding when downsampling. Added, then the activation.

    Args:
        filters: output channels.
        kind: one of ``ENET_KINDS``.
        dilation_rate: for ``dilated``.
        asymmetric_size: kernel length for ``asymmetric``.
        internal_ratio: projection width is ``filters // internal_ratio``.
        internal_channels: overrides the projection width.
        dropout_rate: spatial dropout on the main branch (ENet: 0.01 in stage 1, 0.1 after).
        activation: ``prelu`` in ENet's encoder, ``relu`` in its decoder.

    Input shape:
        ``(batch, H, W, C)``.

    Output shape:
        ``(batch, H, W, filters)``, or half the size for ``downsample``.

    Raises:
        ValueError: on a bad argument, naming it and the value received.

    Example:
        >>> ENetBottleneck(64, kind="downsample")(keras.ops.zeros((1, 32, 64, 16))).shape
        TensorShape([1, 16, 32, 64])
    """

    def __init__(self, filters, kind="regular", dilation_rate=1, asymmetric_size=5,
                 internal_ratio=4, internal_channels=None, dropout_rate=0.1, activation="prelu",
                 shortcut_map=None, **kwargs):
        super().__init__(**kwargs)
        _check_positive_int("filters", filters)
        if kind not in ENET_KINDS:
            raise ValueError(f"Expected kind in {ENET_KINDS}. Received: kind={kind!r}")
        _check_positive_int("dilation_rate", dilation_rate)
        _check_positive_int("asymmetric_size", asymmetric_size)
        _check_positive_int("internal_ratio", internal_ratio)
        if internal_channels is not None:
            _check_positive_int("internal_channels", internal_channels)
        _check_rate("dropout_rate", dropout_rate)
        _check_activation(activation)
        self.filters = filters
        self.kind = kind
        self.dilation_rate = dilation_rate
        self.asymmetric_size = asymmetric_size
        self.internal_ratio = internal_ratio
        self.internal_channels = internal_channels
        self.dropout_rate = dropout_rate
        self.activation = activation
        self.shortcut_map = None if shortcut_map is None else [int(c) for c in shortcut_map]
        internal = internal_channels or max(1, filters // internal_ratio)
        self.internal = internal
        n = self.name
        down = kind == "downsample"
        self.project = layers.Conv2D(internal, 2 if down else 1, strides=2 if down else 1,
                                     use_bias=False, name=f"{n}_project")
        self.project_bn = batch_norm(f"{n}_project_bn")
        self.project_act = make_activation(activation, f"{n}_project_act")
        if kind == "asymmetric":
            self.middle = [
                layers.Conv2D(internal, (asymmetric_size, 1), padding="same", use_bias=False,
                              name=f"{n}_asym_a"),
                layers.Conv2D(internal, (1, asymmetric_size), padding="same", name=f"{n}_asym_b"),
            ]
        else:
            rate = dilation_rate if kind == "dilated" else 1
            self.middle = [layers.Conv2D(internal, 3, padding="same", dilation_rate=rate,
                                         name=f"{n}_conv")]
        self.middle_bn = batch_norm(f"{n}_conv_bn")
        self.middle_act = make_activation(activation, f"{n}_conv_act")
        self.expand = layers.Conv2D(filters, 1, use_bias=False, name=f"{n}_expand")
        self.expand_bn = batch_norm(f"{n}_expand_bn")
        self.dropout = _spatial_dropout(dropout_rate, f"{n}_dropout")
        self.pool = layers.MaxPooling2D(2, name=f"{n}_pool") if down else None
        self.add = layers.Add(name=f"{n}_add")
        self.out_act = make_activation(activation, f"{n}_act")

    def build(self, input_shape):
        channels = input_shape[-1]
        if self.kind != "downsample" and channels != self.filters:
            raise ValueError(f"A non-downsampling ENetBottleneck keeps its width. Received: "
                             f"filters={self.filters} for an input with {channels} channels")
        self.project.build(input_shape)
        shape = self.project.compute_output_shape(input_shape)
        self.project_bn.build(shape)
        self.project_act.build(shape)
        for conv in self.middle:
            conv.build(shape)
            shape = conv.compute_output_shape(shape)
        self.middle_bn.build(shape)
        self.middle_act.build(shape)
        self.expand.build(shape)
        out = self.expand.compute_output_shape(shape)
        self.expand_bn.build(out)
        self.out_act.build(out)

    def call(self, inputs, training=None):
        x = self.project_act(self.project_bn(self.project(inputs), training=training))
        for conv in self.middle:
            x = conv(x)
        x = self.middle_act(self.middle_bn(x, training=training))
        x = self.expand_bn(self.expand(x), training=training)
        if self.dropout is not None:
            x = self.dropout(x, training=training)
        shortcut = inputs
        if self.kind == "downsample":
            shortcut = _pad_or_map_channels(self.pool(inputs), self.filters, self.shortcut_map)
        return self.out_act(self.add([x, shortcut]))

    def compute_output_shape(self, input_shape):
        batch, height, width, _ = input_shape
        if self.kind == "downsample":
            height = None if height is None else height // 2
            width = None if width is None else width // 2
        return (batch, height, width, self.filters)

    def compute_macs(self, input_shape):
        macs, shape = conv_macs(self.project, input_shape)
        for conv in self.middle:
            more, shape = conv_macs(conv, shape)
            macs += more
        return macs + conv_macs(self.expand, shape)[0]

    def get_config(self):
        return {**super().get_config(), "filters": self.filters, "kind": self.kind,
                "dilation_rate": self.dilation_rate, "asymmetric_size": self.asymmetric_size,
                "internal_ratio": self.internal_ratio, "internal_channels": self.internal_channels,
                "dropout_rate": self.dropout_rate, "activation": self.activation,
                "shortcut_map": self.shortcut_map}
