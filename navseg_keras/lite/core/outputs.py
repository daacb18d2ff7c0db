"""Output paths checked before any work, and files written through a temporary name and a rename.

Every command checks the paths it will write when it parses its options (a folder where a file
is wanted and the reverse, a missing parent folder, no write permission, a suffix the writer
cannot produce), so a run never works for minutes and then fails at its last write. Every
report, JSON file and model is written to a hidden temporary name beside its target and
renamed over it, so a kill or a full disk never leaves a truncated file where a good one stood.
"""

import contextlib
import errno
import json
import os
import shutil
from pathlib import Path

from navseg_keras.lite.core.errors import UserError


class OutputError(UserError):
    """An output path that cannot be written as asked."""


def docs_target(repo, relative, publish=False):
    """Where a reproduction script writes ``relative`` (a path under docs/): there with ``--publish``, else
    the same path under runs/ (scratch), so rerunning a script leaves the committed docs as they are."""
    return Path(repo) / relative if publish else Path(repo) / "runs" / relative


PUBLISH_HELP = "write into docs/ (default: the same paths under runs/docs/, leaving the committed docs as they are)"


def report_data_path(report, name=None):
    """Where a report's data goes: ``data/NAME.json`` in the report's folder, NAME the report's own
    (``docs/reports/stream.md`` keeps ``docs/reports/data/stream.json``) or its block's."""
    report = Path(report)
    return report.parent / "data" / f"{name or report.stem}.json"


def write_report_data(report, data, name=None):
    """The figures a report shows, beside it (:func:`report_data_path`), so that a script's ``--render-from``
    makes the same report again without measuring (tests/lite/test_report_data.py checks it does)."""
    path = report_data_path(report, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, compact_json(data) + "\n")
    return path


def compact_json(value, indent=0):
    """``value`` as indented JSON with each innermost object or list on one line: a score's metrics or a
    profile row is one line, not one line a figure, so a report's data stays a page a reader can scan."""
    if not isinstance(value, (dict, list)) or not any(isinstance(v, (dict, list)) for v in _values(value)):
        return json.dumps(value)
    inner = " " * (indent + 2)
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(str(k))}: {compact_json(v, indent + 2)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    return "[\n" + ",\n".join(inner + compact_json(v, indent + 2) for v in value) + "\n" + " " * indent + "]"


def _values(container):
    return container.values() if isinstance(container, dict) else container


def publish_report(report, text, data):
    """Writes the page ``report`` and the data it was rendered from beside it (:func:`write_report_data`)."""
    Path(report).parent.mkdir(parents=True, exist_ok=True)  # a first scratch report under runs/docs/
    write_text_atomic(report, text)
    return write_report_data(report, data)


def folded(lines, width=110):
    """A report's lines with prose folded at ``width``: code blocks, tables, headings and images as they are,
    a list item's continuation indented under it."""
    import textwrap

    fenced = False
    for line in lines:
        fenced ^= line.startswith("```")
        if fenced or line.startswith(("```", "|", "#", "!")) or len(line) <= width:
            yield line
        else:
            yield textwrap.fill(line, width, subsequent_indent="  " if line.startswith("- ") else "")


def shown_path(path, repo):
    """``path`` as a report shows it: from the repository ``repo``, from ../shared beside it, else as it is."""
    path = Path(path).resolve()
    repo = Path(repo).resolve()
    for root, shown in ((repo, ""), (repo.parent / "shared", "../shared/")):
        if path.is_relative_to(root):
            return shown + str(path.relative_to(root))
    return str(path)


def publish_block(target, text, data):
    """``DOC#NAME``: ``text`` into DOC's generated block NAME (:func:`with_generated_block`) and the data it was
    rendered from to DOC's ``data/NAME.json`` (:func:`write_report_data`); returns that file."""
    doc, _, name = target.partition("#")
    if not name:
        raise OutputError(f"--publish {target}: expected DOC#NAME, e.g. docs/reports/adaptation.md#adapt_camvid")
    write_text_atomic(doc, with_generated_block(Path(doc).read_text(), name, text))
    return write_report_data(doc, data, name)


def generated_block(text, name):
    """The text between ``<!-- generated: NAME -->`` and ``<!-- /generated: NAME -->`` in a report, or None."""
    start, end = f"<!-- generated: {name} -->\n", f"<!-- /generated: {name} -->"
    if start not in text or end not in text:
        return None
    return text.split(start, 1)[1].split(end, 1)[0]


def with_generated_block(text, name, block):
    """``text`` with its block ``name`` replaced by ``block`` (a report's other text is kept as written)."""
    if generated_block(text, name) is None:
        raise OutputError(f"no block <!-- generated: {name} --> ... <!-- /generated: {name} --> in the report; "
                          "add the two markers where the table goes")
    start, end = f"<!-- generated: {name} -->\n", f"<!-- /generated: {name} -->"
    before, rest = text.split(start, 1)
    return before + start + block + end + rest.split(end, 1)[1]


def _writable_folder(folder, option, path):
    if not folder.exists():
        raise OutputError(f"{option} {path}: the folder {folder} does not exist; create it or choose another path")
    if not folder.is_dir():
        raise OutputError(f"{option} {path}: {folder} is a file, not a folder; choose another path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: the folder {folder} is not writable; choose a writable path")


def check_output_file(path, option, suffixes=None):
    """Refuses a file output that cannot be written; returns it as a Path.

    Args:
        path: the file to be written.
        option: the option or setting that named it, for the message (``--summary-json``).
        suffixes: the suffixes the writer can produce (``(".json",)``); None accepts any.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; give a file name inside it, e.g. {path / ('out' + (suffixes or ('',))[0])}")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise OutputError(f"{option} {path}: expected a {' or '.join(suffixes)} file")
    _writable_folder(path.parent if str(path.parent) else Path("."), option, path)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{option} {path}: the file exists and is not writable; choose another path")
    return path


def check_output_dir(path, option):
    """Creates a folder output (and its parents) now, or refuses it; returns it as a Path."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file, not a folder; choose a folder path")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{option} {path}: cannot create the folder ({error.strerror}); choose another path") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: the folder is not writable; choose a writable path")
    return path


