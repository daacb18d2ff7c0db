"""Loading saved models with clear errors (missing, truncated, unsafe or foreign files)."""

import zipfile
from pathlib import Path

from navseg_keras.lite.core.errors import UserError


def load_keras_model(path, compile=False):
    """Loads a ``.keras`` file with ``safe_mode=True`` (no arbitrary code such as Lambda layers).

    With ``compile=True`` the training objects (loss, metrics, optimizer) are restored as well;
    that needs their classes registered, which :func:`navseg_keras.training.run_dir.load_checkpoint`
    does. Inference, export and pruning load uncompiled.
    """
    import navseg_keras.model.builders  # noqa: F401  (imports every family's module: their custom layers register)
    import navseg_keras.model.layers  # noqa: F401  (the shared blocks)
    from navseg_keras.tfkeras import keras

    path = Path(path)
    if not path.exists():
        raise UserError(f"model file not found: {path}")
    if path.is_dir():
        raise UserError(f"{path} is a folder; give the .keras file inside it")
    if path.suffix != ".keras":
        raise UserError(f"{path}: expected a .keras file (use navseg_keras.lite.runtime for .tflite)")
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
    except (OSError, zipfile.BadZipFile, KeyError, EOFError) as error:
        raise UserError(f"{path} could not be loaded (corrupt file: {error})") from None
    except (TypeError, RuntimeError, AttributeError, IndexError) as error:  # Keras on a damaged config.json
        raise UserError(f"{path} could not be loaded: its model config is damaged ({type(error).__name__}: "
                        f"{str(error)[:160]}); re-export or re-train it") from None
