"""The Table 1 network, the ENet baseline, their counts and their serialization."""

import numpy as np
import pytest
from conftest import REPO

from navseg_keras.lite.runtime import SegmentationRuntime
from navseg_keras.model.builders import build_enet, build_navseg
from navseg_keras.model.complexity import complexity
from navseg_keras.tfkeras import keras

# (layer name, output shape) for every row of the paper's Table 1 at 512x256 (H x W x C here).
TABLE1 = [
    ("initial", (128, 256, 16)),
    ("stage2_block00", (64, 128, 64)),
    *[(f"stage2_block{i:02d}", (64, 128, 64)) for i in range(1, 5)],
    ("stage3_block00", (32, 64, 128)),
    *[(f"stage3_block{i:02d}", (32, 64, 128)) for i in range(1, 18)],
    ("stage4_block00", (64, 128, 64)),
    ("stage4_block01", (64, 128, 64)),
    ("stage4_block02", (64, 128, 64)),
    ("stage5_block00", (128, 256, 16)),
    ("stage5_block01", (128, 256, 16)),
    ("fullconv", (256, 512, 2)),
]


@pytest.fixture(scope="module")
def navseg128():
    return build_navseg((256, 512, 3), width=128)


def test_table1_output_shapes(navseg128):
    for name, shape in TABLE1:
        assert tuple(navseg128.get_layer(name).output.shape[1:]) == shape, name
    out = navseg128(np.zeros((1, 256, 512, 3), np.float32), training=False)
    assert out.shape == (1, 256, 512, 2)


def test_table1_has_the_paper_block_counts(navseg128):
    names = [layer.name for layer in navseg128.layers]
    assert sum(n.startswith("stage2_block") for n in names) == 5
    assert sum(n.startswith("stage3_block") for n in names) == 18


def test_parameter_counts():
    # Exact counts of this implementation; docs/guides/architecture.md explains the gap to 227,393.
    assert complexity(build_navseg(width=128)).total_params == 198_341
    assert complexity(build_navseg(width=64)).total_params == 75_173
    enet = complexity(build_enet())
    assert abs(enet.total_params - 371_116) / 371_116 < 0.01
    assert enet.trainable_params == pytest.approx(363_000, rel=0.01)


def test_enet_macs_match_the_reference_figure():
    # ENet's 3.83 GFLOPs quoted at 1024x512 are multiply-adds: about 0.95 G at 512x256.
    assert complexity(build_enet((256, 512, 3))).macs == pytest.approx(0.95e9, rel=0.02)


def test_width64_is_cheaper_than_enet():
    navseg64, enet = complexity(build_navseg(width=64)), complexity(build_enet())
    assert navseg64.macs < 0.35 * enet.macs
    assert navseg64.total_params < 0.25 * enet.total_params


@pytest.mark.parametrize("shape", [(250, 512, 3), (256, 500, 3), (0, 512, 3)])
def test_input_size_must_divide_by_8(shape):
    with pytest.raises(ValueError, match="multiple of 8"):
        build_navseg(shape)
    with pytest.raises(ValueError, match="multiple of 8"):
        build_enet(shape)


def test_other_sizes_and_channels():
    model = build_navseg((352, 480, 4), width=96, num_classes=3)
    assert model.output_shape == (None, 352, 480, 3)


@pytest.mark.parametrize("builder", [build_navseg, build_enet])
def test_model_save_reload_safe_mode(builder, tmp_path):
    model = builder((64, 128, 3))
    x = np.random.default_rng(3).uniform(size=(2, 64, 128, 3)).astype(np.float32)
    expected = model(x, training=False)
    model.save(tmp_path / "m.keras")
    reloaded = keras.saving.load_model(tmp_path / "m.keras", safe_mode=True)
    np.testing.assert_array_equal(reloaded(x, training=False), expected)
    assert [w.path for w in reloaded.weights] == [w.path for w in model.weights]


