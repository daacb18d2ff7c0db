"""Model builders: the paper's Table 1 network (``build_navseg``) and the ENet baseline.

Both builders take the same argument names and name their blocks ``stage{S}_block{NN}``, so
pruning, export and profiling find layers by name. The layouts are data tables, not copied calls.
"""

import importlib
from dataclasses import dataclass

from navseg_keras.lite.recipe.schema import MODEL_FAMILIES
from navseg_keras.model.layers import (
    ENetBottleneck,
    FactorizedBlock,
    InitialBlock,
    SkipUpsampleBlock,
    UpsampleBlock,
)
from navseg_keras.tfkeras import keras

layers = keras.layers


@dataclass(frozen=True)
class Stage:
    """One row group of a layout table.

    ``first`` is the stage's entry block (``downsample``, ``upsample`` or ``skip``), followed by
    ``repeats`` standard blocks. ``channels`` is the stage's width; ``None`` means the builder's
    ``width`` argument (the stage that pruning halves). ``dilations`` cycles over the standard
    blocks.
    """

    name: str
    first: str
    repeats: int
    channels: int | None
    dilations: tuple = (1,)


# The paper's Table 1 at 512x256: initial 256x128x16; stage 2: 128x64x64 (downsample + 4);
# stage 3: 64x32x128 (downsample + 17); decoder: 128x64x64 (upsample + 2), 256x128x16
# (upsample + 1); full conv to 512x256x2. Stage 3 cycles ENet's dilations, which widen the
# receptive field at no parameter cost (``dilated=False`` gives plain 3x3 blocks).
NAVSEG_TABLE = (
    Stage("stage2", "downsample", 4, 64),
    Stage("stage3", "downsample", 17, None, dilations=(1, 2, 4, 8)),
    Stage("stage4", "upsample", 2, 64),
    Stage("stage5", "upsample", 1, 16),
)

# A lighter decoder than the paper's (``decoder="skip"``): each stage enters with a
# SkipUpsampleBlock (1x1 conv, nearest 2x, plus the encoder tensor, as in LinkNet) instead of
# ENet's unpooling bottleneck, and the 16-channel stage has no standard block. ENet's decoder,
# memory-bound at twice the resolution, was half of navseg-64's LiteRT time (experiments/investigations/stage_latency.py,
# docs/reports/skip_decoder.md).
SKIP_DECODER = (
    Stage("stage4", "skip", 2, 64),
    Stage("stage5", "skip", 0, 16),
)
DECODERS = {"enet": NAVSEG_TABLE[2:], "skip": SKIP_DECODER}

# A lighter encoder than the paper's (``encoder="shallow"``): stage 2 keeps only its downsampling
# block, and its four standard blocks move to stage 3, at a quarter of the pixels, where a block
# costs a fifth as much (experiments/investigations/stage_latency.py: stage 2 at 1/4 was 37% of navseg-64 skip's LiteRT
# time). The same depth, so a receptive field as large.
SHALLOW_ENCODER = (
    Stage("stage2", "downsample", 0, 64),
    Stage("stage3", "downsample", 21, None, dilations=(1, 2, 4, 8)),
)
ENCODERS = {"table1": NAVSEG_TABLE[:2], "shallow": SHALLOW_ENCODER}

# ENet (Paszke et al. 2016): stage 1 downsample + 4; stages 2 and 3 the sequence below (stage 3
# without the downsample); decoder upsample + 2, upsample + 1.
ENET_STAGE23 = (
    ("regular", 1), ("dilated", 2), ("asymmetric", 1), ("dilated", 4),
    ("regular", 1), ("dilated", 8), ("asymmetric", 1), ("dilated", 16),
)

INITIAL_CHANNELS = 16


def check_input_shape(input_shape):
    """Validates ``(height, width, channels)``: height and width divisible by 8."""
    if len(input_shape) != 3:
        raise ValueError(f"Expected input_shape=(height, width, channels). Received: "
                         f"input_shape={input_shape!r}")
    height, width, channels = input_shape
    for label, size in (("height", height), ("width", width)):
        if not isinstance(size, int) or size <= 0 or size % 8:
            raise ValueError(f"Input {label} must be a positive multiple of 8 (three 2x "
                             f"downsamplings). Received: input_shape={tuple(input_shape)!r}")
    if not isinstance(channels, int) or channels <= 0:
        raise ValueError(f"Expected a positive channel count. Received: input_shape="
                         f"{tuple(input_shape)!r}")
    return tuple(input_shape)


