"""A run's data: the validated train and val splits at the model size, and its class weights."""

from dataclasses import dataclass

from navseg_keras.lite.cli import parse_size


@dataclass
class Data:
    train: object
    val: object
    size: tuple
    class_weights: list | None


def prepare_data(config):
    """Finds and validates the train and val splits; computes class weights if asked."""
    from navseg_keras.lite.datasets import class_frequencies, find_split, validate_split
    from navseg_keras.training.losses import enet_class_weights

    d = config.data
    size = parse_size(d.input_size, "data.input_size")
    splits = []
    for split_name, count in ((d.train_split, d.synthetic_train), (d.val_split, d.synthetic_val)):
        split = find_split(d.dataset, split_name, d.ground_ids, d.void_ids, synthetic_count=count,
                           synthetic_size=size, synthetic_seed=config.train.seed)
        validate_split(split, skip_bad=d.skip_bad, skip_hint="data.skip_bad=true")
        if split.skipped:
            print(f"skipped {len(split.skipped)} bad pair(s) in {split_name}, first: {split.skipped[0][1]}")
        splits.append(split)
    weights = None
    if d.class_weights == "enet":
        frequencies = class_frequencies(splits[0], size)
        weights = enet_class_weights(frequencies)
        print(f"class frequencies {frequencies.round(4).tolist()} -> ENet weights {[round(w, 3) for w in weights]}")
    elif isinstance(d.class_weights, list):
        weights = [float(w) for w in d.class_weights]
    return Data(splits[0], splits[1], size, weights)
