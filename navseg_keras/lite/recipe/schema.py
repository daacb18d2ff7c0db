"""The recipe's schema: one typed config for every command (train, evaluate, export, adapt), as
dataclasses with defaults, and the ranges and choices each setting takes. TensorFlow-free, so a board
reads a recipe too; navseg_keras.lite.recipe loads and checks one.
"""

from dataclasses import dataclass, field

from navseg_keras.lite.core.errors import UserError

MIXES = ("balanced", "by_size")  # data.mix: how a list of datasets shares the batches


class ConfigError(UserError):
    """A config file or override that does not fit the schema."""


@dataclass
class AugmentConfig:
    """The ``data.augment`` config section; each key turns one augmentation up, down or off (0)."""

    enabled: bool = True
    scale_min: float = 1.0  # random zoom-in, then a random crop back to the model size
    scale_max: float = 1.5
    flip: bool = True
    brightness: float = 0.2
    contrast: float = 0.25
    saturation: float = 0.25
    colour_temperature: float = 0.12  # red and blue gains moved by up to this much in opposite directions
    dark_probability: float = 0.25  # share of frames darkened as at dusk or night
    dark_gain_min: float = 0.15  # the darkest exposure gain of such a frame
    dark_gamma_max: float = 2.4  # and its strongest gamma
    noise_probability: float = 0.4
    noise_std: float = 0.08  # the largest sensor-noise sigma, on [0, 1] pixel values
    blur_probability: float = 0.2
    blur_sigma: float = 1.5  # the largest Gaussian blur sigma, in pixels at the model size
    jpeg_probability: float = 0.2
    jpeg_quality_min: int = 40
    warp_probability: float = 0.5
    roll_degrees: float = 5.0  # camera roll either way
    pitch: float = 0.08  # horizon moved up or down by up to this fraction of the height
    aspect_jitter: float = 0.0  # the crop window's aspect ratio changed by up to this factor either way
    tint: float = 0.0  # green gain moved by up to this much (white balance off the green-magenta axis)
    gamma: float = 0.0  # exposure gamma drawn in [1 / (1 + gamma), 1 + gamma] (over- and under-exposure)
    vignette_probability: float = 0.0
    vignette_strength: float = 0.5  # the largest darkening at the corners
    distortion_probability: float = 0.0
    distortion: float = 0.15  # the largest radial coefficient k, barrel (k < 0) or pincushion (k > 0)
    hue: float = 0.0  # hue turned by up to this share of the colour circle either way (floors of every colour)
    grayscale_probability: float = 0.0  # share of frames shown without colour, so shape and texture must do

    def check(self):
        """Raises ValueError naming the first key out of its range."""
        ranges = {"dark_probability": (0, 1), "noise_probability": (0, 1), "blur_probability": (0, 1),
                  "jpeg_probability": (0, 1), "warp_probability": (0, 1), "dark_gain_min": (0.01, 1),
                  "colour_temperature": (0, 0.5), "noise_std": (0, 0.5), "pitch": (0, 0.4), "roll_degrees": (0, 45),
                  "blur_sigma": (0, 5), "brightness": (0, 1), "contrast": (0, 1), "saturation": (0, 1),
                  "aspect_jitter": (0, 0.5), "tint": (0, 0.5), "gamma": (0, 2), "vignette_probability": (0, 1),
                  "vignette_strength": (0, 1), "distortion_probability": (0, 1), "distortion": (0, 0.4),
                  "hue": (0, 0.5), "grayscale_probability": (0, 1)}
        for key, (low, high) in ranges.items():
            value = getattr(self, key)
            if not low <= value <= high:
                raise ValueError(f"data.augment.{key} must be in [{low}, {high}], got {value}")
        if not 1.0 <= self.dark_gamma_max <= 4.0:
            raise ValueError(f"data.augment.dark_gamma_max must be in [1, 4], got {self.dark_gamma_max}")
        if not 1 <= self.jpeg_quality_min <= 100:
            raise ValueError(f"data.augment.jpeg_quality_min must be in [1, 100], got {self.jpeg_quality_min}")
        if not 0 < self.scale_min <= self.scale_max:
            raise ValueError(f"data.augment.scale_min must be positive and at most scale_max, got "
                             f"{self.scale_min} and {self.scale_max}")