def _check_common(num_classes, width):
    if isinstance(num_classes, bool) or not isinstance(num_classes, int) or num_classes < 2:
        raise ValueError(f"Expected num_classes >= 2. Received: num_classes={num_classes!r}")
    if width is not None and (isinstance(width, bool) or not isinstance(width, int) or width <= 0):
        raise ValueError(f"Expected a strictly positive width. Received: width={width!r}")


def block_name(stage, index):
    return f"{stage}_block{index:02d}"


def build_navseg(input_shape=(256, 512, 3), num_classes=2, width=128, internal_ratio=4,
                 activation="relu", dilated=True, dropout=(0.01, 0.1), decoder="enet", encoder="table1", name=None):
    """Builds the paper's light segmentation network (Table 1), returning logits.

    Args:
        input_shape: ``(height, width, channels)``; height and width multiples of 8.
        num_classes: output classes (2: not ground, ground).
        width: channels of the deepest stage (Table 1: 128; 64 is the pruned layout).
        internal_ratio: projection ratio of the factorized blocks.
        activation: block activation (ReLU by default: int8 PReLU is not XNNPACK-delegated).
        dilated: cycle dilations 1, 2, 4, 8 over stage 3's standard blocks.
        dropout: spatial dropout for stage 2 and for stage 3 (ENet's 0.01 / 0.1).
        decoder: ``enet`` (Table 1: ENet's unpooling decoder) or ``skip`` (``SKIP_DECODER``:
            nearest upsampling plus the encoder tensor; lighter, not the paper's).
        encoder: ``table1`` (the paper's) or ``shallow`` (``SHALLOW_ENCODER``: stage 2's four
            standard blocks moved to stage 3; not the paper's).
        name: model name; default ``navseg{width}``, with ``_skip`` for the skip decoder and
            ``_shallow`` for the shallow encoder.

    Returns:
        A functional ``keras.Model`` mapping ``(batch, H, W, C)`` images in [0, 1] to
        ``(batch, H, W, num_classes)`` logits.

    Raises:
        ValueError: on an input size not divisible by 8, or a bad argument.

    Example:
        >>> build_navseg((64, 128, 3), width=64).output_shape
        (None, 64, 128, 2)
    """
    input_shape = check_input_shape(input_shape)
    _check_common(num_classes, width)
    if width < NAVSEG_TABLE[0].channels:
        raise ValueError(f"width must be at least stage 2's {NAVSEG_TABLE[0].channels} channels "
                         f"(the downsampling shortcut pads, it cannot narrow). Received: width={width}")
    if decoder not in DECODERS:
        raise ValueError(f"Expected decoder in {sorted(DECODERS)}. Received: decoder={decoder!r}")
    if encoder not in ENCODERS:
        raise ValueError(f"Expected encoder in {sorted(ENCODERS)}. Received: encoder={encoder!r}")
    inputs = keras.Input(input_shape, name="image")
    x = InitialBlock(INITIAL_CHANNELS, activation=activation, use_bias=False, name="initial")(inputs)
    pooled_inputs = []  # the tensors each encoder downsampling max-pools, for the decoder
    for stage in ENCODERS[encoder] + DECODERS[decoder]:
        channels = width if stage.channels is None else stage.channels
        rate = 0.0  # no dropout in the decoder
        if stage.first == "downsample":
            rate = dropout[0] if stage.name == "stage2" else dropout[1]
            pooled_inputs.append(x)
            x = FactorizedBlock(channels, ratio=internal_ratio, downsample=True, dropout_rate=rate,
                                activation=activation, name=block_name(stage.name, 0))(x)
        elif stage.first == "skip":
            x = SkipUpsampleBlock(channels, activation=activation,
                                  name=block_name(stage.name, 0))([x, pooled_inputs.pop()])
        else:
            x = UpsampleBlock(channels, ratio=internal_ratio, activation=activation,
                              name=block_name(stage.name, 0))([x, pooled_inputs.pop()])
        for index in range(1, stage.repeats + 1):
            dilation = stage.dilations[(index - 1) % len(stage.dilations)] if dilated else 1
            x = FactorizedBlock(channels, ratio=internal_ratio, dilation_rate=dilation,
                                dropout_rate=rate, activation=activation,
                                name=block_name(stage.name, index))(x)
    logits = layers.Conv2DTranspose(num_classes, 2, strides=2, name="fullconv")(x)
    suffix = ("" if encoder == "table1" else f"_{encoder}") + ("" if decoder == "enet" else f"_{decoder}")
    return keras.Model(inputs, logits, name=name or f"navseg{width}{suffix}")


