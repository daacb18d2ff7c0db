"""Knowledge distillation: a teacher's soft ground / not-ground maps guide the student's training.

Used to recover the accuracy that pruning costs (Hinton et al. 2015, "Distilling the knowledge in
a neural network"): during fine-tuning the pruned model learns from the labels and from the
model it was pruned from (``distill.teacher: before_prune``), or from any ``.keras`` teacher of
the same input size (e.g. ENet).

The teacher runs inside the tf.data stream: each training batch's targets become
``[labels, teacher logits]`` packed along the last axis, so the student stays an ordinary Keras
model, and its checkpoints, resume and export are those of any other run. Validation batches
keep plain labels; the loss and the metrics read both forms.
"""

from pathlib import Path

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.labels import VOID
from navseg_keras.tfkeras import keras, tf
from navseg_keras.training.losses import MaskedSparseCrossEntropy, labels_of

ops = keras.ops
BEFORE_PRUNE = "before_prune"


@keras.saving.register_keras_serializable(package="navseg_keras")
class DistillationLoss(keras.losses.Loss):
    """``(1 - alpha) * CE(labels) + alpha * T^2 * KL(teacher_T || student_T)``.

    The cross-entropy ignores void pixels (as :class:`MaskedSparseCrossEntropy`); the
    distillation term covers every pixel, void ones too, since the teacher has an opinion there.
    ``T^2`` keeps the soft term's gradient scale independent of the temperature. Targets without
    teacher logits (validation) give the plain cross-entropy.

    Args:
        alpha: weight of the distillation term in [0, 1].
        temperature: softening of both distributions (> 0).
        class_weights: as for :class:`MaskedSparseCrossEntropy`.
    """

    def __init__(self, alpha=0.5, temperature=2.0, class_weights=None, ignore_label=VOID,
                 name="distillation", **kwargs):
        super().__init__(name=name, **kwargs)
        self.alpha = float(alpha)
        self.temperature = float(temperature)
        self.class_weights = None if class_weights is None else [float(w) for w in class_weights]
        self.ignore_label = int(ignore_label)
        self.cross_entropy = MaskedSparseCrossEntropy(self.class_weights, self.ignore_label)

    def call(self, y_true, y_pred):
        classes = y_pred.shape[-1]
        hard = self.cross_entropy.call(labels_of(y_true, classes), y_pred)
        if len(y_true.shape) != 4 or y_true.shape[-1] != classes + 1:
            return hard
        t = self.temperature
        teacher = ops.cast(y_true[..., 1:], y_pred.dtype) / t
        teacher_log_p = ops.log_softmax(teacher, axis=-1)
        kl = ops.sum(ops.exp(teacher_log_p) * (teacher_log_p - ops.log_softmax(y_pred / t, axis=-1)), axis=-1)
        return (1.0 - self.alpha) * hard + self.alpha * t * t * ops.mean(kl)

    def get_config(self):
        return {**super().get_config(), "alpha": self.alpha, "temperature": self.temperature,
                "class_weights": self.class_weights, "ignore_label": self.ignore_label}


def load_teacher(config, run_dir, phase, student):
    """The teacher for this phase of the run, or ``None`` when it trains on labels alone."""
    from navseg_keras.model.io import load_keras_model

    name = config.distill.teacher
    if not name:
        return None
    if name == BEFORE_PRUNE:
        if phase != "finetune":
            return None  # the model before pruning exists only once the run has pruned
        path = Path(run_dir) / "before_prune.keras"
    else:
        path = Path(name)
    if not path.exists():
        raise UserError(f"distill.teacher {path} not found; give a .keras model or 'before_prune'")
    teacher = load_keras_model(path)
    if tuple(teacher.input_shape[1:]) != tuple(student.input_shape[1:]) or \
            tuple(teacher.output_shape[1:]) != tuple(student.output_shape[1:]):
        raise UserError(f"distill.teacher {path} maps {teacher.input_shape[1:]} -> {teacher.output_shape[1:]}, "
                        f"the student {student.input_shape[1:]} -> {student.output_shape[1:]}; "
                        "use a teacher trained at the same data.input_size with the same classes")
    teacher.trainable = False
    print(f"distilling from {path} (alpha {config.distill.alpha}, temperature {config.distill.temperature})")
    return teacher


def with_teacher_logits(dataset, teacher):
    """Packs each batch's targets as ``[labels, teacher logits]`` (float32, last axis).

    A batch of ``(images, labels, clean images)`` (``train_dataset(keep_clean=True)``) gives the
    teacher the clean frames: the student then learns, on a dark or noisy frame, what the teacher
    sees in good light rather than the teacher's own mistakes on that frame.
    """

    def pack(images, labels, teacher_view=None):
        view = images if teacher_view is None else teacher_view
        logits = ops.cast(teacher(view, training=False), "float32")
        return images, ops.concatenate([ops.cast(labels, "float32")[..., None], logits], axis=-1)

    return dataset.map(pack, num_parallel_calls=1).prefetch(tf.data.AUTOTUNE)
