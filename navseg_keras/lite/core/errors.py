"""The one base of every user-facing error. The library raises its subclasses, each message naming
the file or setting at fault and how to fix it; only the command layer
(:func:`navseg_keras.lite.cli.run_main`) turns them into one line and an exit code.
"""


class UserError(Exception):
    """A mistake in the user's input: shown as one line, without a traceback. A message that quotes
    another library's error (OpenCV's and PyYAML's span lines) is folded onto one line here, once."""

    def __init__(self, message="", *args):
        super().__init__(" ".join(str(message).split()), *args)
