"""Every module and name the docs, notebooks and scripts mention by its dotted path exists: a module
moved or renamed leaves no reader with an import that fails."""

import importlib
import re
import subprocess

from conftest import REPO

# Placeholders and the configs data package (configs/ installed under that name by the wheel)
NOT_NAMES = {"navseg_keras.COMMAND", "navseg_keras.X", "navseg_keras.configs"}


def _resolves(dotted):
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attribute in parts[cut:]:
            if not hasattr(obj, attribute):
                return False
            obj = getattr(obj, attribute)
        return True
    return False


def test_every_dotted_name_of_the_package_in_docs_notebooks_and_code_exists():
    files = subprocess.run(["git", "ls-files", "*.md", "*.ipynb", "*.py", "*.sh", "*.yaml"], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split()
    missing = set()
    for name in files:
        text = (REPO / name).read_text().replace("\\n", "\n")
        for match in re.finditer(r"from (navseg_keras[\w.]*) import ([\w, ]+)", text):
            missing |= {(name, f"{match[1]}.{n.split(' as ')[0].strip()}") for n in match[2].split(",")
                        if n.strip() and not _resolves(f"{match[1]}.{n.split(' as ')[0].strip()}")}
        for match in re.finditer(r"(?<![\w./])(navseg_keras(?:\.\w+)+)", text):
            if match[1] not in NOT_NAMES and not match[1].startswith(tuple(f"{n}." for n in NOT_NAMES)) \
                    and not _resolves(match[1]):
                missing.add((name, match[1]))
    assert not missing, sorted(missing)
