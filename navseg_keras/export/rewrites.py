"""The Keras-graph rewrites an export traces, so that XNNPACK takes the whole TFLite graph.

- Transposed convs whose output is exactly stride x input become a stride-1 conv +
  DEPTH_TO_SPACE: the same function, and XNNPACK runs TRANSPOSE_CONV slowly, in int8 above all.
- Max-unpooling finds each window's max without EQUAL + CAST, which XNNPACK does not take,
  at a sharpness exact for fp32, fp16 or the int8 calibration range (``unpool_sharpness``).

Each rewrite is a context manager that changes the model's layers only while it is active;
``navseg_keras.export.convert`` enters them around tracing.
"""

import contextlib

import numpy as np


def _is_subpixel_transpose(layer):
    """A transposed conv that a stride-1 conv + DEPTH_TO_SPACE computes exactly (output = s x input)."""
    from navseg_keras.tfkeras import keras

    if not isinstance(layer, keras.layers.Conv2DTranspose):
        return False
    kernel, strides = tuple(layer.kernel_size), tuple(layer.strides)
    return (strides[0] == strides[1] and tuple(layer.dilation_rate) == (1, 1) and layer.output_padding is None
            and layer.data_format == "channels_last" and keras.activations.serialize(layer.activation) == "linear"
            and (layer.padding == "same" or kernel == strides))


