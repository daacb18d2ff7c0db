"""Parameter, multiply-accumulate and weight-size counts of a built model (Table 3's columns)."""

from dataclasses import asdict, dataclass

import numpy as np

from navseg_keras.model.layers import conv_macs
from navseg_keras.tfkeras import keras

_CONV_TYPES = (keras.layers.Conv2D, keras.layers.DepthwiseConv2D, keras.layers.Conv2DTranspose)


@dataclass(frozen=True)
class Complexity:
    """Counts for one model at its input size."""

    name: str
    input_size: str
    trainable_params: int
    total_params: int
    macs: int
    fp32_weights_kib: float

    def as_dict(self):
        return asdict(self)


def _shape_of(tensor_or_list):
    if isinstance(tensor_or_list, (list, tuple)):
        return [tuple(t.shape[1:]) for t in tensor_or_list]
    return tuple(tensor_or_list.shape[1:])


def layer_macs(layer):
    """MACs of one top-level layer of a functional model (0 for layers without weights' products)."""
    if hasattr(layer, "compute_macs"):
        return layer.compute_macs(_shape_of(layer.input))
    if isinstance(layer, _CONV_TYPES):
        return conv_macs(layer, _shape_of(layer.input))[0]
    return 0


def count_macs(model):
    """Multiply-accumulates for one image, counted from the model's convolution layers.

    Batch norm is excluded (it folds into the convolutions on export), as are additions,
    activations and pooling, following the usual convention for MAC counts.
    """
    return int(sum(layer_macs(layer) for layer in model.layers))


def count_params(weights):
    return int(sum(np.prod(w.shape) for w in weights))


def complexity(model):
    """Returns the :class:`Complexity` of a built model."""
    total = count_params(model.weights)
    height, width = model.input_shape[1:3]
    return Complexity(
        name=model.name,
        input_size=f"{width}x{height}",
        trainable_params=count_params(model.trainable_weights),
        total_params=total,
        macs=count_macs(model),
        fp32_weights_kib=round(total * 4 / 1024, 1),
    )
