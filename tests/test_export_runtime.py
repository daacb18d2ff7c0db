"""TFLite export (builtin ops only), verification, the TensorFlow-free runtime, bad files."""

import subprocess
import sys

import numpy as np
import pytest
from ai_edge_litert.interpreter import Interpreter
from conftest import CAMVID, REPO, extra, random_navseg64, require

from navseg_keras.export import ExportError, builtin_op_problems, convert, export_model
from navseg_keras.export.rewrites import subpixel_transposed_convs
from navseg_keras.lite.runtime import RuntimeModelError, SegmentationRuntime
from navseg_keras.lite.runtime.delegation import delegation_report
from navseg_keras.model.builders import build_enet, build_navseg
from navseg_keras.model.layers import InitialBlock
from navseg_keras.model.layers.unpooling import MaxUnpooling2D
from navseg_keras.tfkeras import keras, tf

SIZE = (64, 128)


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    # Seeded: unseeded, its weights, and so its fp16 agreement, changed with whichever tests ran
    # before it in the same process.
    path = tmp_path_factory.mktemp("m") / "small.keras"
    random_navseg64(SIZE).save(path)
    return path


@pytest.mark.slow
def test_export_every_quantization_and_verify(small_model, tmp_path):
    report = export_model(small_model, tmp_path, ("fp32", "fp16", "dynamic", "int8"), calib_spec=
                          f"synthetic:{tmp_path / 'syn'}", calib_n=8, verify_n=6)
    files = report["files"]
    assert set(files) == {"fp32", "fp16", "dynamic", "int8"}
    assert files["fp32"]["pixel_agreement"] >= 0.9999
    # Random weights leave many pixels with nearly tied logits, which fp16 rounding flips: seeds
    # 0 to 4 of this fixture gave 0.9965 to 0.9990. The trained model's fp16 check is in
    # test_fp16.py (at least 0.998 with fp16 arithmetic).
    assert files["fp16"]["pixel_agreement"] >= 0.995
    # Weights shrink 4x; per-channel scales and tensor names are a fixed overhead on a tiny model.
    assert files["int8"]["size_kb"] < 0.75 * files["fp32"]["size_kb"]
    # XNNPACK takes every graph in one partition (unpooling without EQUAL, int8 io without
    # QUANTIZE; fp16 with a sharpness of 2**15, which half precision holds).
    for quant in ("fp32", "fp16", "dynamic", "int8"):
        xnn = files[quant]["xnnpack"]
        assert (xnn["not_delegated"], xnn["partitions"]) == (0, 1), (quant, xnn)
    # The fp16 file is also checked run with fp16 arithmetic, what it is made for.
    assert files["fp16"]["fp16_run"]["pixel_agreement"] >= 0.95
    assert (tmp_path / "export_report.md").exists() and (tmp_path / "export_report.json").exists()
    runtime = SegmentationRuntime(files["int8"]["path"])
    assert runtime.input_dtype == np.int8 and runtime.input_size == SIZE
    scale, zero_point = runtime.input["quantization"]
    assert zero_point == -128 and scale == pytest.approx(1 / 255, rel=1e-6)


@pytest.mark.parametrize("io_type", ["int8", pytest.param("uint8", marks=pytest.mark.slow),
                                     pytest.param("float", marks=pytest.mark.slow)])
def test_uint8_frames_feed_every_int8_io_type_alike(small_model, tmp_path, io_type):
    model = keras.saving.load_model(small_model)
    calib = np.random.default_rng(0).uniform(0.1, 0.9, (4, *SIZE, 3)).astype(np.float32)
    path = tmp_path / f"m_{io_type}.tflite"
    path.write_bytes(convert(model, "int8", calib, io_type=io_type))
    runtime = SegmentationRuntime(path)
    # The calibration never reaches 0 or 1; the export still quantizes the input over [0, 1].
    assert runtime._passthrough == {"int8": "xor", "uint8": "same", "float": None}[io_type]
    frame = np.random.default_rng(3).integers(0, 256, (1, *SIZE, 3), dtype=np.uint8)
    np.testing.assert_array_equal(runtime.logits(frame), runtime.logits(frame.astype(np.float32) / 255.0))


