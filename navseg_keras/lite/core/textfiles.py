"""Users' text files read one way: UTF-8 (a byte-order mark allowed), with one line naming the file and
the first byte that is not, so no reader ends in a UnicodeDecodeError; JSON checked for its top-level kind."""

import json
from pathlib import Path

from navseg_keras.lite.core.errors import UserError


class InputError(UserError):
    """A user's file that cannot be read as the text it should be; the message names it."""


def read_text(path, what):
    """The text of ``path`` (``what`` names it in messages: ``--config``, ``--from-json``)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise InputError(f"{what} {path}: is a folder, not a file") from None
    except OSError as error:
        raise InputError(f"{what} {path}: cannot read it ({error.strerror or error})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputError(f"{what} {path}: not UTF-8 text (byte {error.start} is 0x{data[error.start]:02x}); "
                         "save it as UTF-8") from None


def read_json(path, what, kind=dict):
    """The JSON document of ``path``, refused unless its top level is ``kind`` (a type or a tuple of
    them; None takes any)."""
    text = read_text(path, what)
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{what} {path}: not valid JSON (line {error.lineno}, column {error.colno}: "
                         f"{error.msg})") from None
    if kind is not None and not isinstance(document, kind):
        expected = "an object {...}" if kind is dict else "a list [...]"
        raise InputError(f"{what} {path}: expected {expected} at the top, got {type(document).__name__}")
    return document


def yaml_problem(error):
    """A PyYAML error in one line: where, and what (its own message spans lines)."""
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    what = getattr(error, "problem", None) or getattr(error, "context", None) or str(error)
    return where + " ".join(str(what).split())


def parse_yaml(text, what, path):
    """The YAML document in ``text`` (read from ``path``), one line naming the place otherwise."""
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise InputError(f"{what} {path}: not valid YAML ({yaml_problem(error)})") from None


def read_yaml(path, what):
    """The YAML document of ``path``: UTF-8 text (:func:`read_text`), parsed safely."""
    return parse_yaml(read_text(path, what), what, path)