def _subpixel_taps(k, s, padding):
    """For one axis: the input offsets ``t`` (output ``s*m + a`` reads input ``m - t`` with kernel
    tap ``a + pad + s*t``), as (t_lo, t_hi, pad)."""
    pad = max(k - s, 0) // 2 if padding == "same" else 0
    return -((s - 1 + pad) // s), (k - 1 - pad) // s, pad


def subpixel_weights(kernel, bias, strides, padding):
    """Sub-pixel form of a transposed conv: (conv kernel, bias, input padding) for a stride-1
    VALID conv to ``s*s*out`` channels that DEPTH_TO_SPACE turns into the transposed conv's output.

    ``kernel`` is Keras' ``(kh, kw, out, in)``; depth-to-space reads channel ``(a*s + b)*out + o``
    into output offset ``(a, b)``, channel ``o``.
    """
    kh, kw, out, inp = kernel.shape
    s = strides[0]
    (lo_h, hi_h, pad_h), (lo_w, hi_w, pad_w) = _subpixel_taps(kh, s, padding), _subpixel_taps(kw, s, padding)
    weights = np.zeros((hi_h - lo_h + 1, hi_w - lo_w + 1, inp, s * s * out), kernel.dtype)
    for a in range(s):
        for b in range(s):
            for dy in range(weights.shape[0]):
                for dx in range(weights.shape[1]):
                    ky, kx = a + pad_h + s * (hi_h - dy), b + pad_w + s * (hi_w - dx)
                    if 0 <= ky < kh and 0 <= kx < kw:
                        weights[dy, dx, :, (a * s + b) * out:(a * s + b + 1) * out] = kernel[ky, kx].T
    bias = np.zeros(out, kernel.dtype) if bias is None else bias
    return weights, np.tile(bias, s * s), ((hi_h, -lo_h), (hi_w, -lo_w))


@contextlib.contextmanager
def subpixel_transposed_convs(model):
    """While active, the model's transposed convs (nested ones too) compute as conv + DEPTH_TO_SPACE.

    The same function (tested to 1e-5), a faster graph: XNNPACK runs TRANSPOSE_CONV slowly, in
    int8 above all (experiments/investigations/export_graph.py compares both graphs). Each layer's ``call`` is
    shadowed on the instance while the export traces the model, then restored; nothing else of
    the model changes. Yields the number of layers rewritten.
    """
    from navseg_keras.tfkeras import tf

    def subpixel_call(layer):
        bias = None if layer.bias is None else np.asarray(layer.bias)
        kernel, bias, pads = subpixel_weights(np.asarray(layer.kernel), bias, layer.strides, layer.padding)
        paddings = [[0, 0], list(pads[0]), list(pads[1]), [0, 0]]

        def call(inputs):
            x = tf.pad(inputs, paddings) if any(any(p) for p in pads) else inputs
            return tf.nn.depth_to_space(tf.nn.conv2d(x, kernel, 1, "VALID") + bias, layer.strides[0])

        return call

    layers = [layer for layer in model._flatten_layers(include_self=False, recursive=True)
              if _is_subpixel_transpose(layer)]
    for layer in layers:
        object.__setattr__(layer, "call", subpixel_call(layer))  # bypasses Keras' layer tracking
    try:
        yield len(layers)
    finally:
        for layer in layers:
            object.__delattr__(layer, "call")


# Exact in float32 for gaps down to 2**-64 (5e-20) and activations up to 2**64 (2e19).
FP32_UNPOOL_SHARPNESS = 2.0 ** 64
# fp16 holds at most 65504, so 2**15 (gaps down to 3e-5 are told apart): the phase-space form
# scales the gap, not the activations, so a large gap overflows to inf, which the mask reads as
# "not the max" (relu(1 - inf) = 0).
FP16_UNPOOL_SHARPNESS = 2.0 ** 15


def unpooling_layers(model):
    from navseg_keras.model.layers.unpooling import MaxUnpooling2D

    return [layer for layer in model._flatten_layers(include_self=False, recursive=True)
            if isinstance(layer, MaxUnpooling2D)]


def unpooling_gaps(model, images, batch_size=8):
    """Per unpooling layer, the largest gap between a 2x2 window's max and its other values.

    This is the range int8 calibration gives that difference tensor, so one int8 step of it
    is ``gap / 255``: the int8 export sets the sharpness to ``255 / gap``.
    """
    from navseg_keras.model.layers.unpooling import window_max_gap

    layers = unpooling_layers(model)
    gaps = [0.0] * len(layers)

    def recording(index, layer):
        original = type(layer).call

        def call(inputs):
            gaps[index] = max(gaps[index], float(window_max_gap(inputs[1])))
            return original(layer, inputs)

        return call

    for index, layer in enumerate(layers):
        object.__setattr__(layer, "call", recording(index, layer))
    try:
        for start in range(0, len(images), batch_size):
            model(images[start:start + batch_size], training=False)
    finally:
        for layer in layers:
            object.__delattr__(layer, "call")
    return gaps


@contextlib.contextmanager
def delegated_unpooling(model, sharpness, phase_space=False):
    """While active, max-unpooling finds each window's max without EQUAL + CAST (XNNPACK takes neither).

    ``sharpness``: one value for every unpooling layer, or a list in ``unpooling_layers`` order
    (see ``navseg_keras.model.layers.unpooling.first_max_mask`` for when the result is exact). ``phase_space``:
    compute in the 2x2 phase layout (``navseg_keras.model.layers.unpooling.unpool_in_phase_space``; float
    graphs only). Yields the number of layers changed.
    """
    layers = unpooling_layers(model)
    values = sharpness if isinstance(sharpness, (list, tuple)) else [sharpness] * len(layers)
    for layer, value in zip(layers, values, strict=True):
        object.__setattr__(layer, "sharpness", float(value))
        object.__setattr__(layer, "phase_space", phase_space)
    try:
        yield len(layers)
    finally:
        for layer in layers:
            object.__delattr__(layer, "sharpness")
            object.__delattr__(layer, "phase_space")


def unpool_sharpness(model, quant, calibration_images):
    """The unpooling sharpness an export uses (None keeps EQUAL + CAST)."""
    if quant == "int8":
        return [255.0 / gap if gap > 0 else FP32_UNPOOL_SHARPNESS
                for gap in unpooling_gaps(model, calibration_images)]
    # An fp16 file may run with fp16 arithmetic (SegmentationRuntime(fp16=True)).
    return FP16_UNPOOL_SHARPNESS if quant == "fp16" else FP32_UNPOOL_SHARPNESS