def test_int8_unpooling_keeps_one_position_per_window(tmp_path):
    # Delegated unpooling tests "is the max" as relu(1 - k * (max - x)) with k = 255 / (largest
    # gap): one int8 step below the max must already give 0, or several positions would share a
    # window's value.
    inputs = keras.Input((32, 64, 8))
    features = keras.layers.ReLU()(keras.layers.Conv2D(8, 3, padding="same")(inputs))
    pooled = keras.layers.MaxPooling2D(2)(features)
    model = keras.Model(inputs, MaxUnpooling2D()([pooled * 0.5 + 1.0, features]))
    images = np.random.default_rng(0).normal(size=(8, 32, 64, 8)).astype(np.float32)
    path = tmp_path / "unpool_int8.tflite"
    path.write_bytes(convert(model, "int8", images, io_type="float"))
    assert delegation_report(path)["not_delegated"] == 0
    interpreter = Interpreter(model_path=str(path))
    interpreter.allocate_tensors()
    got, expected = [], np.asarray(model(images[:4]))
    for image in images[:4]:
        interpreter.set_tensor(interpreter.get_input_details()[0]["index"], image[None])
        interpreter.invoke()
        got.append(interpreter.get_tensor(interpreter.get_output_details()[0]["index"]))
    got = np.concatenate(got)
    per_window = tf.nn.space_to_depth(got, 2).numpy().reshape(4, 16, 32, 4, 8)
    assert np.all(np.sum(per_window > 0.25, axis=3) == 1), "a window kept several positions"
    # Positions agree with the float model wherever its max is clear of the rest by one int8 step.
    assert np.mean((got > 0.25) == (expected > 0.25)) > 0.99


def test_skip_decoder_exports_fully_delegated_and_int8_keeps_its_masks(tmp_path):
    from navseg_keras.lite.core.synthetic import generate_scene

    model = random_navseg64(SIZE, decoder="skip")
    images = np.stack([generate_scene(i, *SIZE)[0] for i in range(8)]).astype(np.float32) / 255.0
    keras_mask = np.argmax(model(images, training=False), -1)
    for quant, bar in (("fp32", 0.9999), ("int8", 0.97)):
        path = tmp_path / f"skip_{quant}.tflite"
        path.write_bytes(convert(model, quant, images))
        report = delegation_report(path)
        assert (report["not_delegated"], report["partitions"]) == (0, 1), (quant, report)
        runtime = SegmentationRuntime(path)
        masks = np.stack([np.argmax(runtime.logits(image[None]), -1)[0] for image in images])
        assert np.mean(masks == keras_mask) >= bar, quant


def test_fp32_tflite_matches_keras_logits(small_model, tmp_path):
    model = keras.saving.load_model(small_model)
    path = tmp_path / "m.tflite"
    path.write_bytes(convert(model, "fp32"))
    image = np.random.default_rng(1).uniform(size=(1, *SIZE, 3)).astype(np.float32)
    runtime = SegmentationRuntime(path)
    np.testing.assert_allclose(runtime.logits(image), model(image, training=False), atol=1e-4)
    ops = [op["op_name"] for op in runtime.interpreter._get_ops_details() if op["op_name"] != "DELEGATE"]
    assert "TILE" not in ops and "BATCH_NORMALIZATION" not in ops  # BN folded, no UpSampling2D
    assert "TRANSPOSE_CONV" not in ops and ops[-2:] == ["CONV_2D", "DEPTH_TO_SPACE"]  # sub-pixel form


@pytest.mark.parametrize("kernel,stride,padding", [(2, 2, "valid"), (3, 2, "same"), (2, 2, "same"),
                                                    (5, 3, "same"), (4, 2, "same")])
def test_subpixel_rewrite_equals_the_transposed_conv(kernel, stride, padding):
    inputs = keras.Input((5, 7, 6))
    layer = keras.layers.Conv2DTranspose(4, kernel, strides=stride, padding=padding, name="up")
    model = keras.Model(inputs, layer(inputs))
    rng = np.random.default_rng(kernel * 10 + stride)
    layer.kernel.assign(rng.normal(size=layer.kernel.shape))
    layer.bias.assign(rng.normal(size=layer.bias.shape))
    x = rng.normal(size=(2, 5, 7, 6)).astype(np.float32)
    expected = np.asarray(model(x))
    with subpixel_transposed_convs(model) as rewritten:
        got = np.asarray(model(x))
    assert rewritten == 1
    np.testing.assert_allclose(got, expected, atol=1e-5)
    np.testing.assert_allclose(model(x), expected, atol=0)  # restored afterwards


