"""ENet's bottleneck (Paszke et al. 2016), the baseline's encoder and decoder block."""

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

ENET_KINDS = ("regular", "dilated", "asymmetric", "downsample")


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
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
        check_positive_int("filters", filters)
        if kind not in ENET_KINDS:
            raise ValueError(f"Expected kind in {ENET_KINDS}. Received: kind={kind!r}")
        check_positive_int("dilation_rate", dilation_rate)
        check_positive_int("asymmetric_size", asymmetric_size)
        check_positive_int("internal_ratio", internal_ratio)
        if internal_channels is not None:
            check_positive_int("internal_channels", internal_channels)
        check_rate("dropout_rate", dropout_rate)
        check_activation(activation)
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
        self.project = (layers.Conv2D(internal, 2, strides=2, use_bias=False, name=f"{n}_project") if down
                        else pointwise_conv(internal, f"{n}_project", use_bias=False))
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
        self.expand = pointwise_conv(filters, f"{n}_expand", use_bias=False)
        self.expand_bn = batch_norm(f"{n}_expand_bn")
        self.dropout = spatial_dropout(dropout_rate, f"{n}_dropout")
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
            shortcut = pad_or_map_channels(self.pool(inputs), self.filters, self.shortcut_map)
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
