"""experiments/ship.py: the one step that writes saved_models/ ships a candidate only when its int8
file scores what its card states, says what it replaces, and keeps the other rows of the index."""

import shutil
import subprocess
import sys

from conftest import CAMVID, REPO, require

ZOO = REPO / "saved_models"


def _ship(*args):
    return subprocess.run([sys.executable, str(REPO / "experiments" / "ship.py"), *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def test_ship_checks_the_candidate_against_its_card_and_says_what_it_replaces(tmp_path):
    require(CAMVID)
    candidates, target = tmp_path / "candidates", tmp_path / "zoo"
    candidates.mkdir()
    target.mkdir()
    for name in ("navseg_pruned.md", "navseg_pruned.keras", "navseg_pruned_int8.tflite"):
        shutil.copy(ZOO / name, candidates / name)
    row = next(line for line in (ZOO / "README.md").read_text().splitlines() if "](navseg_pruned.md)" in line)
    (candidates / "README.md").write_text(f"# Candidate models\n\n| model | files | card |\n|---|---|---|\n{row}\n")
    other = "| something else | `other.keras` | [other.md](other.md) |"
    (target / "README.md").write_text(f"# Trained models\n\n| model | files | card |\n|---|---|---|\n{other}\n")
    shutil.copy(ZOO / "navseg128_int8.tflite", target / "navseg_pruned_int8.tflite")  # what it replaces

    result = _ship("navseg_pruned", "--from", candidates, "--to", target)
    assert result.returncode == 0, result.stderr
    assert "navseg_pruned_int8.tflite: " in result.stdout and " -> " in result.stdout
    assert (target / "navseg_pruned_int8.tflite").read_bytes() == (ZOO / "navseg_pruned_int8.tflite").read_bytes()
    index = (target / "README.md").read_text()
    assert other in index and row in index

    # navseg-128's int8 is 0.0019 from navseg_pruned's ground IoU: its recall tells them apart
    shutil.copy(ZOO / "navseg128_int8.tflite", candidates / "navseg_pruned_int8.tflite")
    untouched = tmp_path / "untouched"
    untouched.mkdir()
    result = _ship("navseg_pruned", "--from", candidates, "--to", untouched)
    assert result.returncode != 0 and "refused, navseg_pruned_int8.tflite does not score what navseg_pruned.md states" \
        in result.stderr and "camvid:recall" in result.stderr
    assert not list(untouched.iterdir())


def test_no_experiment_script_writes_into_saved_models_but_the_ship_step():
    for script in (REPO / "experiments").glob("*.py"):
        if script.name == "ship.py":
            continue
        text = script.read_text()
        assert 'default=str(REPO / "saved_models")' not in text, script  # candidates go to runs/zoo