def test_int8_initial_block_keeps_the_pooled_image_resolution(tmp_path):
    # The pooled RGB channels span [0, 1] while the conv channels span far more; normalized after
    # an int8 concat, the image got the conv's scale (a few levels) and int8 CamVid models lost
    # up to 8 points of ground IoU. Normalized per branch, its error stays near one output step.
    inputs = keras.Input((32, 64, 3))
    model = keras.Model(inputs, InitialBlock(16, name="initial")(inputs))
    initial = model.get_layer("initial")
    initial.conv.kernel.assign(np.random.default_rng(0).normal(0, 3.0, initial.conv.kernel.shape))
    initial.bn.moving_mean.assign(np.r_[np.zeros(13), np.full(3, 0.45)].astype(np.float32))
    initial.bn.moving_variance.assign(np.r_[np.full(13, 25.0), np.full(3, 0.04)].astype(np.float32))
    images = np.random.default_rng(1).uniform(size=(16, 32, 64, 3)).astype(np.float32)
    path = tmp_path / "initial_int8.tflite"
    path.write_bytes(convert(model, "int8", images, io_type="float"))
    interpreter = Interpreter(model_path=str(path))
    interpreter.allocate_tensors()
    expected = np.asarray(model(images[:4], training=False))
    got = []
    for image in images[:4]:
        interpreter.set_tensor(interpreter.get_input_details()[0]["index"], image[None])
        interpreter.invoke()
        got.append(interpreter.get_tensor(interpreter.get_output_details()[0]["index"]))
    got = np.concatenate(got)
    pooled_error = np.sqrt(np.mean((got - expected)[..., 13:] ** 2)) / expected[..., 13:].std()
    assert pooled_error < 0.05, f"pooled channels lost resolution: relative RMS error {pooled_error:.3f}"


def test_enet_exports_with_builtins_only(tmp_path):
    data = convert(build_enet((*SIZE, 3)), "fp32")
    assert builtin_op_problems(data) == []


def test_non_builtin_op_is_refused_by_name():
    class ArgmaxPool(keras.layers.Layer):
        def call(self, x):
            pooled, argmax = tf.nn.max_pool_with_argmax(x, 2, 2, "VALID")
            return pooled + tf.cast(argmax, x.dtype) * 0.0

    inputs = keras.Input((8, 8, 3))
    model = keras.Model(inputs, ArgmaxPool()(inputs))
    with pytest.raises(ExportError, match="MaxPoolWithArgmax"):
        convert(model, "fp32")


def test_export_config_takes_the_run_folder_data_and_counts_from_the_recipe(small_model, tmp_path):
    """navseg export --config RECIPE: the model and output folder from its train.run_dir, int8 calibrated
    on its data.dataset, the counts from its export: section; a flag given wins."""
    import json
    import shutil

    from navseg_keras.export.__main__ import main

    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(small_model, run / "best.keras")
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(f"data:\n  dataset: synthetic:{tmp_path / 'syn'}\ntrain:\n  run_dir: {run}\n"
                      "export:\n  quant: int8\n  calib_n: 6\n  verify_n: 4\n")
    assert main(["--config", str(recipe), "--set", "export.verify_n=5"]) == 0
    report = json.loads((run / "tflite" / "export_report.json").read_text())
    assert set(report["files"]) == {"int8"} and report["calibration"]["images"] == 6
    assert report["calibration"]["data"] == [f"synthetic:{tmp_path / 'syn'}"]
    assert report["verification"]["images"] == 5  # --set over the recipe
    assert main(["--config", str(recipe), "--quant", "fp32", "--out", str(tmp_path / "other")]) == 0
    assert (tmp_path / "other" / "best_fp32.tflite").is_file() and not (tmp_path / "other" / "best_int8.tflite").exists()


