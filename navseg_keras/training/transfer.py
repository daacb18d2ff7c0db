"""Transfer learning: copying a trained model's weights into a new one, layer by layer."""


def transfer_weights(target, source_path):
    """Copies weights from a ``.keras`` model into ``target`` layer by layer, matched by name.

    Returns ``(copied, mismatched, missing)`` lists of layer names: mismatched layers exist in
    both but their weight shapes differ (e.g. another number of classes) or, for a pruned source,
    their channel map does; missing ones are absent from the source. To fine-tune a pruned model
    as it is, use ``train.finetune_from`` (:func:`model_at_size`).
    """
    from navseg_keras.model.io import load_keras_model

    source = load_keras_model(source_path)
    by_name = {layer.name: layer for layer in source.layers}
    copied, mismatched, missing = [], [], []
    for layer in target.layers:
        if not layer.weights:
            continue
        other = by_name.get(layer.name)
        if other is None:
            missing.append(layer.name)
            continue
        shapes = [tuple(w.shape) for w in layer.weights]
        # A pruned block's channel map is layout, not weights: copying around it changes the function.
        other_map = getattr(other, "shortcut_map", None)
        if shapes != [tuple(w.shape) for w in other.weights] or other_map != getattr(layer, "shortcut_map", None):
            mismatched.append(layer.name)
            continue
        layer.set_weights(other.get_weights())
        copied.append(layer.name)
    return copied, mismatched, missing


def model_at_size(source_path, size):
    """The model of a ``.keras`` file, layout and weights, rebuilt for inputs of ``size`` (h, w).

    The network is fully convolutional, so its weights fit any input size that is a multiple of
    8; this is how a shipped model (a pruned one included, whose layout ``model.*`` cannot
    describe) is fine-tuned on a new site at that site's resolution.
    """
    from navseg_keras.lite.core.errors import UserError
    from navseg_keras.model.builders import check_input_shape
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.tfkeras import keras

    source = load_keras_model(source_path)
    channels = source.input_shape[-1]
    try:
        check_input_shape((*size, channels))
    except ValueError as error:
        raise UserError(f"train.finetune_from={source_path}: {error}") from None
    if tuple(source.input_shape[1:3]) == tuple(size):
        return source
    config = source.get_config()
    inputs = [layer for layer in config["layers"] if layer["class_name"] == "InputLayer"]
    if len(inputs) != 1:
        raise UserError(f"train.finetune_from={source_path}: expected one input layer, found {len(inputs)}")
    inputs[0]["config"]["batch_shape"] = [None, *size, channels]
    for layer in config["layers"]:
        layer.pop("build_config", None)  # rebuilt from the new input size
    model = keras.Model.from_config(config)
    model.set_weights(source.get_weights())
    return model