def build_enet(input_shape=(256, 512, 3), num_classes=2, width=128, internal_ratio=4,
               activation="prelu", name=None):
    """Builds ENet (Paszke et al. 2016) as in the reference Torch code, returning logits.

    PReLU in the encoder, ReLU in the decoder; spatial dropout 0.01 in stage 1 and 0.1 after;
    unpooling with the encoder's max-pool positions; a 2x2 stride-2 transposed conv at the end.

    Args:
        input_shape: ``(height, width, channels)``; height and width multiples of 8.
        num_classes: output classes.
        width: channels of stages 2 and 3 (ENet: 128).
        internal_ratio: bottleneck projection ratio (ENet: 4).
        activation: encoder activation (ENet: PReLU).
        name: model name; default ``enet``.

    Returns:
        A functional ``keras.Model`` producing logits at the input resolution.

    Raises:
        ValueError: on an input size not divisible by 8, or a bad argument.

    Example:
        >>> build_enet((64, 128, 3)).output_shape
        (None, 64, 128, 2)
    """
    input_shape = check_input_shape(input_shape)
    _check_common(num_classes, width)
    inputs = keras.Input(input_shape, name="image")
    x = InitialBlock(INITIAL_CHANNELS, activation=activation, use_bias=True, name="initial")(inputs)
    pooled = [x]
    common = dict(internal_ratio=internal_ratio, activation=activation)
    x = ENetBottleneck(64, kind="downsample", dropout_rate=0.01, name=block_name("stage1", 0),
                       **common)(x)
    for index in range(1, 5):
        x = ENetBottleneck(64, dropout_rate=0.01, name=block_name("stage1", index), **common)(x)
    pooled.append(x)
    x = ENetBottleneck(width, kind="downsample", dropout_rate=0.1, name=block_name("stage2", 0),
                       **common)(x)
    for stage in ("stage2", "stage3"):
        for index, (kind, rate) in enumerate(ENET_STAGE23, start=1):
            x = ENetBottleneck(width, kind=kind, dilation_rate=rate, dropout_rate=0.1,
                               name=block_name(stage, index), **common)(x)
    decoder = dict(internal_ratio=internal_ratio, activation="relu")
    for stage, channels, repeats in (("stage4", 64, 2), ("stage5", 16, 1)):
        x = UpsampleBlock(channels, ratio=internal_ratio, activation="relu", use_bias=True,
                          name=block_name(stage, 0))([x, pooled.pop()])
        for index in range(1, repeats + 1):
            x = ENetBottleneck(channels, dropout_rate=0.0, name=block_name(stage, index),
                               **decoder)(x)
    logits = layers.Conv2DTranspose(num_classes, 2, strides=2, name="fullconv")(x)
    return keras.Model(inputs, logits, name=name or "enet")


def _builder(path):
    module, function = path.split(":")
    return getattr(importlib.import_module(module), function)


# The registry's builders (navseg_keras.lite.recipe.schema.MODEL_FAMILIES lists each family once).
MODEL_BUILDERS = {name: _builder(path) for name, (path, _) in MODEL_FAMILIES.items()}


def build_model(name, **kwargs):
    """Builds a registered model by name (``navseg`` or ``enet``) with builder arguments."""
    if name not in MODEL_BUILDERS:
        raise ValueError(f"Unknown model {name!r}; expected one of {sorted(MODEL_BUILDERS)}")
    return MODEL_BUILDERS[name](**kwargs)


def build_from_config(model_config, size):
    """The model a config's ``model`` section describes, at ``size`` (height, width)."""
    m = model_config
    # the keys the family reads; activation None: the model's own
    kwargs = {key: getattr(m, key) for key in MODEL_FAMILIES[m.name][1] if not (key == "activation" and m.activation is None)}
    return MODEL_BUILDERS[m.name]((*size, 3), **kwargs)