def _free_space(path):
    """The free space on the file system that holds ``path`` (or its nearest existing folder), as text."""
    folder = Path(path).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return "unknown space"
    return f"{free / 2**20:.1f} MiB" if free < 2**30 else f"{free / 2**30:.1f} GiB"


def describe_write_error(path, error):
    """One line for an OSError met writing ``path``: what went wrong, in words a user acts on."""
    path = Path(path)
    code = getattr(error, "errno", None)
    if code in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)):
        reason = (f"the disk is full ({error.strerror or 'no space left'}; {_free_space(path)} free there); free "
                  "some space or write elsewhere")
    elif code in (errno.EACCES, errno.EPERM):
        reason = "permission denied; choose a writable path"
    elif code == errno.EROFS:
        reason = "the file system is read-only; choose a writable path"
    elif code == errno.ENOENT:
        reason = f"its folder {path.parent} is gone (removed or unmounted while running)"
    else:
        reason = error.strerror or str(error)
    return f"cannot write {path}: {reason}; the previous file, if any, is kept"


@contextlib.contextmanager
def atomic_target(path):
    """Yields a temporary path beside ``path`` (same suffix) to write; renames it over ``path`` on success.

    On an error the temporary file is removed and the old ``path``, if any, is left as it was; an
    OSError (a full disk, a folder gone) becomes one :class:`OutputError` line naming ``path``.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as error:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(error, OSError):
            raise OutputError(describe_write_error(path, error)) from None
        raise


def write_bytes_atomic(path, data):
    """Writes bytes through a temporary file and a rename; an OSError is one line naming the file."""
    with atomic_target(path) as tmp:
        Path(tmp).write_bytes(data)


def write_text_atomic(path, text):
    """Writes text through a temporary file and a rename (UTF-8)."""
    write_bytes_atomic(path, text.encode())