def test_int8_needs_calibration_images():
    with pytest.raises(ExportError, match="calibration"):
        convert(build_navseg((*SIZE, 3), width=64), "int8")


def test_runtime_predicts_at_frame_size(small_model, tmp_path):
    path = tmp_path / "m.tflite"
    path.write_bytes(convert(keras.saving.load_model(small_model), "fp32"))
    frame = np.random.default_rng(2).integers(0, 255, (90, 160, 3), dtype=np.uint8)
    result = SegmentationRuntime(path).predict(frame)
    assert result.mask.shape == (90, 160) and result.mask.dtype == np.uint8
    assert np.all((0 <= result.ground_probability) & (result.ground_probability <= 1))


def test_runtime_rejects_corrupt_and_wrong_shape_files(tmp_path):
    bad = tmp_path / "bad.tflite"
    bad.write_bytes(b"not a model at all")
    with pytest.raises(RuntimeModelError, match="not a TFLite model"):
        SegmentationRuntime(bad)
    with pytest.raises(RuntimeModelError, match="not found"):
        SegmentationRuntime(tmp_path / "missing.tflite")
    inputs = keras.Input((8, 8, 3))
    classifier = keras.Model(inputs, keras.layers.Dense(4)(keras.layers.Flatten()(inputs)))
    path = tmp_path / "classifier.tflite"
    path.write_bytes(convert(classifier, "fp32"))
    with pytest.raises(RuntimeModelError, match="output shape"):
        SegmentationRuntime(path)
    truncated = tmp_path / "truncated.tflite"
    truncated.write_bytes(path.read_bytes()[:200])
    with pytest.raises(RuntimeModelError, match="truncated"):
        SegmentationRuntime(truncated)


def test_delegation_report_counts_nodes(small_model, tmp_path):
    path = tmp_path / "m.tflite"
    path.write_bytes(convert(keras.saving.load_model(small_model), "fp32"))
    report = delegation_report(path)
    assert report["nodes"] > 50 and report["delegated"] + report["not_delegated"] == report["nodes"]
    assert report["partitions"] >= 1


