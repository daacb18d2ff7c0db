"""A run's data: the validated train and val splits of each dataset at the model size, and its class weights."""

from dataclasses import dataclass

from navseg_keras.lite.core.sizes import parse_size


@dataclass
class Data:
    """The splits of a run, one per dataset (one entry for a single dataset), in the config's order.

    ``shares`` is each dataset's share of the training batches (``data.mix`` and the weights).
    """

    train: list
    val: list
    size: tuple
    class_weights: list | None
    shares: list

    @property
    def names(self):
        return [split.dataset for split in self.val]

    @property
    def train_pairs(self):
        return sum(len(split.pairs) for split in self.train)

    def describe(self):
        """One line: each dataset with its train / val pair counts."""
        return ", ".join(f"{t.dataset} train {len(t.pairs)} / val {len(v.pairs)}"
                         for t, v in zip(self.train, self.val, strict=True))


def limited(split, count, seed):
    """A seeded subset of ``count`` pairs of ``split``, in file order: the few-label setting."""
    import dataclasses

    import numpy as np

    from navseg_keras.lite.recipe import ConfigError

    if count > len(split.pairs):
        raise ConfigError(f"data.train_limit={count} exceeds the {len(split.pairs)} pairs of {split.where}; "
                          "lower it, or use 0 for all of them")
    # One permutation per seed, cut at ``count``: the subsets of one seed are nested (10 in 25 in 50).
    chosen = np.sort(np.random.default_rng([seed, 1]).permutation(len(split.pairs))[:count])
    return dataclasses.replace(split, pairs=[split.pairs[i] for i in chosen])


def mix_shares(splits, weights, mix):
    """Each dataset's share of the batches: equal (``balanced``) or by frames (``by_size``), times its weight."""
    raw = [w * (len(s.pairs) if mix == "by_size" else 1.0) for s, w in zip(splits, weights, strict=True)]
    return [r / sum(raw) for r in raw]


def prepare_data(config):
    """Finds and validates the train and val splits of every dataset; computes class weights if asked."""
    import numpy as np

    from navseg_keras.lite.core.datasets import (
        class_frequencies,
        dataset_specs,
        find_dataset_split,
        validate_split,
    )
    from navseg_keras.training.losses import enet_class_weights

    d = config.data
    size = parse_size(d.input_size, "data.input_size")
    specs = dataset_specs(d.dataset, d.ground_ids, d.void_ids)
    train, val = [], []
    for spec in specs:
        for split_name, count, found in ((d.train_split, d.synthetic_train, train), (d.val_split, d.synthetic_val, val)):
            split = find_dataset_split(spec, split_name, synthetic_count=count, synthetic_size=size,
                                       synthetic_seed=config.train.seed)
            validate_split(split, skip_bad=d.skip_bad, skip_hint="data.skip_bad=true")
            if split.skipped:
                print(f"skipped {len(split.skipped)} bad pair(s) in {split.where}, first: {split.skipped[0][1]}")
            found.append(split)
    if d.train_limit:
        train = [limited(split, d.train_limit, config.train.seed) for split in train]
    weights = None
    if d.class_weights == "enet":
        frequencies = np.sum([class_frequencies(split, size) for split in train], axis=0) / len(train)
        weights = enet_class_weights(frequencies)
        print(f"class frequencies {frequencies.round(4).tolist()} -> ENet weights {[round(w, 3) for w in weights]}")
    elif isinstance(d.class_weights, list):
        weights = [float(w) for w in d.class_weights]
    return Data(train, val, size, weights, mix_shares(train, [s.weight for s in specs], d.mix))
