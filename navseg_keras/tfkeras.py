"""Imports TensorFlow and Keras once, with the TensorFlow backend and without start-up noise.

Every module of the TensorFlow half that needs Keras imports it from here, so the backend check
and the quiet import happen in one place. ``navseg_keras.lite`` never imports this one.
"""

import os
import sys

from navseg_keras.lite.core.quiet import stderr_silenced


def _import_quietly():
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    backend = os.environ.get("KERAS_BACKEND", "tensorflow")
    if backend != "tensorflow":
        raise ImportError(
            f"navseg_keras needs the TensorFlow backend; KERAS_BACKEND={backend!r}. "
            "Unset KERAS_BACKEND or set it to 'tensorflow'."
        )
    os.environ["KERAS_BACKEND"] = "tensorflow"
    if "tensorflow" in sys.modules:
        import tensorflow as tf_module
    else:
        # TensorFlow's oneDNN and absl banners are written by C++ at import time.
        with stderr_silenced():
            import tensorflow as tf_module
    import keras as keras_module

    if keras_module.backend.backend() != "tensorflow":
        raise ImportError(
            "Keras was already imported with the "
            f"{keras_module.backend.backend()!r} backend; import navseg_keras first "
            "or set KERAS_BACKEND=tensorflow."
        )
    tf_module.get_logger().setLevel("ERROR")
    import absl.logging  # the TFLite converter warns through absl on every conversion

    absl.logging.set_verbosity(absl.logging.ERROR)
    return tf_module, keras_module


tf, keras = _import_quietly()
silenced_stderr = stderr_silenced


def set_tf_threads(threads):
    """Sets TensorFlow's intra-op threads; returns False once TF has started (it can then not change)."""
    try:
        tf.config.threading.set_intra_op_parallelism_threads(threads)
        tf.config.threading.set_inter_op_parallelism_threads(1)
        return True
    except RuntimeError:
        return False


__all__ = ["tf", "keras", "silenced_stderr", "set_tf_threads"]
