"""The optimizer and learning-rate schedule of a run, and compiling a model with the run's loss."""

from navseg_keras.tfkeras import keras


def make_schedule(config, total_steps):
    """The learning rate: a float, or a schedule that decays over ``total_steps``."""
    t = config.train
    if t.lr_schedule == "cosine":
        return keras.optimizers.schedules.CosineDecay(t.learning_rate, max(1, total_steps), alpha=0.01)
    if t.lr_schedule == "poly":
        return keras.optimizers.schedules.PolynomialDecay(t.learning_rate, max(1, total_steps),
                                                          t.learning_rate * 0.01, power=0.9)
    return t.learning_rate


def make_optimizer(config, total_steps):
    lr = make_schedule(config, total_steps)
    if config.train.weight_decay:
        return keras.optimizers.AdamW(lr, weight_decay=config.train.weight_decay)
    return keras.optimizers.Adam(lr)


def fit_schedule_to_phase(model, config, total_steps, log=print):
    """On resume, stretches a saved decaying schedule to the phase's current length.

    A run extended with more epochs would otherwise spend them at the decayed schedule's floor
    (1% of the learning rate). The Adam moments and the step count are kept: the rate moves to
    where a run planned for the new length would be at this step; ``log`` says so.
    """
    saved = model.optimizer.get_config()["learning_rate"]
    if not isinstance(saved, dict) or "decay_steps" not in saved.get("config", {}):
        return
    old, new = int(saved["config"]["decay_steps"]), max(1, total_steps)
    if old != new:
        model.optimizer.learning_rate = make_schedule(config, new)
        log(f"learning-rate schedule stretched from {old} to {new} steps (the epoch count changed)")


def compile_model(model, config, class_weights, total_steps, distill=False):
    """Compiles with Adam (or AdamW), the void-aware cross-entropy (or distillation) and the Table 2 metrics."""
    from navseg_keras.training.distill import DistillationLoss
    from navseg_keras.training.losses import MaskedSparseCrossEntropy
    from navseg_keras.training.metrics import fit_metrics

    d = config.distill
    loss = (DistillationLoss(d.alpha, d.temperature, class_weights) if distill
            else MaskedSparseCrossEntropy(class_weights))
    model.compile(optimizer=make_optimizer(config, total_steps), loss=loss, metrics=fit_metrics(),
                  jit_compile=False)  # XLA on CPU runs depthwise convs 2.5x slower here
    # Built now, not inside the first train step: variables created while tf.function traces make
    # it trace the whole train step a second time (about 10 s per phase for navseg on 2 cores).
    model.optimizer.build(model.trainable_variables)
    return model