@dataclass
class ModelConfig:
    name: str = "navseg"  # a key of MODEL_KEYS (navseg_keras.model.builders builds it)
    width: int = 128
    internal_ratio: int = 4
    activation: str | None = None  # None: the model's own (navseg relu, ENet prelu); navseg and enet only
    dilated: bool = True  # navseg only
    decoder: str = "enet"  # navseg only: one of DECODERS (enet: Table 1; skip: lighter)
    encoder: str = "table1"  # navseg only: one of ENCODERS (table1: the paper's; shallow: lighter)


@dataclass
class DataConfig:
    # KIND:PATH (navseg_keras.lite.core.datasets), or a list of them or of {spec, name, ground_ids,
    # void_ids, weight} mappings: several datasets in one run, each scored on its own.
    dataset: str | list = "synthetic"
    mix: str = "balanced"  # a list's batches: balanced (each dataset an equal share) | by_size (its frames' share)
    train_split: str = "train"
    val_split: str = "val"
    input_size: str = "512x256"  # WIDTHxHEIGHT, multiples of 8
    ground_ids: list | None = None  # override a single dataset's grouping (a list's entries carry their own)
    void_ids: list | None = None
    skip_bad: bool = False
    synthetic_train: int = 300
    synthetic_val: int = 60
    train_limit: int = 0  # train on a seeded subset of this many pairs (train.seed); 0: all of them
    class_weights: str | list = "none"  # none | enet | [w_not_ground, w_ground]
    augment: AugmentConfig = field(default_factory=AugmentConfig)  # applied by navseg_keras.data.augment


@dataclass
class PruneConfig:
    enabled: bool = False
    epoch: int = 0  # prune after this many epochs of training (0: prune the initial model)
    fraction: float = 0.5
    stages: list = field(default_factory=lambda: ["stage3"])
    method: str = "l1"  # l1 | random (the ablation's control)


@dataclass
class DistillConfig:
    teacher: str | None = None  # a .keras teacher, or before_prune (the run's own model, fine-tuning only)
    alpha: float = 0.5  # weight of the teacher's soft targets against the labels
    temperature: float = 2.0
    teacher_sees: str = "augmented"  # augmented (the student's frame) | clean (before the photometric augmentation)


@dataclass
class TrainConfig:
    epochs: int = 30
    batch_size: int = 8
    steps_per_epoch: int = 0  # 0: one pass over the training pairs; else this many batches (few-label runs)
    learning_rate: float = 1e-3
    lr_schedule: str = "cosine"  # constant | cosine | poly
    weight_decay: float = 0.0
    seed: int = 0
    run_dir: str = "runs/quickstart"
    init_from: str | None = None  # .keras model for transfer learning (weights by layer name)
    finetune_from: str | None = None  # .keras model to fine-tune as it is (its layout and weights; model.* unused)
    tensorboard: bool = True
    # layer-name prefixes kept fixed, e.g. [initial, stage2]: no gradients through them (faster steps)
    # and their batch norms in inference mode; for fine-tunes on a few frames
    freeze: list = field(default_factory=list)
    # false: no val split is scored, per epoch or at the end (a few-label fine-tune that scores itself,
    # as navseg-adapt does); best.keras is then the epoch of the best training ground IoU
    validate: bool = True
    distribution: str = "none"  # none | mirrored | multi_worker (TF_CONFIG; navseg_keras.training.distributed)


