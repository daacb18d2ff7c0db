"""Knowledge distillation: the loss, packed targets in the metrics, teachers and old run folders.

The distilled pruning run itself is tested in test_pruning.py, with the pruning run."""


import numpy as np
import pytest

from navseg_keras.lite.cli import UserError
from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.recipe import ConfigError, load_config
from navseg_keras.model.builders import build_navseg
from navseg_keras.training.distill import DistillationLoss, load_teacher
from navseg_keras.training.losses import MaskedSparseCrossEntropy
from navseg_keras.training.metrics import SegmentationScore

rng = np.random.default_rng(0)
LABELS = rng.integers(0, 2, (2, 8, 16)).astype(np.float32)
LABELS[0, :2] = VOID
STUDENT = rng.normal(size=(2, 8, 16, 2)).astype(np.float32)
TEACHER = rng.normal(size=(2, 8, 16, 2)).astype(np.float32)


def packed(teacher_logits):
    return np.concatenate([LABELS[..., None], teacher_logits], axis=-1)


def test_alpha_zero_or_plain_labels_give_the_masked_cross_entropy():
    ce = float(MaskedSparseCrossEntropy()(LABELS, STUDENT))
    assert float(DistillationLoss(alpha=0.0)(packed(TEACHER), STUDENT)) == pytest.approx(ce, rel=1e-6)
    assert float(DistillationLoss(alpha=0.7)(LABELS, STUDENT)) == pytest.approx(ce, rel=1e-6)


def test_soft_term_is_zero_for_an_identical_teacher_and_grows_with_disagreement():
    ce = float(MaskedSparseCrossEntropy()(LABELS, STUDENT))
    loss = DistillationLoss(alpha=0.5, temperature=3.0)
    assert float(loss(packed(STUDENT), STUDENT)) == pytest.approx(0.5 * ce, rel=1e-5)
    near = float(loss(packed(STUDENT + 0.1 * TEACHER), STUDENT))
    far = float(loss(packed(STUDENT + 2.0 * TEACHER), STUDENT))
    assert 0.5 * ce < near < far


def test_soft_term_matches_a_numpy_kl_over_every_pixel():
    t = 2.0
    log_softmax = lambda z: z - np.log(np.exp(z).sum(-1, keepdims=True))  # noqa: E731
    p_teacher = np.exp(log_softmax(TEACHER / t))
    kl = (p_teacher * (log_softmax(TEACHER / t) - log_softmax(STUDENT / t))).sum(-1).mean()
    got = float(DistillationLoss(alpha=1.0, temperature=t)(packed(TEACHER), STUDENT))
    assert got == pytest.approx(t * t * kl, rel=1e-5)


def test_metrics_read_the_labels_of_packed_targets():
    plain, with_teacher = SegmentationScore("ground_iou"), SegmentationScore("ground_iou")
    plain.update_state(LABELS, STUDENT)
    with_teacher.update_state(packed(TEACHER), STUDENT)
    assert float(with_teacher.result()) == pytest.approx(float(plain.result()))
    assert float(plain.result()) > 0


def test_config_errors():
    with pytest.raises(ConfigError, match="before_prune needs prune.enabled"):
        load_config(None, ["distill.teacher=before_prune"])
    with pytest.raises(ConfigError, match="distill.alpha"):
        load_config(None, ["distill.teacher=t.keras", "distill.alpha=1.5"])


def test_teacher_of_another_size_or_missing_is_refused(tmp_path):
    student = build_navseg((64, 128, 3), width=64)
    teacher_path = tmp_path / "teacher.keras"
    build_navseg((64, 64, 3), width=64).save(teacher_path)
    with pytest.raises(UserError, match="same data.input_size"):
        load_teacher(load_config(None, [f"distill.teacher={teacher_path}"]), tmp_path, "train", student)
    with pytest.raises(UserError, match="not found"):
        load_teacher(load_config(None, [f"distill.teacher={tmp_path / 'none.keras'}"]), tmp_path, "train", student)


def test_run_folder_saved_before_the_distill_section_still_resumes(tmp_path):
    import yaml

    from navseg_keras.lite.recipe import save_config
    from navseg_keras.training.run_dir import check_run_dir

    config = load_config(None, [f"train.run_dir={tmp_path}"])
    save_config(config, tmp_path / "config.yaml")
    old = yaml.safe_load((tmp_path / "config.yaml").read_text())
    del old["distill"]  # as written by a version without distillation
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(old))
    (tmp_path / "state.json").write_text('{"epoch": 1, "phase": "train", "best": 0.5}')
    check_run_dir(tmp_path, config)  # no "holds a run with another config"
    with pytest.raises(UserError, match=r"another config \(distill.teacher: None -> t.keras\)"):
        check_run_dir(tmp_path, load_config(None, [f"train.run_dir={tmp_path}", "distill.teacher=t.keras"]))


def test_a_run_whose_starting_model_file_changed_since_is_refused(tmp_path):
    from navseg_keras.training.run_dir import check_run_dir

    source = tmp_path / "source.keras"
    source.write_bytes(b"the first source model")
    run = tmp_path / "run"
    config = load_config(None, [f"train.run_dir={run}", f"train.init_from={source}"])
    check_run_dir(run, config)  # a new run records what it starts from
    (run / "state.json").write_text('{"epoch": 1, "phase": "train", "best": 0.5}')
    check_run_dir(run, config)  # resumed: the same file
    source.write_bytes(b"a retrained source model")
    with pytest.raises(UserError, match=r"train.init_from=.*source.keras, whose contents have changed"):
        check_run_dir(run, config)


def test_teacher_sees_the_clean_frame_when_the_batch_carries_one():
    import tensorflow as tf

    from navseg_keras.training.distill import with_teacher_logits

    teacher = build_navseg((16, 32, 3), width=64)
    images = rng.uniform(size=(2, 16, 32, 3)).astype(np.float32)
    clean = rng.uniform(size=(2, 16, 32, 3)).astype(np.float32)
    labels = rng.integers(0, 2, (2, 16, 32)).astype(np.uint8)
    with_clean = tf.data.Dataset.from_tensors((images, labels, clean))
    x, targets = next(iter(with_teacher_logits(with_clean, teacher)))
    np.testing.assert_array_equal(x, images)
    np.testing.assert_array_equal(targets[..., 0], labels)
    np.testing.assert_allclose(targets[..., 1:], teacher(clean, training=False), atol=1e-5)
    _, own_view = next(iter(with_teacher_logits(tf.data.Dataset.from_tensors((images, labels)), teacher)))
    np.testing.assert_allclose(own_view[..., 1:], teacher(images, training=False), atol=1e-5)
    with pytest.raises(ConfigError, match="distill.teacher_sees must be one of augmented, clean, got 'both'"):
        load_config(None, ["distill.teacher=t.keras", "distill.teacher_sees=both"])
