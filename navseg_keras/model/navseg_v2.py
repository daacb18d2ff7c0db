"""navseg v2: the navseg family rebuilt from the latency measurements of docs/reports/onboard.md.

There, on LiteRT, time followed the bytes each op writes more than the MACs: the paper's layout
keeps its factorized blocks at 1/4 and 1/8 and has no 1/16 stage, while LR-ASPP leaves the high
resolutions after a few ops and does most of its depth at 1/16. navseg v2 keeps the paper's
factorized block (1x1 projection, 3x3 depthwise, 1x1 expansion, residual) and moves it:

- ``initial`` (1/2) and ``stage2`` (1/4): one dense 3x3 stride-2 convolution each, no blocks. A
  dense convolution runs near the CPU's peak rate, and these two maps are the largest.
- ``stage3`` (1/8, 64 channels): a downsampling block and ``V2_STAGE3_BLOCKS`` blocks; its output
  is the head's low-level branch.
- ``stage4`` (1/16, ``width`` channels): a downsampling block and ``V2_STAGE4_BLOCKS`` blocks
  cycling dilations 1, 2, 4 (a 32x16 map at 512x256: larger dilations would read mostly padding).
- ``head``: LR-ASPP's (Howard et al. 2019): a 1x1 convolution of stage 4 scaled by a sigmoid gate
  of its global average, upsampled 2x, as logits added to the 1x1 logits of stage 3; bilinear 8x to
  the input size.

Inputs in [0, 1], logits at the input size, like ``build_navseg``; height and width multiples of 16.
"""

from navseg_keras.model.layers import FactorizedBlock
from navseg_keras.model.layers.common import batch_norm, check_activation, make_activation
from navseg_keras.tfkeras import keras

layers = keras.layers

V2_STEM = (16, 32)  # channels of the dense convolutions at 1/2 (initial) and 1/4 (stage2)
V2_STAGE3 = 64  # channels at 1/8
V2_STAGE3_BLOCKS = 2
V2_STAGE4_BLOCKS = 8
V2_DILATIONS = (1, 2, 4)
V2_HEAD = 128  # channels of the head's 1x1 convolution


def _conv_bn_act(x, filters, activation, name):
    x = layers.Conv2D(filters, 3, strides=2, padding="same", use_bias=False, name=f"{name}_conv")(x)
    return make_activation(activation, f"{name}_act")(batch_norm(f"{name}_bn")(x))


def build_navseg_v2(input_shape=(256, 512, 3), num_classes=2, width=128, internal_ratio=4, activation="relu",
                    name=None):
    """Builds navseg v2 (see the module docstring), returning logits.

    Args:
        input_shape: ``(height, width, channels)``; height and width multiples of 16.
        num_classes: output classes (2: not ground, ground).
        width: channels of stage 4, at 1/16.
        internal_ratio: projection ratio of the factorized blocks.
        activation: one of ``ACTIVATIONS`` (ReLU by default: XNNPACK delegates all of it in int8).
        name: model name; default ``navseg_v2``.

    Raises:
        ValueError: on an input size not divisible by 16, or a bad argument.

    Example:
        >>> build_navseg_v2((64, 128, 3)).output_shape
        (None, 64, 128, 2)
    """
    if len(input_shape) != 3 or any(not isinstance(s, int) or s <= 0 or s % 16 for s in input_shape[:2]):
        raise ValueError(f"navseg v2 needs input height and width that are positive multiples of 16 (four 2x "
                         f"downsamplings). Received: input_shape={tuple(input_shape)!r}")
    if isinstance(width, bool) or not isinstance(width, int) or width < V2_STAGE3:
        raise ValueError(f"navseg v2 needs width >= stage 3's {V2_STAGE3} channels (the downsampling shortcut "
                         f"pads, it cannot narrow). Received: width={width!r}")
    if isinstance(num_classes, bool) or not isinstance(num_classes, int) or num_classes < 2:
        raise ValueError(f"Expected num_classes >= 2. Received: num_classes={num_classes!r}")
    check_activation(activation)
    inputs = keras.Input(input_shape, name="image")
    x = _conv_bn_act(inputs, V2_STEM[0], activation, "initial")
    x = _conv_bn_act(x, V2_STEM[1], activation, "stage2")
    blocks = dict(ratio=internal_ratio, activation=activation)
    x = FactorizedBlock(V2_STAGE3, downsample=True, name="stage3_block00", **blocks)(x)
    for index in range(1, V2_STAGE3_BLOCKS + 1):
        x = FactorizedBlock(V2_STAGE3, name=f"stage3_block{index:02d}", **blocks)(x)
    low = x
    x = FactorizedBlock(width, downsample=True, name="stage4_block00", **blocks)(x)
    for index in range(1, V2_STAGE4_BLOCKS + 1):
        dilation = V2_DILATIONS[(index - 1) % len(V2_DILATIONS)]
        x = FactorizedBlock(width, dilation_rate=dilation, name=f"stage4_block{index:02d}", **blocks)(x)
    head = layers.Conv2D(V2_HEAD, 1, use_bias=False, name="head_conv")(x)
    head = make_activation(activation, "head_act")(batch_norm("head_bn")(head))
    gate = layers.GlobalAveragePooling2D(keepdims=True, name="head_pool")(x)
    gate = layers.Conv2D(V2_HEAD, 1, activation="sigmoid", name="head_gate")(gate)
    head = layers.Multiply(name="head_scale")([head, gate])
    head = layers.UpSampling2D(2, interpolation="bilinear", name="head_up")(head)
    logits = layers.Add(name="head_add")([layers.Conv2D(num_classes, 1, name="head_high_logits")(head),
                                          layers.Conv2D(num_classes, 1, name="head_low_logits")(low)])
    logits = layers.UpSampling2D(8, interpolation="bilinear", name="logits_up")(logits)
    return keras.Model(inputs, logits, name=name or "navseg_v2")
