"""The Table 3 profiler on two tiny models, and TFLite MAC counting against Keras."""

import json

import pytest

from navseg_keras.export import convert
from navseg_keras.model.builders import build_enet, build_navseg
from navseg_keras.model.complexity import complexity
from navseg_keras.profile import main
from navseg_keras.timing import format_table, profile_models, tflite_params_and_macs


@pytest.fixture(scope="module")
def two_models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("profile")
    enet, navseg = build_enet((64, 128, 3)), build_navseg((64, 128, 3), width=64)
    (folder / "enet.tflite").write_bytes(convert(enet, "fp32"))
    (folder / "navseg.tflite").write_bytes(convert(navseg, "fp32"))
    navseg.save(folder / "navseg.keras")
    return folder, enet, navseg


def test_tflite_macs_equal_the_keras_count(two_models, tmp_path):
    folder, enet, navseg = two_models
    for name, model in (("enet", enet), ("navseg", navseg)):
        # As Keras traces it (TRANSPOSE_CONV), the graph does exactly the model's MACs ...
        plain = tmp_path / f"{name}_transpose.tflite"
        plain.write_bytes(convert(model, "fp32", subpixel=False))
        assert tflite_params_and_macs(plain)[1] == complexity(model).macs, name
        # ... and the sub-pixel form also multiplies the zero taps of its 3x3 stride-2 convs
        # (4 phases of 2x2 = 16 taps for 9).
        params, macs = tflite_params_and_macs(folder / f"{name}.tflite")
        assert complexity(model).macs < macs < 1.05 * complexity(model).macs, name
        # Stored values: BN folds into the convolutions, each of which then carries a bias.
        assert complexity(model).trainable_params * 0.9 <= params <= complexity(model).total_params * 1.5, name


def test_profile_rows_and_ratios(two_models):
    folder, _, _ = two_models
    paths = [folder / "enet.tflite", folder / "navseg.tflite", folder / "navseg.keras"]
    rows = profile_models(paths, threads=(1,), runs=5, warmup=2, measure_memory=False)
    assert [r.kind for r in rows] == ["float32", "float32", "keras"]
    assert rows[0].latency_ratio == 1.0 and all(r.mean_ms > 0 and r.p99_ms >= r.p50_ms for r in rows)
    assert rows[1].macs < rows[0].macs
    assert "navseg.tflite" in format_table(rows)


def test_profile_cli_writes_json_and_chart(two_models, tmp_path):
    folder, _, _ = two_models
    assert main(["--models", str(folder / "enet.tflite"), str(folder / "navseg.tflite"), "--threads", "1",
                 "--runs", "3", "--warmup", "1", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "profile.json").read_text())
    assert len(rows) == 2 and rows[0]["peak_rss_mb"] > 10
    assert (tmp_path / "profile.png").stat().st_size > 1000
    assert main(["--models", str(tmp_path / "missing.tflite"), "--runs", "1"]) == 2
    corrupt = tmp_path / "corrupt.tflite"
    corrupt.write_bytes(b"not a model")
    assert main(["--models", str(corrupt), "--runs", "1", "--fp16"]) == 2


@pytest.mark.slow
def test_keras_rows_name_the_thread_count_tensorflow_runs_with(tmp_path):
    """TensorFlow fixes its threads once per process: a .keras row asked for 1 and then 2 threads
    says what TF really used, not what was asked."""
    from navseg_keras.tfkeras import tf

    path = tmp_path / "m.keras"
    build_navseg((32, 64, 3), width=64).save(path)
    rows = profile_models([str(path)], threads=(1, 2), runs=2, warmup=1, measure_memory=False)
    applied = tf.config.threading.get_intra_op_parallelism_threads()
    assert [r.threads for r in rows] == [applied, applied]


def test_the_benchmarks_random_peers_are_built_once_as_fp32_and_int8_files(tmp_path):
    """experiments/investigations/peers_latency.py's files: every peer's fp32 and int8 export, fp32 first, each a model LiteRT loads;
    a second call keeps the files already there instead of converting again."""
    from ai_edge_litert.interpreter import Interpreter

    from navseg_keras.timing import build_random_peers

    files = build_random_peers(tmp_path, (64, 128), names=("lraspp_mobilenetv3_small",))
    assert [f.name for f in files] == ["lraspp_mobilenetv3_small_fp32.tflite", "navseg64_shallow_skip_fp32.tflite",
                                       "lraspp_mobilenetv3_small_int8.tflite", "navseg64_shallow_skip_int8.tflite"]
    for path in files:
        interpreter = Interpreter(str(path))
        assert list(interpreter.get_input_details()[0]["shape"]) == [1, 64, 128, 3]
        assert (interpreter.get_input_details()[0]["dtype"].__name__ == "int8") == ("int8" in path.name)
    written = {f: f.stat().st_mtime_ns for f in files}
    build_random_peers(tmp_path, (64, 128), names=("lraspp_mobilenetv3_small",))
    assert {f: f.stat().st_mtime_ns for f in files} == written
