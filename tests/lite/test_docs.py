"""The docs' links and the paths they name exist: a moved or renamed page breaks a test, not a reader."""

import re

import pytest
from conftest import REPO

PAGES = sorted([REPO / "README.md", *(REPO / "docs").rglob("*.md"), *(REPO / "saved_models").glob("*.md")])
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
DOC_PATH = re.compile(r"(?<![\w/.])(docs/[\w/.-]+\.(?:md|png))")

pytestmark = pytest.mark.lite


def test_every_relative_link_resolves():
    broken = [f"{page.relative_to(REPO)}: {target}" for page in PAGES for target in LINK.findall(page.read_text())
              if not target.startswith(("http://", "https://", "mailto:")) and not (page.parent / target).exists()]
    assert not broken, broken


def test_every_docs_path_named_in_code_and_pages_exists():
    sources = PAGES + sorted(p for folder in ("navseg_keras", "experiments", "bench", "tests", "configs")
                             for p in (REPO / folder).rglob("*") if p.suffix in (".py", ".sh", ".yaml"))
    missing = sorted({f"{path.relative_to(REPO)}: {name}" for path in sources
                      for name in DOC_PATH.findall(path.read_text()) if not (REPO / name).exists()})
    assert not missing, missing


def test_guides_and_reports_are_apart_and_indexed():
    index = (REPO / "docs" / "README.md").read_text()
    loose = sorted(p.name for p in (REPO / "docs").glob("*.md") if p.name != "README.md")
    assert not loose, f"pages outside docs/guides and docs/reports: {loose}"
    unlisted = sorted(str(p.relative_to(REPO / "docs")) for p in (REPO / "docs").rglob("*.md")
                      if p.parent.name in ("guides", "reports") and f"]({p.relative_to(REPO / 'docs')})" not in index)
    assert not unlisted, f"pages docs/README.md does not list: {unlisted}"
