"""Light peers on the same harness as navseg: LR-ASPP on MobileNetV3-Small and Fast-SCNN.

Both take images in [0, 1] and return logits at the input size, like ``build_navseg``, so the
training, export, runtime and benchmarks take them unchanged. Written here from the papers
(Howard et al. 2019, "Searching for MobileNetV3", section 6.4; Poudel et al. 2019, "Fast-SCNN");
nothing is downloaded: the MobileNetV3 backbone comes from ``keras.applications`` with
``weights=None`` and trains from scratch.

Two departures, both to stay on TFLite builtins at this project's input sizes:

- LR-ASPP reads its high-level features at 1/16 from the end of MobileNetV3-Small's 1/16
  stage (``expanded_conv_7``), where the paper removes the last stage's stride and dilates it;
  the 1/32 stage is left out. Its pooled branch is a global average (MEAN), not the paper's
  49x49 average pool with stride (16, 20), which assumes 1024x2048 inputs.
- Fast-SCNN's pyramid pooling uses bins 1, 2 and 4 (the paper: 1, 2, 3, 6): all three divide
  the 1/32 map of a 512x256 input, so pooling and upsampling stay integer-strided; a bin that
  does not divide a smaller map is left out.
"""

from navseg_keras.backend import keras

layers = keras.layers
PYRAMID_BINS = (1, 2, 4)  # Fast-SCNN's pooling bins; those that do not divide the 1/32 map are left out


def _check_shape(input_shape, multiple, model):
    height, width, channels = input_shape
    if height % multiple or width % multiple or channels != 3:
        raise ValueError(f"{model} needs RGB inputs whose height and width are multiples of {multiple}. "
                         f"Received: input_shape={tuple(input_shape)!r}")


def _bn_relu(x, name):
    x = layers.BatchNormalization(momentum=0.9, epsilon=1e-3, name=f"{name}_bn")(x)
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
    y = layers.BatchNormalization(momentum=0.9, epsilon=1e-3, name=f"{name}_project_bn")(y)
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
    low = layers.BatchNormalization(momentum=0.9, epsilon=1e-3, name="fusion_low_bn")(
        layers.Conv2D(128, 1, use_bias=False, name="fusion_low")(low))
    high = layers.BatchNormalization(momentum=0.9, epsilon=1e-3, name="fusion_high_bn")(
        layers.Conv2D(128, 1, use_bias=False, name="fusion_high")(high))
    x = layers.ReLU(name="fusion_relu")(layers.Add(name="fusion_add")([low, high]))
    # Classifier, then logits at the input size.
    x = _separable(x, 128, 1, "classifier_ds1")
    x = _separable(x, 128, 1, "classifier_ds2")
    x = layers.Dropout(0.1, name="classifier_dropout")(x)
    x = layers.Conv2D(num_classes, 1, name="classifier_logits")(x)
    logits = layers.UpSampling2D(8, interpolation="bilinear", name="logits_up")(x)
    return keras.Model(inputs, logits, name=name or "fast_scnn")


def build_lraspp_mobilenetv3_small(input_shape=(256, 512, 3), num_classes=2, name=None):
    """LR-ASPP (Howard et al. 2019) on MobileNetV3-Small from ``keras.applications``, from scratch."""
    _check_shape(input_shape, 16, "LR-ASPP MobileNetV3-Small")
    backbone = keras.applications.MobileNetV3Small(input_shape=input_shape, include_top=False, weights=None,
                                                   include_preprocessing=False)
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
    return keras.Model(backbone.input, logits, name=name or "lraspp_mobilenetv3_small")
