"""navseg_keras: light real-time navigable-space segmentation (Asadi et al. 2019) in Keras 3.

The public names load lazily, so that ``import navseg_keras.runtime`` (the TensorFlow-free
embedded path) does not pull TensorFlow in through this package's ``__init__``.
"""

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "InitialBlock": "navseg_keras.layers",
    "FactorizedBlock": "navseg_keras.layers",
    "UpsampleBlock": "navseg_keras.layers",
    "SkipUpsampleBlock": "navseg_keras.layers",
    "MaxUnpooling2D": "navseg_keras.unpooling",
    "ENetBottleneck": "navseg_keras.layers",
    "build_navseg": "navseg_keras.models",
    "build_enet": "navseg_keras.models",
    "build_model": "navseg_keras.models",
    "count_macs": "navseg_keras.complexity",
    "SegmentationRuntime": "navseg_keras.runtime",
    "deny_amx": "navseg_keras.amx",
    "freespace_boundary": "navseg_keras.stream",
}
# A public name that differs from the attribute in its module (a submodule named "complexity"
# would shadow a function of that name on the package).
_RENAMED = {"model_complexity": ("navseg_keras.complexity", "complexity")}

__all__ = sorted([*_EXPORTS, *_RENAMED]) + ["__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    if name in _RENAMED:
        module, attribute = _RENAMED[name]
        return getattr(importlib.import_module(module), attribute)
    raise AttributeError(f"module 'navseg_keras' has no attribute {name!r}")


def __dir__():
    return __all__
