"""The README's figures outside the zoo table (tests/test_ship.py renders that one) are what their
commands print: the model sizes are ``navseg_keras.summary``'s output, and the quickstart's floor is
the one CI holds the quickstart to."""

import contextlib
import importlib.util
import io
import re

from conftest import REPO

README = (REPO / "README.md").read_text()


def _block_after(heading):
    """The first fenced block under ``## heading``."""
    section = README.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    return section.split("```\n", 2)[1]


def test_the_readmes_model_sizes_are_what_the_summary_command_prints():
    from navseg_keras.summary import main

    command = re.search(r"`python -m navseg_keras\.summary ([^`]*)` prints", README)
    assert command, "README.md's 'Model sizes' section no longer names the command that prints its table"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        main(command.group(1).split())
    assert printed.getvalue() == _block_after("Model sizes")


def test_the_readmes_quickstart_floor_is_the_one_ci_checks():
    spec = importlib.util.spec_from_file_location("check_quickstart", REPO / ".ci" / "check_quickstart.py")
    source = spec.loader.get_source("check_quickstart")
    floor = re.search(r"^FLOOR = ([0-9.]+)$", source, re.M).group(1)
    stated = re.search(r"CI runs it and fails below ([0-9.]+)", " ".join(README.split()))
    assert stated, "README.md's quick start no longer states the floor CI holds the quickstart to"
    assert stated.group(1).rstrip(",") == floor
