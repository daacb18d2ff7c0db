"""navseg_keras: light real-time navigable-space segmentation (Asadi et al. 2019) in Keras 3.

The public names load lazily, so that ``import navseg_keras.lite.runtime`` (the TensorFlow-free
embedded path) does not pull TensorFlow in through this package's ``__init__``.
"""

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "InitialBlock": "navseg_keras.model.layers",
    "FactorizedBlock": "navseg_keras.model.layers",
    "UpsampleBlock": "navseg_keras.model.layers",
    "SkipUpsampleBlock": "navseg_keras.model.layers",
    "MaxUnpooling2D": "navseg_keras.model.layers.unpooling",
    "ENetBottleneck": "navseg_keras.model.layers",
    "build_navseg": "navseg_keras.model.builders",
    "build_enet": "navseg_keras.model.builders",
    "build_model": "navseg_keras.model.builders",
    "count_macs": "navseg_keras.model.complexity",
    "load_keras_model": "navseg_keras.model.io",
    "KerasPredictor": "navseg_keras.model.keras_predictor",
    "SegmentationRuntime": "navseg_keras.lite.runtime",
    "Predictor": "navseg_keras.lite.runtime.predictor",
    "Prediction": "navseg_keras.lite.runtime.predictor",
    "load_predictor": "navseg_keras.model_files",
    "evaluate_predictor": "navseg_keras.lite.scoring.scores",
    "run_stream": "navseg_keras.lite.video.runner",
    "deny_amx": "navseg_keras.lite.runtime.amx",
    "freespace_boundary": "navseg_keras.lite.masks.freespace",
    "L1FilterPruning": "navseg_keras.training.prune_callback",
}
# A public name that differs from the attribute in its module (a submodule named "complexity"
# would shadow a function of that name on the package).
_RENAMED = {"model_complexity": ("navseg_keras.model.complexity", "complexity")}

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
