"""L1 pruning from the command line.

``python -m navseg_keras.prune analyze --model M.keras [--out DIR]`` prints per-layer and
per-stage filter L1 statistics and writes ``l1_distributions.png`` and ``l1_stats.json``.
``python -m navseg_keras.prune apply --model M.keras --output P.keras [--fraction 0.5]
[--stages stage3] [--method l1|random]`` writes the pruned (not fine-tuned) model. To prune and
fine-tune in one run, use the training config's ``prune`` section
(``python -m navseg_keras.train --config camvid_navseg_prune``).
"""

import json
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import ArgumentParser, UserError, run_main
from navseg_keras.lite.core.outputs import (
    atomic_target,
    check_output_dir,
    check_output_file,
    write_text_atomic,
)


def stage_table(rows):
    lines = [f"{'stage':<8} {'channels':>8} {'role':<8} {'layers':>6} {'filters':>7} {'mean L1':>9} "
             f"{'median':>9} {'min':>9} {'max':>9}"]
    keys = sorted({(r["stage"], r["role"]) for r in rows})
    for stage, role in keys:
        group = [r for r in rows if r["stage"] == stage and r["role"] == role]
        norms = np.concatenate([r["norms"] for r in group])
        lines.append(f"{stage:<8} {group[0]['channels']:>8} {role:<8} {len(group):>6} {norms.size:>7} "
                     f"{norms.mean():>9.4f} {np.median(norms):>9.4f} {norms.min():>9.4f} {norms.max():>9.4f}")
    return "\n".join(lines)


def _analyze(args):
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.training.filter_pruning import l1_statistics, plot_l1_distributions

    out = check_output_dir(args.out or Path("runs") / "prune" / Path(args.model).stem, "--out")
    model = load_keras_model(args.model, compile=False)
    rows = l1_statistics(model)
    if not rows:
        raise UserError(f"{args.model}: no factorized or upsample blocks to analyze")
    print(f"{'layer':<28} {'filters':>7} {'mean L1':>9} {'min':>9} {'max':>9}")
    for r in rows:
        print(f"{r['layer']:<28} {r['filters']:>7} {r['mean']:>9.4f} {r['min']:>9.4f} {r['max']:>9.4f}")
    print()
    print(stage_table(rows))
    plot_l1_distributions(rows, out / "l1_distributions.png")
    write_text_atomic(out / "l1_stats.json", json.dumps([{k: v for k, v in r.items() if k != "norms"} for r in rows],
                                                       indent=2))
    print(f"wrote {out / 'l1_distributions.png'} and {out / 'l1_stats.json'}")
    return 0


def _apply(args):
    from navseg_keras.model.complexity import complexity
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.training.filter_pruning import PruningError, apply_plan, make_plan

    check_output_file(args.out, "--output", (".keras",))
    if not 0 < args.fraction < 1:
        raise UserError(f"--fraction {args.fraction}: give the share of filters to remove, in (0, 1)")
    if args.seed < 0:
        raise UserError(f"--seed {args.seed}: give 0 or more")
    model = load_keras_model(args.model, compile=False)
    try:
        stages = tuple(stage.strip() for stage in args.stages.split(",") if stage.strip())
        if not stages:
            raise UserError("--stages: give at least one stage, e.g. --stages stage3")
        plan = make_plan(model, args.fraction, stages, args.method, args.seed)
    except PruningError as error:
        raise UserError(str(error)) from None
    pruned = apply_plan(model, plan)
    with atomic_target(args.out) as tmp:
        pruned.save(tmp)
    before, after = complexity(model), complexity(pruned)
    print(f"{args.model}: {before.total_params:,} params, {before.macs / 1e9:.3f} GMACs -> {args.out}: "
          f"{after.total_params:,} params, {after.macs / 1e9:.3f} GMACs (not fine-tuned)")
    return 0


def _main(argv):
    parser = ArgumentParser(prog="navseg prune", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    analyze = commands.add_parser("analyze", help="filter L1 statistics and distribution plot")
    analyze.add_argument("--model", required=True, help="the .keras model to analyze")
    analyze.add_argument("--out", help="folder for the PNG and JSON (default: runs/prune/MODEL)")
    apply = commands.add_parser("apply", help="prune a model (no fine-tuning)")
    apply.add_argument("--model", required=True, help="the .keras model to prune")
    # --output names a file, as stream's does; --out names folders on every command (--out here still works)
    apply.add_argument("--output", "--out", dest="out", required=True, help="the pruned model, a .keras file")
    apply.add_argument("--fraction", type=float, default=0.5, help="share of stage 3's channels removed (default 0.5)")
    apply.add_argument("--stages", default="stage3", help="comma-separated stages")
    apply.add_argument("--method", default="l1", choices=("l1", "random"), help="which channels go: smallest L1 norm, or random (the control)")
    apply.add_argument("--seed", type=int, default=0, help="for --method random")
    args = parser.parse_args(argv)
    return _analyze(args) if args.command == "analyze" else _apply(args)


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
