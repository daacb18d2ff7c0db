"""Transfer learning: copying a trained model's weights into a new one, layer by layer."""


def transfer_weights(target, source_path):
    """Copies weights from a ``.keras`` model into ``target`` layer by layer, matched by name.

    Returns ``(copied, mismatched, missing)`` lists of layer names: mismatched layers exist in
    both but their weight shapes differ (e.g. another number of classes); missing ones are absent
    from the source.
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
        if shapes != [tuple(w.shape) for w in other.weights]:
            mismatched.append(layer.name)
            continue
        layer.set_weights(other.get_weights())
        copied.append(layer.name)
    return copied, mismatched, missing
