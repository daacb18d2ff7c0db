"""saved_models/zoo.yaml is the zoo: every card, saved_models/README.md and the README's model table are
what it renders, every file it lists is there and nothing else is; a broken entry is one line naming
the field. TensorFlow-free."""

import copy

import pytest
import yaml
from conftest import REPO

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.zoo import catalog as Z
from navseg_keras.lite.zoo import report as zoo_report
from navseg_keras.lite.zoo.report import repo_problems

ZOO_DIR = REPO / "saved_models"
RAW = yaml.safe_load((ZOO_DIR / "zoo.yaml").read_text())


def test_the_files_on_disk_are_what_the_zoo_renders():
    zoo = Z.load_zoo(ZOO_DIR)
    assert len(zoo.models) == 15
    assert Z.check(zoo, REPO) == []
    assert repo_problems(zoo, REPO) == []  # the README's table and docs/reports/generalization.md


def test_a_card_edited_by_hand_a_missing_file_and_a_stray_file_are_each_named(tmp_path):
    folder = tmp_path / "saved_models"
    folder.mkdir()
    (folder / "zoo.yaml").write_text((ZOO_DIR / "zoo.yaml").read_text())
    zoo = Z.load_zoo(folder)
    for name, text in Z.rendered(zoo).items():
        (folder / name).write_text(text)
    for model in zoo.models:
        for file in model.files:
            (folder / file).write_bytes(b"")
    assert Z.check(zoo) == []
    card = folder / "navseg_general.md"
    card.write_text(card.read_text().replace("0.9355", "0.9455"))  # a score typed over the card
    (folder / "enet_int8.tflite").unlink()
    (folder / "old_model.keras").write_bytes(b"")
    problems = Z.check(zoo)
    assert f"{card} is not what zoo.yaml renders (experiments/ship.py --render rewrites it)" in problems
    assert "enet: enet_int8.tflite is missing" in problems
    assert "old_model.keras is not in zoo.yaml" in " ".join(problems)
    assert len(problems) == 3


def test_every_card_states_its_data_licence_and_the_command_behind_its_scores():
    zoo = Z.load_zoo(ZOO_DIR)
    for model in zoo.models:
        card = Z.render_card(zoo, model)
        assert model.purpose in Z.PURPOSES
        assert "## Data and licence" in card and "docs/guides/licences.md" in card
        # CamVid's research-use terms reach every model that learned from it, through a start model too
        assert ("For research use only" in card) == ("camvid" in model.data), model.name
        assert f"navseg evaluate --model saved_models/{model.int8_file()}" in card
        assert (REPO / model.config).is_file(), model.config
    assert "camvid" in zoo.model("navseg_general_without_lums").data  # it started from the CamVid navseg_pruned
    assert zoo.model("navseg_general_without_camvid").data == ["lums_campus", "dhcn_indoor"]


def test_the_readme_table_is_replaced_between_its_markers_only():
    zoo = Z.load_zoo(ZOO_DIR)
    table = zoo_report.render_table(zoo)
    text = f"before\n{table.replace('0.9355', '0.1')}\nafter\n"
    assert zoo_report.replace_table(text, table) == f"before\n{table}\nafter\n"
    with pytest.raises(UserError, match="no zoo table markers"):
        zoo_report.replace_table("no table here", table)


@pytest.mark.parametrize("damage, message", [
    (lambda z: z["models"][0].pop("config"), r"models\[0\]: missing config"),
    (lambda z: z["models"][0].update(purpose="best"), "purpose 'best'; expected one of recommended"),
    (lambda z: z["models"][0].update(colour="red"), "unknown key 'colour'"),
    (lambda z: z["models"][0]["data"].append("kitti"), "dataset 'kitti' is not under datasets:"),
    (lambda z: z["models"][0]["scores"]["int8"]["camvid"].update(ground_iou=1.5),
     r"scores.int8.camvid.ground_iou must be a number in \[0, 1\], got 1.5"),
    (lambda z: z["models"][0].update(files=["x.keras"]), "no \\*_int8.tflite among its files"),
    (lambda z: z["models"].append(copy.deepcopy(z["models"][0])), "a model is listed twice: \\['navseg_general'\\]"),
    (lambda z: z.pop("datasets"), "expected a mapping with datasets:"),
])
def test_a_broken_entry_is_one_line_naming_the_field(damage, message):
    raw = copy.deepcopy(RAW)
    damage(raw)
    with pytest.raises(UserError, match=message):
        Z.parse_zoo(raw, "saved_models/zoo.yaml")


def test_navseg_zoo_lists_by_purpose_and_its_check_fails_on_a_stray_file(tmp_path, capsys):
    from navseg_keras.lite.zoo.command import main

    assert main(["--zoo", str(ZOO_DIR), "--purpose", "measurement"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4 and all("measurement" in line and "int8 ground IoU" in line for line in lines)
    assert "[CC BY 4.0]" in next(line for line in lines if line.startswith("navseg_general_without_camvid"))
    folder = tmp_path / "saved_models"
    folder.mkdir()
    (folder / "zoo.yaml").write_text((ZOO_DIR / "zoo.yaml").read_text())
    assert main(["--zoo", str(folder), "--check"]) == 1
    assert "enet: enet.keras is missing" in capsys.readouterr().out
    assert main(["--zoo", str(tmp_path / "nowhere")]) == 2
    assert "the zoo" in capsys.readouterr().err
