"""Light peers on the same harness as navseg: LR-ASPP on MobileNetV3-Small, Fast-SCNN, TwinLiteNet+.

Both take images in [0, 1] and return logits at the input size, like ``build_navseg``, so the
training, export, runtime and benchmarks take them unchanged. Written here from the papers
(Howard et al. 2019, "Searching for MobileNetV3", section 6.4; Poudel et al. 2019, "Fast-SCNN";
Che et al. 2024, "TwinLiteNet+", its drivable-area branch alone); nothing is downloaded: the MobileNetV3 backbone comes from ``keras.applications`` with
``weights=None`` and trains from scratch.

Two departures, both to stay on TFLite builtins at this project's input sizes:

- LR-ASPP reads its high-level features at 1/16 from the end of MobileNetV3-Small's 1/16
  stage (``expanded_conv_7``), where the paper removes the last stage's stride and dilates it;
  the 1/32 stage is left out. Its pooled branch is a global average (MEAN), not the paper's
  49x49 average pool with stride (16, 20), which assumes 1024x2048 inputs.
- Fast-SCNN's pyramid pooling uses bins 1, 2 and 4 (the paper: 1, 2, 3, 6): all three divide
  the 1/32 map of a 512x256 input, so pooling and upsampling stay integer-strided; a bin that
  does not divide a smaller map is left out.
- TwinLiteNet+'s attention module (CAAM) splits the 1/8 map into 2x4 bins; where 4 does not
  divide the map's width (240x176 gives 30x22) it uses 2x2 bins, then 1x1. Its image pyramid
  averages with fixed depthwise convolutions (see ``_image_pyramid``), which int8 quantizes.
"""

from navseg_keras.model.layers.common import BN_MOMENTUM, SERIALIZATION_PACKAGE
from navseg_keras.tfkeras import keras

layers = keras.layers
# Every peer's batch norms use BN_MOMENTUM (torchvision's 0.1): moving statistics that keep up from scratch.
PYRAMID_BINS = (1, 2, 4)  # Fast-SCNN's pooling bins; those that do not divide the 1/32 map are left out


def _check_shape(input_shape, multiple, model):
    height, width, channels = input_shape
    if height % multiple or width % multiple or channels != 3:
        raise ValueError(f"{model} needs RGB inputs whose height and width are multiples of {multiple}. "
                         f"Received: input_shape={tuple(input_shape)!r}")


def _bn_relu(x, name):
    x = layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=1e-3, name=f"{name}_bn")(x)
    return layers.ReLU(name=f"{name}_relu")(x)


def _conv(x, filters, kernel, strides, name):
    x = layers.Conv2D(filters, kernel, strides=strides, padding="same", use_bias=False, name=name)(x)
    return _bn_relu(x, name)


def _separable(x, filters, strides, name):
    x = layers.DepthwiseConv2D(3, strides=strides, padding="same", use_bias=False, name=f"{name}_dw")(x)
    x = _bn_relu(x, f"{name}_dw")
    return _conv(x, filters, 1, 1, f"{name}_pw")


def _inverted_residual(x, filters, strides, expansion, name):
    shortcut = x
    y = _conv(x, x.shape[-1] * expansion, 1, 1, f"{name}_expand")
    y = layers.DepthwiseConv2D(3, strides=strides, padding="same", use_bias=False, name=f"{name}_dw")(y)
    y = _bn_relu(y, f"{name}_dw")
    y = layers.Conv2D(filters, 1, use_bias=False, name=f"{name}_project")(y)
    y = layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=1e-3, name=f"{name}_project_bn")(y)
    if strides == 1 and shortcut.shape[-1] == filters:
        y = layers.Add(name=f"{name}_add")([shortcut, y])
    return y