def test_layer_names_are_predictable(navseg128):
    block = navseg128.get_layer("stage3_block05")
    assert block.dw.name == "stage3_block05_dw"
    assert [navseg128.get_layer(f"stage3_block{i:02d}").dilation_rate for i in range(1, 6)] == [1, 2, 4, 8, 1]


def test_skip_decoder_layout():
    model = build_navseg((256, 512, 3), width=64, decoder="skip")
    assert model.name == "navseg64_skip" and model.output_shape == (None, 256, 512, 2)
    assert complexity(model).total_params == 69_617
    assert complexity(build_navseg(width=128, decoder="skip")).total_params == 191_761
    names = [layer.name for layer in model.layers]
    assert "stage4_block02" in names and "stage5_block01" not in names  # no standard block at 16 channels
    assert type(model.get_layer("stage5_block00")).__name__ == "SkipUpsampleBlock"
    # The encoder is Table 1's, layer for layer.
    paper = build_navseg((256, 512, 3), width=64)
    encoder = [n for n in names if n.startswith(("initial", "stage2", "stage3"))]
    assert encoder == [n.name for n in paper.layers if n.name.startswith(("initial", "stage2", "stage3"))]


def test_shallow_encoder_moves_stage2_blocks_to_stage3():
    paper, shallow = (build_navseg((256, 512, 3), width=64, decoder="skip", encoder=e) for e in ("table1", "shallow"))
    assert shallow.name == "navseg64_shallow_skip" and shallow.output_shape == paper.output_shape
    stage = {m: [layer.name for layer in m.layers if layer.name.startswith(("stage2", "stage3"))] for m in (paper, shallow)}
    assert [n for n in stage[shallow] if n.startswith("stage2")] == ["stage2_block00"]
    assert len(stage[shallow]) == len(stage[paper])  # the same depth: 4 blocks from 1/4 to 1/8
    assert [shallow.get_layer(f"stage3_block{i}").dilation_rate for i in range(18, 22)] == [2, 4, 8, 1]  # the cycle runs on
    # At width 64 stage 2 and 3 blocks are alike, so the weights are too.
    assert complexity(shallow).total_params == complexity(paper).total_params
    with pytest.raises(ValueError, match="Expected encoder in"):
        build_navseg((64, 128, 3), encoder="deep")


def test_bad_builder_arguments():
    with pytest.raises(ValueError, match="decoder='unet'"):
        build_navseg(decoder="unet")
    with pytest.raises(ValueError, match="num_classes=1"):
        build_navseg(num_classes=1)
    with pytest.raises(ValueError, match="width=0"):
        build_navseg(width=0)
    with pytest.raises(ValueError, match="width=32"):
        build_navseg(width=32)


@pytest.mark.parametrize("name, params", [("enet", 371_558), ("navseg128", 198_341), ("navseg_pruned", 75_173),
                                          ("navseg_skip_pruned", 69_617), ("navseg_general", 75_173),
                                          ("lraspp_general", 208_380), ("navseg_v2_general", 127_428),
                                          ("lraspp_minimalistic_general", 108_348), ("fast_scnn_general", 1_150_962),
                                          ("enet_general", 371_558), ("navseg128_general", 198_341)])
def test_shipped_models_load_safely_and_match_their_int8_files(name, params):
    model = keras.saving.load_model(REPO / "saved_models" / f"{name}.keras", safe_mode=True, compile=False)
    assert complexity(model).total_params == params
    runtime = SegmentationRuntime(REPO / "saved_models" / f"{name}_int8.tflite")
    assert runtime.input_size == tuple(model.input_shape[1:3])
    # A scene, not noise: the int8 ranges were calibrated on real frames (noise agrees on 0.96 for
    # navseg_general, real val frames on 0.996 in its export report).
    from navseg_keras.lite.core.synthetic import generate_scene

    image = (generate_scene(5, *runtime.input_size)[0][None] / 255.0).astype(np.float32)
    agreement = np.mean(np.argmax(runtime.logits(image), -1) == np.argmax(model(image, training=False), -1))
    assert agreement >= 0.97, agreement


