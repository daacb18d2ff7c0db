"""experiments/ship.py: the one step that writes saved_models/ ships a candidate only when its int8
file scores what its zoo entry states, says what it replaces, merges the entry into zoo.yaml and
renders the cards and the index from it; no other script writes there."""

import shutil
import subprocess
import sys

import yaml
from conftest import CAMVID, REPO, require

from navseg_keras.lite.zoo.catalog import check, load_zoo, model_dict

ZOO = REPO / "saved_models"


def _ship(*args):
    return subprocess.run([sys.executable, str(REPO / "experiments" / "ship.py"), *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def _target(tmp_path):
    """A copy of the zoo's data with navseg_pruned's files left out (what the ship puts there)."""
    target = tmp_path / "zoo"
    target.mkdir(parents=True)
    shutil.copy(ZOO / "zoo.yaml", target / "zoo.yaml")
    return target


def test_ship_checks_the_candidate_against_its_entry_and_says_what_it_replaces(tmp_path):
    require(CAMVID)
    candidates, target = tmp_path / "candidates", _target(tmp_path)
    candidates.mkdir()
    entry = model_dict(load_zoo(ZOO).model("navseg_pruned"))
    entry["title"] = "navseg pruned, shipped again"
    (candidates / "navseg_pruned.yaml").write_text(yaml.safe_dump(entry, sort_keys=False))
    for name in ("navseg_pruned.keras", "navseg_pruned_int8.tflite"):
        shutil.copy(ZOO / name, candidates / name)
    shutil.copy(ZOO / "navseg128_int8.tflite", target / "navseg_pruned_int8.tflite")  # what it replaces

    result = _ship("navseg_pruned", "--from", candidates, "--to", target)
    assert result.returncode == 0, result.stderr
    assert "navseg_pruned_int8.tflite: " in result.stdout and " -> " in result.stdout
    assert (target / "navseg_pruned_int8.tflite").read_bytes() == (ZOO / "navseg_pruned_int8.tflite").read_bytes()
    shipped = load_zoo(target)
    assert shipped.model("navseg_pruned").title == "navseg pruned, shipped again"
    assert [m.name for m in shipped.models] == [m.name for m in load_zoo(ZOO).models]  # the others kept, in order
    assert "navseg pruned, shipped again" in (target / "navseg_pruned.md").read_text()
    assert "[enet](enet.md)" in (target / "README.md").read_text()
    # the other models' files are not in this copy; every rendered file is
    assert not [p for p in check(shipped) if "is not what zoo.yaml renders" in p]

    # navseg-128's int8 is 0.0019 from navseg_pruned's ground IoU: its recall tells them apart
    shutil.copy(ZOO / "navseg128_int8.tflite", candidates / "navseg_pruned_int8.tflite")
    untouched = _target(tmp_path / "again")
    result = _ship("navseg_pruned", "--from", candidates, "--to", untouched)
    assert result.returncode != 0 and "refused, navseg_pruned_int8.tflite does not score what navseg_pruned.yaml " \
        "states" in result.stderr and "camvid:recall" in result.stderr
    assert [p.name for p in untouched.iterdir()] == ["zoo.yaml"]


def test_a_candidate_whose_entry_is_broken_is_refused_before_anything_is_scored(tmp_path):
    candidates, target = tmp_path / "candidates", _target(tmp_path)
    candidates.mkdir()
    entry = model_dict(load_zoo(ZOO).model("navseg_pruned"))
    entry["data"] = ["camvid", "kitti"]
    (candidates / "navseg_pruned.yaml").write_text(yaml.safe_dump(entry, sort_keys=False))
    result = _ship("navseg_pruned", "--from", candidates, "--to", target)
    assert result.returncode != 0 and "navseg_pruned: refused" in result.stderr and "'kitti'" in result.stderr
    result = _ship("enet", "--from", candidates, "--to", target)
    assert result.returncode != 0 and "enet.yaml is missing; stage the candidate" in result.stderr


def test_render_rewrites_nothing_when_the_zoo_and_its_files_agree():
    result = _ship("--render", "--dry-run")
    assert result.returncode == 0, result.stderr
    assert "0 files would change" in result.stdout


def test_no_experiment_script_writes_into_saved_models_or_docs_unless_told():
    """Candidates go to runs/zoo and reports to runs/docs/; only ship.py writes saved_models/ (and the
    docs it renders), and a script writes docs/ itself only with --publish (camvid.sh: PUBLISH=1)."""
    import re

    for script in (REPO / "experiments").glob("*.py"):
        if script.name == "ship.py":
            continue
        text = script.read_text()
        assert 'default=str(REPO / "saved_models")' not in text, script
        assert not re.search(r'"--(out|doc|plot|report)"[^)]*default=(str\(REPO / "docs"|"docs/)', text), \
            f"{script.name} writes docs/ by default"
        assert not re.search(r"(shutil\.copy\w*|write_text)\([^)]*saved_models", text), script
    for script in (REPO / "experiments").glob("*.sh"):
        text = script.read_text()
        assert not re.search(r"(--out|--doc|--report|>)\s*\"?docs/", text), f"{script.name} writes docs/ by default"
        assert not re.search(r"\b(cp|mv)\b[^\n]*saved_models", text), f"{script.name} copies into saved_models/"