def test_runtime_imports_without_tensorflow():
    code = ("import sys, navseg_keras.lite.runtime, navseg_keras.lite.masks.overlay; "
            "bad = [m for m in ('tensorflow', 'keras') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
def test_onnx_export_matches_keras(small_model, tmp_path):
    extra("tf2onnx", "pip install 'navseg-keras[dev]'")
    report = export_model(small_model, tmp_path, (), calib_spec=f"synthetic:{tmp_path / 'syn'}", verify_n=4,
                          formats=("onnx",))
    assert report["onnx"]["pixel_agreement"] >= 0.9999
    assert (tmp_path / "small.onnx").exists() and report["files"] == {}


def test_one_predictor_interface_for_keras_and_tflite(small_model, tmp_path):
    """The .keras and the fp32 .tflite file of one model, opened by load_predictor, give the same
    masks through the same preprocessing, at a frame size other than the model's."""
    from navseg_keras.lite.core.synthetic import generate_scene
    from navseg_keras.lite.runtime.predictor import Predictor
    from navseg_keras.model_files import load_predictor

    path = tmp_path / "m.tflite"
    path.write_bytes(convert(keras.saving.load_model(small_model), "fp32"))
    keras_predictor, tflite_predictor = load_predictor(small_model), load_predictor(path)
    assert isinstance(keras_predictor, Predictor) and keras_predictor.kind == "keras"
    for seed in range(3):
        frame, _ = generate_scene(seed, 90, 150)
        a, b = keras_predictor.predict(frame), tflite_predictor.predict(frame)
        assert a.mask.shape == (90, 150)
        assert np.abs(a.ground_probability - b.ground_probability).max() < 1e-3


@pytest.mark.slow
def test_openvino_int8_by_nncf_is_verified_and_profiled(small_model, tmp_path):
    extra("nncf", "NNCF quantizes for OpenVINO: pip install nncf")
    from navseg_keras.timing import profile_models

    report = export_model(small_model, tmp_path, ("fp32",), calib_spec=f"synthetic:{tmp_path / 'syn'}",
                          calib_n=8, verify_n=6, formats=("tflite", "openvino"))
    entry = report["openvino_int8"]
    assert entry["path"].endswith("small_openvino_int8.xml") and entry["images"] == 6
    import openvino

    ops = [op.get_type_name() for op in openvino.Core().read_model(entry["path"]).get_ordered_ops()]
    assert ops.count("FakeQuantize") > 20, "NNCF left the graph in float"
    # Random weights leave many nearly tied logits for int8 rounding to flip (the TFLite int8 file of
    # this model agrees on 0.895, NNCF's on 0.738): no agreement bound here tells NNCF's int8 from
    # chance, so the agreement is checked on the trained model (the test below: >= 0.99).
    assert "int8 by NNCF, OpenVINO IR" in (tmp_path / "export_report.md").read_text()
    fp32, ir = profile_models([report["files"]["fp32"]["path"], entry["path"]], threads=(1,), runs=2, warmup=1,
                              measure_memory=False)
    assert ir.kind == "OpenVINO IR" and (ir.macs, ir.params) == (fp32.macs, fp32.params)


def test_openvino_export_needs_calibration_frames(small_model, tmp_path):
    with pytest.raises(ExportError, match="--format openvino quantizes with NNCF and needs --calib-data"):
        export_model(small_model, tmp_path, (), formats=("openvino",))


@pytest.mark.slow
def test_openvino_int8_of_the_shipped_model_keeps_its_masks(tmp_path):
    """NNCF's int8 of the trained model, calibrated on CamVid train, agrees with Keras on CamVid val."""
    extra("nncf", "NNCF quantizes for OpenVINO: pip install nncf")
    camvid = f"camvid:{require(CAMVID)}"
    report = export_model(REPO / "saved_models" / "navseg_pruned.keras", tmp_path, (), calib_spec=camvid,
                          calib_n=24, verify_spec=camvid, verify_n=8, formats=("openvino",))
    assert report["openvino_int8"]["pixel_agreement"] >= 0.99, report["openvino_int8"]


def test_twinlitenet_plus_exports_fp32_whole_to_xnnpack_and_int8_with_its_image_pyramid(tmp_path):
    """The peer's fp32 file is one XNNPACK partition; its int8 file converts (an AVERAGE_POOL_2D
    pyramid made the int8 quantizer fail on conflicting scales) and keeps the fp32 masks."""
    from navseg_keras.model.peers import build_twinlitenet_plus

    model = build_twinlitenet_plus((64, 128, 3), size="nano")
    calib = np.random.default_rng(0).uniform(size=(8, 64, 128, 3)).astype(np.float32)
    fp32, int8 = tmp_path / "fp32.tflite", tmp_path / "int8.tflite"
    fp32.write_bytes(convert(model, "fp32"))
    int8.write_bytes(convert(model, "int8", calib))
    report = delegation_report(fp32)
    assert (report["not_delegated"], report["partitions"]) == (0, 1), report
    # XNNPACK has no int8 PReLU, BATCH_MATMUL or SOFTMAX: those stay on LiteRT's kernels.
    assert {"PRELU", "BATCH_MATMUL", "SOFTMAX"} <= set(delegation_report(int8)["not_delegated_ops"])
    keras_logits = np.asarray(model(calib[:2], training=False))
    tflite_logits = SegmentationRuntime(fp32).logits(calib[:1])
    np.testing.assert_allclose(tflite_logits[0], keras_logits[0], atol=1e-3)
    # the int8 file's masks against Keras's on frames it was not calibrated on: 0.993 measured, where a
    # mask of one class would agree on 0.68 (the ground share is 0.32) and chance on about 0.57
    frames = np.random.default_rng(1).uniform(size=(4, 64, 128, 3)).astype(np.float32)
    keras_masks = np.asarray(model(frames, training=False)).argmax(-1)
    int8_runtime = SegmentationRuntime(int8)
    int8_masks = np.stack([int8_runtime.logits(frame[None])[0].argmax(-1) for frame in frames])
    assert 0.2 < keras_masks.mean() < 0.8, "the random model's masks must hold both classes for this check"
    assert np.mean(int8_masks == keras_masks) >= 0.97