@pytest.mark.parametrize("name", ["fast_scnn", "lraspp_mobilenetv3_small", "lraspp_mobilenetv3_small_minimalistic",
                                  "twinlitenet_plus_nano", "navseg_v2"])
def test_peers_give_logits_at_the_input_size_and_refuse_odd_sizes(name):
    from navseg_keras.model.builders import MODEL_BUILDERS

    model = MODEL_BUILDERS[name]((64, 128, 3))
    assert model.output_shape == (None, 64, 128, 2)
    with pytest.raises(ValueError, match="multiples of"):
        MODEL_BUILDERS[name]((36, 128, 3))


def test_navseg_v2_puts_its_depth_at_one_sixteenth_and_takes_the_config_keys_it_reads():
    """Stage 4 (1/16) holds most blocks, stage 3 (1/8) feeds the head's low branch, nothing runs
    a block above 1/8; model.width sets stage 4, and a key v2 ignores is refused."""
    from navseg_keras.lite.recipe import ConfigError, load_config
    from navseg_keras.model.builders import build_from_config

    config = load_config(None, ["model.name=navseg_v2", "model.width=96", "data.input_size=128x64"])
    model = build_from_config(config.model, (64, 128))
    blocks = {}
    for layer in model.layers:
        if "_block" in layer.name:
            blocks.setdefault(layer.name.split("_block")[0], []).append(layer.output.shape)
    assert sorted(blocks) == ["stage3", "stage4"] and len(blocks["stage4"]) > 2 * len(blocks["stage3"])
    assert all(shape[1:] == (8, 16, 64) for shape in blocks["stage3"])
    assert all(shape[1:] == (4, 8, 96) for shape in blocks["stage4"])
    with pytest.raises(ConfigError, match="model.decoder=skip is not used by model.name=navseg_v2"):
        load_config(None, ["model.name=navseg_v2", "model.decoder=skip"])


def test_navseg_v2_saves_and_loads_in_safe_mode(tmp_path):
    """Its batch norms outside any block are navseg's FusedBatchNormalization: unregistered, the
    first trained navseg v2 saved but did not load."""
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.model.navseg_v2 import build_navseg_v2

    model = build_navseg_v2((64, 128, 3))
    model.save(tmp_path / "v2.keras")
    image = np.random.default_rng(0).uniform(size=(1, 64, 128, 3)).astype(np.float32)
    np.testing.assert_allclose(load_keras_model(tmp_path / "v2.keras")(image), model(image), atol=1e-5)


def test_minimalistic_lraspp_has_no_hard_swish_and_no_squeeze_excite():
    """The minimalistic backbone: ReLU throughout and no squeeze-excite gates, so its only
    multiply is the LR-ASPP head's pooled gate; the full backbone has both."""
    from navseg_keras.model.builders import MODEL_BUILDERS

    def multiplies_and_hard_swish(name):
        model = MODEL_BUILDERS[name]((64, 128, 3))
        multiplies = [layer.name for layer in model.layers if type(layer).__name__ == "Multiply"]
        hard_swish = [layer.name for layer in model.layers
                      if type(layer).__name__ == "Activation" and layer.get_config()["activation"] == "hard_silu"]
        return multiplies, hard_swish

    multiplies, hard_swish = multiplies_and_hard_swish("lraspp_mobilenetv3_small_minimalistic")
    assert multiplies == ["lraspp_scale"] and hard_swish == []
    multiplies, hard_swish = multiplies_and_hard_swish("lraspp_mobilenetv3_small")
    assert len(multiplies) > 1 and hard_swish


