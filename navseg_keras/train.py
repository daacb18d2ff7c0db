"""Train a segmentation model: ``python -m navseg_keras.train [--config X.yaml] [--set k=v ...]``.

With no arguments it trains the quickstart: navseg on the built-in synthetic scenes. A config
is a file path or the name of a shipped one (``configs/``: quickstart, camvid_navseg, ...);
``--set`` overrides come last. Killing the run and repeating the command resumes it. The
training itself is :func:`navseg_keras.training.fit.train`.
"""


from navseg_keras.lite.cli import ArgumentParser, run_main


def _main(argv):
    parser = ArgumentParser(prog="navseg train", description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="YAML config, a path or a shipped name (default: quickstart)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key, e.g. --set train.epochs=5 (applied last)")
    parser.add_argument("--init-from", help="a .keras model to copy matching weights from (transfer learning)")
    args = parser.parse_args(argv)
    from navseg_keras.lite.recipe import load_config, resolve_config_path
    from navseg_keras.training.fit import train

    overrides = list(args.set)
    if args.init_from:
        overrides.append(f"train.init_from={args.init_from}")
    train(load_config(resolve_config_path(args.config or "quickstart"), overrides))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
