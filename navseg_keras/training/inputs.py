"""A run's data: the validated train and val splits at the model size, and its class weights."""

from dataclasses import dataclass

from navseg_keras.lite.cli import parse_size


@dataclass
class Data:
    train: object
    val: object
    size: tuple
    class_weights: list | None


def limited(split, count, seed):
    """A seeded subset of ``count`` pairs of ``split``, in file order: the few-label setting."""
    import dataclasses

    import numpy as np

    from navseg_keras.training.config import ConfigError

    if count > len(split.pairs):
        raise ConfigError(f"data.train_limit={count} exceeds the {len(split.pairs)} pairs of split {split.name!r}; "
                          "lower it, or use 0 for all of them")
    # One permutation per seed, cut at ``count``: the subsets of one seed are nested (10 in 25 in 50).
    chosen = np.sort(np.random.default_rng([seed, 1]).permutation(len(split.pairs))[:count])
    return dataclasses.replace(split, pairs=[split.pairs[i] for i in chosen])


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
    if d.train_limit:
        splits[0] = limited(splits[0], d.train_limit, config.train.seed)
    weights = None
    if d.class_weights == "enet":
        frequencies = class_frequencies(splits[0], size)
        weights = enet_class_weights(frequencies)
        print(f"class frequencies {frequencies.round(4).tolist()} -> ENet weights {[round(w, 3) for w in weights]}")
    elif isinstance(d.class_weights, list):
        weights = [float(w) for w in d.class_weights]
    return Data(splits[0], splits[1], size, weights)
