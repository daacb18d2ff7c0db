"""Results keyed by content (navseg_keras.lite.core.provenance): a cached result is reused only while its
input files and settings are the ones it was made from."""

from navseg_keras.lite.core.provenance import content_key, load_current, main, save_keyed


def test_a_result_is_current_only_for_the_same_file_contents_and_settings(tmp_path):
    model = tmp_path / "parent.keras"
    model.write_bytes(b"weights one")
    key = content_key([model], seed=0)
    save_keyed(tmp_path / "result.json", key, {"ground_iou": 0.9})
    assert load_current(tmp_path / "result.json", content_key([model], seed=0)) == {"ground_iou": 0.9}
    assert load_current(tmp_path / "result.json", content_key([model], seed=1)) is None
    model.write_bytes(b"weights two")  # the same name, another model
    assert load_current(tmp_path / "result.json", content_key([model], seed=0)) is None
    assert load_current(tmp_path / "missing.json", key) is None


def test_the_shell_check_redoes_a_step_whose_input_changed(tmp_path, capsys):
    source, output = tmp_path / "in.tflite", tmp_path / "report.json"
    source.write_bytes(b"a")
    output.write_text("{}")
    assert main(["check", str(output), str(source)]) == 1  # never recorded
    assert main(["record", str(output), str(source)]) == 0
    assert main(["check", str(output), str(source)]) == 0
    source.write_bytes(b"b")
    assert main(["check", str(output), str(source)]) == 1
    assert "not made from these inputs" in capsys.readouterr().err
    output.unlink()
    source.write_bytes(b"a")
    assert main(["check", str(output), str(source)]) == 1  # the output itself gone
