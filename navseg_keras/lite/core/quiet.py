"""Silencing C++ log lines (TensorFlow, LiteRT) that bypass Python's sys.stderr. TensorFlow-free."""

import os
import sys
from contextlib import contextmanager


@contextmanager
def stderr_silenced():
    """Send file descriptor 2 to /dev/null for the duration."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real stderr (some notebook kernels): nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
