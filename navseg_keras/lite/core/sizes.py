"""Input sizes as users write them: ``WIDTHxHEIGHT`` text to ``(height, width)``, checked."""

from navseg_keras.lite.core.errors import UserError

MAX_SIDE = 4096  # pixels a side of a model's input


def parse_size(text, option="--input-size"):
    """Parses ``WIDTHxHEIGHT`` (e.g. ``512x256``) into ``(height, width)``."""
    if not isinstance(text, str):
        # YAML reads 0x40 as the hexadecimal number 64, and 512x256 stays a string.
        raise UserError(f"{option} expects WIDTHxHEIGHT such as 512x256; got the number {text!r} "
                        "(YAML reads 0x.. as hexadecimal: quote the value, e.g. '512x256')")
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise UserError(f"{option} expects WIDTHxHEIGHT such as 512x256; got {text!r}") from None
    if width <= 0 or height <= 0 or width % 8 or height % 8:
        raise UserError(f"{option} {text}: width and height must be positive multiples of 8")
    if width > MAX_SIDE or height > MAX_SIDE:  # a batch of such frames would not fit in memory
        raise UserError(f"{option} {text}: at most {MAX_SIDE} pixels a side; the paper's size is 512x256")
    return height, width