def test_lraspp_moving_statistics_keep_up_when_trained_from_scratch():
    """keras.applications' MobileNetV3 batch norms use momentum 0.999; from scratch that left the
    moving statistics at their initial values for thousands of steps, and the trained LR-ASPP gave
    a constant mask in inference (CamVid val ground IoU 0). After 40 training steps on inputs of
    mean 0.5, the stem's moving mean must be close to what the batches showed."""
    from navseg_keras.model.builders import MODEL_BUILDERS

    model = MODEL_BUILDERS["lraspp_mobilenetv3_small"]((64, 128, 3))
    stem = model.get_layer("conv_bn")  # the first batch norm, after the 3x3 stem conv
    images = np.random.default_rng(0).uniform(size=(4, 64, 128, 3)).astype(np.float32)
    batch_mean = np.mean(np.asarray(model.get_layer("conv")(images)), axis=(0, 1, 2))
    for _ in range(40):
        model(images, training=True)
    moving = np.asarray(stem.moving_mean)
    assert np.allclose(moving, batch_mean, atol=0.05 * np.abs(batch_mean).max() + 1e-3), (moving, batch_mean)


def test_twinlitenet_plus_sizes_match_the_published_counts_and_save(tmp_path):
    """Nano and Small at the authors' 0.03 M and 0.12 M parameters (their count holds a second,
    lane-line head of the same decoder; one head here), and the model saves and reloads."""
    from navseg_keras.model.peers import build_twinlitenet_plus

    assert 30_000 < build_twinlitenet_plus((256, 512, 3), size="nano").count_params() < 35_000
    small = build_twinlitenet_plus((176, 240, 3), size="small")  # 30x22 at 1/8: 2x2 attention bins
    assert 115_000 < small.count_params() < 125_000
    with pytest.raises(ValueError, match="TwinLiteNet\\+ size 'huge': use one of nano, small"):
        build_twinlitenet_plus(size="huge")
    from navseg_keras.model.io import load_keras_model

    nano = build_twinlitenet_plus((64, 128, 3), size="nano")
    path = tmp_path / "nano.keras"
    nano.save(path)
    image = np.random.default_rng(0).uniform(size=(1, 64, 128, 3)).astype(np.float32)
    np.testing.assert_allclose(load_keras_model(path, compile=False)(image), nano(image), atol=1e-5)


@pytest.mark.slow
def test_every_registered_model_loads_in_a_fresh_process(tmp_path):
    """load_keras_model registers every custom class itself: the export and evaluate commands run
    in processes that never built the model (TwinLiteNet+'s MatMul was unknown there once)."""
    import subprocess
    import sys

    from navseg_keras.model.builders import MODEL_BUILDERS

    for name, builder in MODEL_BUILDERS.items():
        builder((64, 128, 3)).save(tmp_path / f"{name}.keras")
    script = ("import sys; from navseg_keras.model.io import load_keras_model\n"
              "for path in sys.argv[1:]: load_keras_model(path)")
    done = subprocess.run([sys.executable, "-c", script, *sorted(map(str, tmp_path.glob("*.keras")))],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.slow
def test_model_cards_load_instruction_works_in_a_fresh_process():
    """Each shipped card's "load with `...(path)`" is run as written, in a process that imported
    nothing else: `keras.saving.load_model` after `import navseg_keras` failed there once (the
    package's names load lazily, so the custom layers were never registered). The cards that name one
    call share a process (its first load is the fresh one; fifteen processes cost CI a minute)."""
    import re
    import subprocess
    import sys

    by_call = {}
    for card in sorted((REPO / "saved_models").glob("*.md")):
        if card.name == "README.md":
            continue
        call = re.search(r"load with `([\w.]+)\(path\)`", card.read_text())
        assert call, f"{card.name} names no load call"
        by_call.setdefault(call.group(1), []).append(card)
    for call, cards in by_call.items():
        module, function = call.rsplit(".", 1)
        script = (f"import {module}, sys\n"
                  f"for path in sys.argv[1:]: print(path, {module}.{function}(path).count_params())")
        done = subprocess.run([sys.executable, "-c", script, *(str(c.with_suffix(".keras")) for c in cards)],
                              capture_output=True, text=True)
        assert done.returncode == 0, f"{call} on {[c.name for c in cards]}: {done.stderr[-1500:]}"
        counts = dict(line.rsplit(" ", 1) for line in done.stdout.splitlines() if line.endswith(tuple("0123456789")))
        assert len(counts) == len(cards) and all(int(n) > 0 for n in counts.values()), done.stdout