@dataclass
class ExportConfig:
    # What `navseg export --config` reads. calib_data / verify_data: data.dataset-style specs (KIND:PATH,
    # or a list of them or of {spec: ...} mappings); null: the recipe's own data.dataset.
    quant: str = "fp32,int8"
    calib_data: str | list | None = None  # int8 calibration frames, from their train split
    calib_n: int = 200
    verify_data: str | list | None = None  # null: the calibration data
    verify_split: str = "val"
    verify_n: int = 50
    io_type: str = "int8"  # int8 | uint8 | float: the int8 file's input and output type


@dataclass
class EvalConfig:
    # What `navseg evaluate --config` scores. datasets: data.dataset-style; null: the recipe's data.dataset,
    # each with its label grouping.
    datasets: str | list | None = None
    split: str = "val"
    resolution: str = "label"  # label (each label's own resolution) | input (the model's input size)


@dataclass
class Config:
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    prune: PruneConfig = field(default_factory=PruneConfig)
    distill: DistillConfig = field(default_factory=DistillConfig)
    export: ExportConfig = field(default_factory=ExportConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)



# Numeric ranges, checked when the config is read: (low, high, low inclusive, high inclusive).
RANGES = {
    "model.width": (1, 4096, True, True), "model.internal_ratio": (1, 64, True, True),
    "data.synthetic_train": (1, 100_000, True, True), "data.synthetic_val": (1, 100_000, True, True),
    "data.train_limit": (0, None, True, None), "train.epochs": (1, 100_000, True, True),
    "train.batch_size": (1, 4096, True, True), "train.steps_per_epoch": (0, None, True, None),
    "train.learning_rate": (0, None, False, None), "train.weight_decay": (0, 1, True, True),
    "train.seed": (0, 2**31 - 1, True, True), "prune.epoch": (0, None, True, None),
    "prune.fraction": (0, 1, False, False), "distill.alpha": (0, 1, True, True),
    "distill.temperature": (0, 100, False, True), "export.calib_n": (1, 100_000, True, True),
    "export.verify_n": (1, 100_000, True, True),
}
# Settings that take one of a few values; model.name, decoder and encoder come from their registries.
CHOICES = {
    "train.lr_schedule": ("constant", "cosine", "poly"),
    "train.distribution": ("none", "mirrored", "multi_worker"),
    "prune.method": ("l1", "random"),
    "distill.teacher_sees": ("augmented", "clean"),
    "data.mix": MIXES,
    "export.io_type": ("uint8", "int8", "float"),
    "eval.resolution": ("label", "input"),
}
# The model registry, every family listed once: model.name -> (its builder, "module:function", called
# with the input shape and these model.* keys; any other key must keep its default). The module also
# registers the family's custom layers. A new family is its module and one line here.
MODEL_FAMILIES = {
    "navseg": ("navseg_keras.model.builders:build_navseg",
               ("width", "internal_ratio", "activation", "dilated", "decoder", "encoder")),
    "navseg_v2": ("navseg_keras.model.navseg_v2:build_navseg_v2", ("width", "internal_ratio", "activation")),
    "enet": ("navseg_keras.model.builders:build_enet", ("width", "internal_ratio", "activation")),
    "fast_scnn": ("navseg_keras.model.peers:build_fast_scnn", ()),
    "lraspp_mobilenetv3_small": ("navseg_keras.model.peers:build_lraspp_mobilenetv3_small", ()),
    "lraspp_mobilenetv3_small_minimalistic": ("navseg_keras.model.peers:build_lraspp_mobilenetv3_small_minimalistic", ()),
    "twinlitenet_plus_nano": ("navseg_keras.model.peers:build_twinlitenet_plus_nano", ()),
    "twinlitenet_plus_small": ("navseg_keras.model.peers:build_twinlitenet_plus_small", ()),
}
MODEL_KEYS = {name: keys for name, (_, keys) in MODEL_FAMILIES.items()}  # what each family reads
DECODERS = ("enet", "skip")  # navseg's model.decoder: Table 1's ENet-style decoder, or the lighter skip one
ENCODERS = ("table1", "shallow")  # navseg's model.encoder
ACTIVATIONS = ("relu", "prelu", "relu6", "elu", "swish", "hard_swish")  # model.activation
