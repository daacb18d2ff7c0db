"""Loading saved models with clear errors (missing, truncated, unsafe or foreign files)."""

import zipfile
from pathlib import Path

from navseg_keras.cli import UserError


def load_keras_model(path, compile=True):
    """Loads a ``.keras`` file with ``safe_mode=True`` (no arbitrary code such as Lambda layers)."""
    import navseg_keras.distill  # noqa: F401  (registers the custom layers, losses and metrics)
    import navseg_keras.layers  # noqa: F401
    import navseg_keras.losses  # noqa: F401
    import navseg_keras.metrics  # noqa: F401
    from navseg_keras._backend import keras

    path = Path(path)
    if not path.exists():
        raise UserError(f"model file not found: {path}")
    if path.suffix != ".keras":
        raise UserError(f"{path}: expected a .keras file (use navseg_keras.runtime for .tflite)")
    if not zipfile.is_zipfile(path):
        raise UserError(f"{path} is not a valid .keras archive (truncated or corrupt); re-export or "
                        "re-train it")
    try:
        return keras.saving.load_model(path, compile=compile, safe_mode=True)
    except ValueError as error:
        if "safe_mode" in str(error) or "Lambda" in str(error):
            raise UserError(f"{path} holds code (e.g. a Lambda layer) that safe mode refuses to run; "
                            "rebuild the model from navseg_keras layers") from None
        raise UserError(f"{path} could not be loaded: {str(error).splitlines()[0]}") from None
    except (OSError, zipfile.BadZipFile, KeyError) as error:
        raise UserError(f"{path} could not be loaded (corrupt file: {error})") from None
