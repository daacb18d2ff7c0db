"""Helpers shared by the command-line entry points: one-line errors, size parsing, --no-amx."""

import os
import sys


class UserError(Exception):
    """A mistake in the user's input: shown as one line, without a traceback."""


def parse_size(text, option="--input-size"):
    """Parses ``WIDTHxHEIGHT`` (e.g. ``512x256``) into ``(height, width)``."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise UserError(f"{option} expects WIDTHxHEIGHT such as 512x256; got {text!r}") from None
    if width <= 0 or height <= 0 or width % 8 or height % 8:
        raise UserError(f"{option} {text}: width and height must be positive multiples of 8")
    return height, width


def add_no_amx_flag(parser):
    parser.add_argument("--no-amx", action="store_true",
                        help="keep XNNPACK off Intel AMX: faster int8 for these narrow models (navseg_keras.amx)")


def apply_no_amx_flag(args):
    """Acts on ``--no-amx`` before any model is loaded; children inherit it through the environment."""
    if not args.no_amx:
        return
    from navseg_keras import amx

    os.environ[amx.ENV_VAR] = "1"
    try:
        amx.deny_amx()
    except amx.AmxError as error:
        raise UserError(str(error)) from None


def run_main(body, argv):
    """Runs ``body(argv)``, turning :class:`UserError` and Ctrl-C into a message and exit code."""
    try:
        return body(argv)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