def build_fast_scnn(input_shape=(256, 512, 3), num_classes=2, name=None):
    """Fast-SCNN (Poudel et al. 2019): learning to downsample, global features, fusion, classifier."""
    _check_shape(input_shape, 32, "Fast-SCNN")
    height, width = input_shape[:2]
    inputs = keras.Input(input_shape, name="image")
    # Learning to downsample: to 1/8, the high-resolution branch.
    x = _conv(inputs, 32, 3, 2, "down_conv")
    x = _separable(x, 48, 2, "down_ds1")
    high = _separable(x, 64, 2, "down_ds2")
    # Global feature extractor: inverted residuals to 1/32.
    x = high
    for stage, (filters, strides) in enumerate(((64, 2), (96, 2), (128, 1))):
        for index in range(3):
            x = _inverted_residual(x, filters, strides if index == 0 else 1, 6, f"global{stage}_{index}")
    # Pyramid pooling on the 1/32 map.
    h, w = height // 32, width // 32
    pooled = [x]
    for bins in (b for b in PYRAMID_BINS if h % b == 0 and w % b == 0):
        y = layers.AveragePooling2D((h // bins, w // bins), name=f"ppm{bins}_pool")(x)
        y = _conv(y, 32, 1, 1, f"ppm{bins}_conv")
        pooled.append(layers.UpSampling2D((h // bins, w // bins), interpolation="bilinear", name=f"ppm{bins}_up")(y))
    x = _conv(layers.Concatenate(name="ppm_concat")(pooled), 128, 1, 1, "ppm_fuse")
    # Feature fusion at 1/8.
    low = layers.UpSampling2D(4, interpolation="bilinear", name="fusion_up")(x)
    low = layers.DepthwiseConv2D(3, padding="same", use_bias=False, name="fusion_dw")(low)
    low = _bn_relu(low, "fusion_dw")
    low = layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=1e-3, name="fusion_low_bn")(
        layers.Conv2D(128, 1, use_bias=False, name="fusion_low")(low))
    high = layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=1e-3, name="fusion_high_bn")(
        layers.Conv2D(128, 1, use_bias=False, name="fusion_high")(high))
    x = layers.ReLU(name="fusion_relu")(layers.Add(name="fusion_add")([low, high]))
    # Classifier, then logits at the input size.
    x = _separable(x, 128, 1, "classifier_ds1")
    x = _separable(x, 128, 1, "classifier_ds2")
    x = layers.Dropout(0.1, name="classifier_dropout")(x)
    x = layers.Conv2D(num_classes, 1, name="classifier_logits")(x)
    logits = layers.UpSampling2D(8, interpolation="bilinear", name="logits_up")(x)
    return keras.Model(inputs, logits, name=name or "fast_scnn")


def build_lraspp_mobilenetv3_small(input_shape=(256, 512, 3), num_classes=2, name=None, minimalistic=False):
    """LR-ASPP (Howard et al. 2019) on MobileNetV3-Small from ``keras.applications``, from scratch.

    ``minimalistic``: the paper's minimalistic backbone (ReLU, no squeeze-excite, 3x3 kernels only),
    whose int8 graph XNNPACK delegates whole (no HARD_SWISH).
    """
    _check_shape(input_shape, 16, "LR-ASPP MobileNetV3-Small")
    backbone = keras.applications.MobileNetV3Small(input_shape=input_shape, include_top=False, weights=None,
                                                   include_preprocessing=False, minimalistic=minimalistic)
    # keras.applications builds its batch norms with momentum 0.999 (for fine-tuning ImageNet weights):
    # from scratch on 45 steps an epoch their moving statistics stay near the initial ones for
    # thousands of steps, and inference gave a constant mask (val ground IoU 0 after 5 epochs).
    for layer in backbone.layers:
        if isinstance(layer, layers.BatchNormalization):
            layer.momentum = BN_MOMENTUM
    low = backbone.get_layer("expanded_conv_2_add").output  # 1/8, 24 channels
    high = backbone.get_layer("expanded_conv_7_add").output  # 1/16, 48 channels
    x = _bn_relu(layers.Conv2D(128, 1, use_bias=False, name="lraspp_conv")(high), "lraspp_conv")
    gate = layers.GlobalAveragePooling2D(keepdims=True, name="lraspp_pool")(high)
    gate = layers.Conv2D(128, 1, activation="sigmoid", name="lraspp_gate")(gate)
    x = layers.Multiply(name="lraspp_scale")([x, gate])
    x = layers.UpSampling2D(2, interpolation="bilinear", name="lraspp_up")(x)
    x = layers.Add(name="lraspp_add")([layers.Conv2D(num_classes, 1, name="lraspp_high_logits")(x),
                                       layers.Conv2D(num_classes, 1, name="lraspp_low_logits")(low)])
    logits = layers.UpSampling2D(8, interpolation="bilinear", name="logits_up")(x)
    default = "lraspp_mobilenetv3_small_minimalistic" if minimalistic else "lraspp_mobilenetv3_small"
    return keras.Model(backbone.input, logits, name=name or default)


def build_lraspp_mobilenetv3_small_minimalistic(input_shape=(256, 512, 3), num_classes=2, name=None):
    return build_lraspp_mobilenetv3_small(input_shape, num_classes, name, minimalistic=True)


# TwinLiteNet+ sizes (Che et al. 2024, Table 1; the authors' configuration): ESP blocks at 1/4
# (p) and 1/8 (q), and the channel widths c0..c4.
TWINLITE_SIZES = {"nano": (1, 1, (4, 8, 16, 32, 64)), "small": (2, 3, (8, 16, 32, 64, 128))}
CAAM_BINS = ((2, 4), (2, 2), (1, 1))  # the first that divides the 1/8 map is used


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
class MatMul(layers.Layer):
    """``a @ b`` (``b`` transposed with ``transpose_b``) over the trailing two axes, the leading
    ones batched: one BATCH_MATMUL in TFLite, where ``layers.Dot`` batches over axis 0 only."""

    def __init__(self, transpose_b=False, **kwargs):
        super().__init__(**kwargs)
        self.transpose_b = transpose_b

    def call(self, a, b):
        if self.transpose_b:
            b = keras.ops.swapaxes(b, -1, -2)
        return keras.ops.matmul(a, b)

    def get_config(self):
        return {**super().get_config(), "transpose_b": self.transpose_b}


def _prelu(name, shared_axes=(1, 2)):
    # PyTorch's PReLU starts at slope 0.25 (Keras's at 0, a ReLU), as the authors trained it.
    return layers.PReLU(alpha_initializer=keras.initializers.Constant(0.25), shared_axes=list(shared_axes), name=name)


def _bn_prelu(x, name):
    x = layers.BatchNormalization(momentum=BN_MOMENTUM, epsilon=1e-3, name=f"{name}_bn")(x)
    return _prelu(f"{name}_prelu")(x)


def _conv_bn_prelu(x, filters, name, kernel=3, strides=1):
    x = layers.Conv2D(filters, kernel, strides=strides, padding="same", use_bias=False, name=name)(x)
    return _bn_prelu(x, name)


def _esp_branches(x, filters, conv, name):
    """ESP's split-transform-merge: five dilated branches (1, 2, 4, 8, 16) of one reduced map,
    summed hierarchically (de-gridding) and concatenated to ``filters`` channels."""
    n = max(filters // 5, 1)
    outputs = [conv(x, filters - 4 * n, 1, f"{name}_d1")]
    total = None
    for dilation in (2, 4, 8, 16):
        y = conv(x, n, dilation, f"{name}_d{dilation}")
        total = y if total is None else layers.Add(name=f"{name}_sum{dilation}")([total, y])
        outputs.append(total)
    return layers.Concatenate(name=f"{name}_concat")(outputs)


def _dilated_conv(x, filters, dilation, name):
    return layers.Conv2D(filters, 3, padding="same", dilation_rate=dilation, use_bias=False, name=name)(x)


def _dilated_separable(x, filters, dilation, name):
    x = layers.DepthwiseConv2D(3, padding="same", dilation_rate=dilation, use_bias=False, name=f"{name}_dw")(x)
    return layers.Conv2D(filters, 1, use_bias=False, name=f"{name}_pw")(x)


def _strided_esp(x, filters, name):
    n = max(filters // 5, 1)
    x = layers.Conv2D(n, 3, strides=2, padding="same", use_bias=False, name=f"{name}_reduce")(x)
    return _bn_prelu(_esp_branches(x, filters, _dilated_conv, name), name)


def _depthwise_esp(x, name):
    filters = x.shape[-1]
    y = _dilated_separable(x, max(filters // 5, 1), 1, f"{name}_reduce")
    y = layers.Add(name=f"{name}_add")([x, _esp_branches(y, filters, _dilated_separable, name)])
    return _bn_prelu(y, name)


def _caam(x, name):
    """TwinLiteNet+'s class activation attention: per-bin class centres from a 1x1 "CAM", mixed
    across bins (a graph convolution), then every pixel attends to its bin's centres."""
    height, width, channels = x.shape[1:]
    bins_h, bins_w = next(b for b in CAAM_BINS if height % b[0] == 0 and width % b[1] == 0)
    bins, cell_h, cell_w, inner = bins_h * bins_w, height // bins_h, width // bins_w, channels // 2
    pixels = cell_h * cell_w

    def split(t, name):  # (H, W, C) -> (bins, pixels of a bin, C)
        t = layers.Reshape((bins_h, cell_h, bins_w, cell_w, t.shape[-1]), name=f"{name}_grid")(t)
        t = layers.Permute((1, 3, 2, 4, 5), name=f"{name}_bins")(t)
        return layers.Reshape((bins, pixels, t.shape[-1]), name=f"{name}_split")(t)

    cam = layers.Conv2D(channels, 1, name=f"{name}_cam")(x)  # one "class" per channel, as the authors'
    score = layers.AveragePooling2D((cell_h, cell_w), name=f"{name}_cam_pool")(cam)
    score = layers.Reshape((bins, channels, 1), name=f"{name}_score")(layers.Activation("sigmoid")(score))
    features = split(x, f"{name}_x")
    weights = layers.Permute((1, 3, 2), name=f"{name}_cam_t")(split(cam, f"{name}_cam"))  # (bins, K, pixels)
    weights = layers.Softmax(axis=-1, name=f"{name}_pixel_softmax")(weights)
    centres = layers.Multiply(name=f"{name}_confident")([MatMul(name=f"{name}_centres")(weights, features),
                                                         score])  # (bins, K, C)
    # Graph convolution over the bins (a 1x1 conv across them, residual, PReLU), then a linear map of C.
    across = layers.Permute((2, 3, 1), name=f"{name}_nodes")(centres)  # (K, C, bins)
    mixed = layers.Add(name=f"{name}_gcn_add")([layers.Dense(bins, use_bias=False, name=f"{name}_gcn_nodes")(
        across), across])
    mixed = _prelu(f"{name}_gcn_prelu")(mixed)
    local = layers.Dense(channels, use_bias=False, name=f"{name}_gcn_linear")(
        layers.Permute((3, 1, 2), name=f"{name}_gcn_back")(mixed))  # (bins, K, C)
    fused = layers.Dense(1, name=f"{name}_fuse")(layers.Permute((2, 3, 1), name=f"{name}_fuse_t")(local))
    fused = _prelu(f"{name}_fuse_prelu", (1, 2, 3))(fused)  # (K, C, 1): one for all bins
    query = layers.Dense(inner, name=f"{name}_query")(features)  # (bins, pixels, C/2)
    key = layers.Dense(inner, name=f"{name}_key")(local)  # (bins, K, C/2)
    value = layers.Dense(inner, name=f"{name}_value")(
        layers.Reshape((channels, channels), name=f"{name}_global")(fused))  # (K, C/2)
    affinity = layers.Softmax(axis=-1, name=f"{name}_affinity")(
        MatMul(transpose_b=True, name=f"{name}_qk")(query, key))  # (bins, pixels, K)
    # Every bin shares the global centres, so all bins' pixels meet one value matrix.
    flat = layers.Reshape((bins * pixels, channels), name=f"{name}_affinity_flat")(affinity)
    out = MatMul(name=f"{name}_attend")(flat, value)  # (bins * pixels, C/2)
    out = layers.Reshape((bins_h, bins_w, cell_h, cell_w, inner), name=f"{name}_out_grid")(out)
    out = layers.Reshape((height, width, inner), name=f"{name}_recover")(
        layers.Permute((1, 3, 2, 4, 5), name=f"{name}_out_bins")(out))
    out = _bn_prelu(layers.Conv2D(channels, 1, use_bias=False, name=f"{name}_out")(out), f"{name}_out")
    return layers.Add(name=f"{name}_residual")([x, out])


def _image_pyramid(image):
    """The image at 1/2 and 1/4, each a 3x3 mean with stride 2 of the one before, zero padding
    counted as in PyTorch's ``AvgPool2d(3, 2, padding=1)``. A fixed depthwise convolution, not
    AVERAGE_POOL_2D: that op keeps its input's int8 scale, which the concatenations the pyramid
    feeds ask to differ, and TFLite's int8 quantizer then fails."""
    levels = []
    for name in ("image_half", "image_quarter"):
        image = layers.DepthwiseConv2D(3, strides=2, padding="same", use_bias=False, trainable=False, name=name,
                                       depthwise_initializer=keras.initializers.Constant(1 / 9))(image)
        levels.append(image)
    return levels


def _up_block(x, filters, image, name, last=False):
    x = layers.Conv2DTranspose(filters, 2, strides=2, use_bias=False, name=f"{name}_deconv")(x)
    x = _bn_prelu(x, f"{name}_deconv")
    if not last:
        x = _conv_bn_prelu(layers.Concatenate(name=f"{name}_image")([x, image]), filters, f"{name}_conv1")
    return _conv_bn_prelu(x, filters, f"{name}_conv2")


def build_twinlitenet_plus(input_shape=(256, 512, 3), num_classes=2, size="nano", name=None):
    """TwinLiteNet+ (Che et al. 2024) at ``size`` nano or small, its drivable-area branch: an ESPNet
    encoder to 1/8 fed with an image pyramid, CAAM attention, three upsampling blocks."""
    if size not in TWINLITE_SIZES:
        raise ValueError(f"TwinLiteNet+ size {size!r}: use one of {', '.join(TWINLITE_SIZES)}")
    _check_shape(input_shape, 8, "TwinLiteNet+")
    p, q, (c0, c1, c2, c3, c4) = TWINLITE_SIZES[size]
    inputs = keras.Input(input_shape, name="image")
    half, quarter = _image_pyramid(inputs)
    x = _conv_bn_prelu(inputs, c0, "level1", strides=2)
    x = _conv_bn_prelu(layers.Concatenate(name="level1_image")([x, half]), c1, "b1")
    down = _strided_esp(x, c2, "level2_0")
    x = down
    for index in range(p):
        x = _depthwise_esp(x, f"level2_{index + 1}")
    x = layers.Concatenate(name="level2_image")([x, down, quarter])
    x = _conv_bn_prelu(x, c3 + 3, "b2")
    down = _strided_esp(x, c3, "level3_0")
    x = down
    for index in range(q):
        x = _depthwise_esp(x, f"level3_{index + 1}")
    x = _conv_bn_prelu(layers.Concatenate(name="level3_concat")([down, x]), c2, "b3")
    assert c4 == 2 * c3  # the concatenation above is c4 wide
    x = _conv_bn_prelu(_caam(x, "caam"), c1, "caam_conv")
    x = _up_block(x, c0, quarter, "up1")
    x = _up_block(x, 8, half, "up2")
    logits = _up_block(x, num_classes, None, "head", last=True)
    return keras.Model(inputs, logits, name=name or f"twinlitenet_plus_{size}")


def build_twinlitenet_plus_nano(input_shape=(256, 512, 3), num_classes=2, name=None):
    return build_twinlitenet_plus(input_shape, num_classes, "nano", name)


def build_twinlitenet_plus_small(input_shape=(256, 512, 3), num_classes=2, name=None):
    return build_twinlitenet_plus(input_shape, num_classes, "small", name)
