"""docs/guides/reliability.md is checked against the tests: every test it names exists, and every bad-input
test is named there."""

import ast
import re

from conftest import REPO

DOC = REPO / "docs" / "guides" / "reliability.md"


def _defined(path):
    """The module's functions and classes, and the names it assigns (the fuzz tests are made by a helper)."""
    tree = ast.parse(path.read_text())
    names = {node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}
    for node in tree.body:
        if isinstance(node, ast.Assign):
            for target in node.targets:
                names |= {t.id for t in ast.walk(target) if isinstance(t, ast.Name)}
    return names


def test_every_test_named_in_the_reliability_table_exists():
    references = re.findall(r"`((?:tests|navseg_keras)/[\w/]+\.py)::(\w+)`", DOC.read_text())
    assert len(references) > 30
    missing = [f"{path}::{name}" for path, name in references if name not in _defined(REPO / path)]
    assert not missing, missing


def test_every_bad_input_test_is_in_the_table():
    text = DOC.read_text()
    unnamed = sorted(f"{path}::{name}" for path in ("tests/reliability/test_bad_input.py",
                                                    "tests/reliability/test_checks_before_work.py",
                                                    "tests/reliability/test_edges.py",
                                                    "tests/lite/test_lost_sources.py")
                     for name in _defined(REPO / path) if name.startswith("test_") and f"{path}::{name}" not in text)
    assert not unnamed, unnamed
