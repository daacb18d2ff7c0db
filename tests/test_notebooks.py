"""Every notebook runs headless with small settings; a failing cell fails the test."""

from pathlib import Path

import nbformat
import pytest
from conftest import REPO, VIDEO

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))


def _overrides(name, tmp_path):
    lines = [f"RUN_DIR = {str(tmp_path / 'run')!r}", f"OUT = {str(tmp_path / 'out')!r}"]
    shipped = REPO / "saved_models"
    if name.startswith("02"):
        lines.append(f"MODEL = {str(shipped / 'navseg_pruned.keras')!r}")
        lines.append("INPUT_SIZE, EPOCHS, STEPS_PER_EPOCH, N_LABELLED = '128x64', 2, 2, 4")
    if name.startswith("04"):
        lines.append(f"MODEL = {str(shipped / 'navseg_pruned.keras')!r}")
        lines.append("CALIB_DATA, CALIB_N, VERIFY_N, RUNS = 'synthetic', 8, 8, 5")
    if name.startswith("03"):  # its defaults are the paper's size and a real schedule
        lines.append("INPUT_SIZE, EPOCHS, PRUNE_AT, N_TRAIN, N_VAL = '128x64', 3, 2, 24, 8")
    if name.startswith("05"):
        lines.append(f"VIDEO = {str(VIDEO)!r}")  # absent for users: the notebook makes a video
        lines.append("MAX_FRAMES = 20")
        lines.append(f"MODEL = {str(shipped / 'navseg_pruned_int8.tflite')!r}")
    return "\n".join(lines)


def test_notebooks_are_stored_without_outputs():
    assert len(NOTEBOOKS) == 5
    for path in NOTEBOOKS:
        book = nbformat.read(path, as_version=4)
        for cell in book.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, path.name
        assert any("parameters" in c.metadata.get("tags", []) for c in book.cells), path.name


# The training, pruning and export notebooks train and convert models: the slow set (CI runs it).
HEAVY = ("02", "03", "04")


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.stem[:2] in HEAVY else p
                                  for p in NOTEBOOKS], ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path):
    from nbclient import NotebookClient

    book = nbformat.read(path, as_version=4)
    index = next(i for i, c in enumerate(book.cells) if "parameters" in c.metadata.get("tags", []))
    book.cells.insert(index + 1, nbformat.v4.new_code_cell(_overrides(path.stem, tmp_path)))
    NotebookClient(book, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(Path(tmp_path))}}).execute()
