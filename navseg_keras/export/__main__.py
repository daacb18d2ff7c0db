"""Export a ``.keras`` model to TFLite (fp32, fp16, dynamic-range, full int8), verified.

``python -m navseg_keras.export --model M.keras --out DIR --quant fp32,fp16,int8
[--calib-data camvid:PATH --calib-n 200] [--verify-data camvid:PATH --verify-split val]
[--io-type uint8|int8|float] [--format tflite,onnx,openvino]`` (or ``--config RECIPE``: its ``export:``
section, its data and its run folder) writes one ``.tflite`` per
quantization and ``export_report.json`` and ``.md`` beside them: builtin-op check, XNNPACK
delegation, and the agreement of every file with the Keras model on validation images (argmax
pixel agreement, ground IoU of each). int8 needs ``--calib-data``: frames like those the model was
trained on, as does ``--format openvino`` (OpenVINO's own int8 by NNCF, an IR ``.xml`` + ``.bin``).
"""


from navseg_keras.export.convert import FORMATS, IO_TYPES, QUANTIZATIONS, ExportError
from navseg_keras.export.exporter import MIN_AGREEMENT, export_model, format_markdown
from navseg_keras.lite.cli import ArgumentParser, add_recipe_flags, check_positive, load_recipe, run_main
from navseg_keras.lite.recipe import ExportConfig


def resolve(args, recipe):
    """Fills every setting not given on the command line from the recipe's ``export:`` section (or its
    defaults without ``--config``); ``--model`` and ``--out`` from its ``train.run_dir``."""
    from pathlib import Path

    from navseg_keras.lite.recipe import data_specs

    settings = recipe.export if recipe else ExportConfig()
    for key in ("quant", "calib_n", "verify_split", "verify_n", "io_type"):
        if getattr(args, key) is None:
            setattr(args, key, getattr(settings, key))
    if recipe is not None:
        run_dir = Path(recipe.train.run_dir)
        args.model = args.model or str(run_dir / "best.keras")
        args.out = args.out or str(run_dir / "tflite")
        args.calib_data = args.calib_data or [d.spec for d in data_specs(settings.calib_data, recipe)]
        if not args.verify_data and settings.verify_data is not None:
            args.verify_data = [d.spec for d in data_specs(settings.verify_data, recipe)]
    for flag in ("model", "out"):
        if not getattr(args, flag):
            raise ExportError(f"--{flag} is required (or give --config RECIPE: its train.run_dir holds the model)")


def _main(argv):
    parser = ArgumentParser(prog="navseg export", description=__doc__.splitlines()[0])
    parser.add_argument("--model", help=".keras model (default with --config: the recipe's train.run_dir/best.keras)")
    parser.add_argument("--out", help="output folder (default with --config: the recipe's train.run_dir/tflite)")
    add_recipe_flags(parser, "export section (quantizations, calibration and verification data, frame counts)")
    parser.add_argument("--quant", help=f"comma-separated: {', '.join(QUANTIZATIONS)} (default {ExportConfig.quant})")
    parser.add_argument("--calib-data", action="append", help="dataset spec for int8 calibration (its train split), "
                        "e.g. camvid:PATH; repeat it to spread the frames over several; required for int8 "
                        "(with --config: the recipe's export.calib_data, else its data.dataset)")
    parser.add_argument("--calib-n", type=int, help=f"frames int8 calibration reads (default {ExportConfig.calib_n})")
    parser.add_argument("--verify-data", action="append", help="dataset spec for verification, repeatable (default: "
                                                                "the calibration data, else the synthetic scenes)")
    parser.add_argument("--verify-split", help="the split of --verify-data the exports are checked on "
                                               f"(default {ExportConfig.verify_split})")
    parser.add_argument("--verify-n", type=int,
                        help=f"frames each export is checked against Keras on (default {ExportConfig.verify_n})")
    parser.add_argument("--io-type", choices=IO_TYPES,
                        help="int8 model input/output type (int8, the default: XNNPACK takes the whole graph and the "
                             "runtime feeds uint8 frames by flipping the top bit; uint8 adds two undelegated QUANTIZE ops)")
    parser.add_argument("--min-agreement", type=float, default=MIN_AGREEMENT,
                        help="share of val pixels on which an export must agree with Keras to replace the file in "
                             f"place (default {MIN_AGREEMENT})")
    parser.add_argument("--format", default="tflite", help="comma-separated: tflite, onnx (ONNX for TensorRT), "
                                                           "openvino (int8 by NNCF, an OpenVINO IR; needs --calib-data)")
    args = parser.parse_args(argv)
    recipe = load_recipe(args)
    resolve(args, recipe)
    formats = tuple(dict.fromkeys(f.strip() for f in args.format.split(",") if f.strip()))
    if not formats:
        raise ExportError(f"--format: give at least one of {', '.join(FORMATS)}")
    for f in formats:
        if f not in FORMATS:
            raise ExportError(f"--format {f}: unknown; use {', '.join(FORMATS)}")
    for option, value in (("--calib-n", args.calib_n), ("--verify-n", args.verify_n)):
        check_positive(value, option)
    quants = list(dict.fromkeys(q.strip() for q in args.quant.split(",") if q.strip()))
    if not quants:
        raise ExportError(f"--quant: give at least one of {', '.join(QUANTIZATIONS)}")
    for q in quants:
        if q not in QUANTIZATIONS:
            raise ExportError(f"--quant {q}: unknown; use {', '.join(QUANTIZATIONS)}")
    report = export_model(args.model, args.out, quants, args.calib_data, args.calib_n, args.verify_data,
                          args.verify_split, args.verify_n, args.io_type, formats, args.min_agreement)
    print(format_markdown(report))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
