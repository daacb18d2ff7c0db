"""Helpers shared by the command-line entry points: one-line errors, size parsing, option checks, --no-amx."""

import argparse
import os
import sys

from navseg_keras.lite.core.errors import UserError  # noqa: F401  (the commands' one error base, re-exported)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the commands' one-line errors: ``error: MESSAGE (see PROG --help)``, exit 2
    (argparse's own prints the usage block first)."""

    def error(self, message):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def add_no_amx_flag(parser):
    parser.add_argument("--no-amx", action="store_true",
                        help="keep XNNPACK off Intel AMX: faster int8 for these narrow models (navseg_keras.lite.runtime.amx)")


def apply_no_amx_flag(args):
    """Acts on ``--no-amx`` before any model is loaded; children inherit it through the environment."""
    if not args.no_amx:
        return
    from navseg_keras.lite.runtime import amx

    os.environ[amx.ENV_VAR] = "1"
    try:
        amx.deny_amx()
    except amx.AmxError as error:
        raise UserError(str(error)) from None


def run_main(body, argv):
    """Runs ``body(argv)``, turning :class:`UserError` and Ctrl-C into a message and exit code."""
    try:
        return body(argv)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def add_models_flag(parser, required=False, help=".tflite, OpenVINO .xml or .keras files"):
    """``--models A B`` for commands that compare models: several after one flag, or the flag repeated
    (``--model``, the name elsewhere of one file, is kept as an alias); ``args.models`` is the list."""
    parser.add_argument("--models", "--model", dest="models", action="extend", nargs="+", required=required,
                        metavar="MODEL", help=f"{help}; give several, or repeat --models")


def add_recipe_flags(parser, reads):
    """``--config`` and ``--set``: a recipe (the same base:-aware loader train uses) whose ``reads`` the
    command takes; a flag given on the command line wins over the recipe."""
    parser.add_argument("--config", help=f"a recipe, a configs/ name or a YAML path (its base: merged under it), "
                                         f"whose {reads} this reads; flags given here win")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a recipe key, e.g. --set export.calib_n=100 (applied last; needs --config)")


def load_recipe(args):
    """The recipe ``--config`` names with each ``--set`` applied, or None without ``--config``."""
    if not args.config:
        if args.set:
            raise UserError("--set overrides a recipe's keys: give --config NAME too")
        return None
    from navseg_keras.lite.recipe import load_config, resolve_config_path

    return load_config(resolve_config_path(args.config), args.set)


def _one_thread_count(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes one count, such as 2; got {text!r} (several: --thread-counts "
                                         f"{text})") from None


def add_threads_flag(parser, default=2):
    parser.add_argument("--threads", type=_one_thread_count, default=default, metavar="N",
                        help="CPU threads for the model (LiteRT/XNNPACK)")


def add_report_flags(parser, page):
    """``--report PAGE`` (a run writes the page and keeps its data beside it, core/outputs.publish_report) and
    ``--render-from JSON`` (the page written again from that data, measuring nothing)."""
    parser.add_argument("--report", metavar="PAGE", help=f"write this page ({page}) and keep its data beside it")
    parser.add_argument("--render-from", metavar="JSON",
                        help="write --report from the data a run left beside its report; measure nothing")


def report_data_to_render(args, parser):
    """The data ``--render-from`` names, or None when the run is to measure; without ``--report``, a missing
    file or one that is not a JSON object, it is refused in one line."""
    from pathlib import Path

    from navseg_keras.lite.core.textfiles import InputError, read_json

    if not args.render_from:
        return None
    if not args.report:
        parser.error("--render-from needs --report, the page to write")
    if not Path(args.render_from).is_file():
        parser.error(f"--render-from {args.render_from}: no such file (a run's data is docs/reports/data/NAME.json)")
    try:
        return read_json(args.render_from, "--render-from")
    except InputError as error:
        parser.error(str(error))


def measure_or_render(args, parser, measure, render):
    """The report flags' one flow (:func:`add_report_flags`): with ``--render-from`` the page ``render(data)``
    written to ``--report`` from kept data, measuring nothing; else ``measure(args)``, its page printed, and
    with ``--report`` written with its data beside it (core/outputs.publish_report)."""
    from pathlib import Path

    from navseg_keras.lite.core.outputs import publish_report

    kept = report_data_to_render(args, parser)
    if kept is not None:
        Path(args.report).write_text(render(kept))
        return
    data = measure(args)
    page = render(data)
    print(page)
    if args.report:
        publish_report(args.report, page, data)


def printed_from_kept_data(render, argv=None):
    """A block-publishing script's ``--render-from JSON``: prints ``render(data)`` from the kept data and returns
    True (the script then stops, having measured nothing); False when the flag is not given."""
    argv = sys.argv[1:] if argv is None else argv
    if "--render-from" not in argv:
        return False
    parser = ArgumentParser(description="print the table of a run's kept data, measuring nothing")
    parser.add_argument("--render-from", required=True, metavar="JSON")
    args = parser.parse_args(argv)
    from navseg_keras.lite.core.textfiles import InputError, read_json

    try:
        data = read_json(args.render_from, "--render-from")
    except InputError as error:
        parser.error(str(error))
    print(render(data), end="")
    return True


def publish_table(render, data, target):
    """Prints ``render(data)``; with ``target`` (``--publish DOC#NAME``) writes it into that page's block and keeps
    ``data`` beside the page (core/outputs.publish_block)."""
    table = render(data)
    print(table, end="")
    if target:
        from navseg_keras.lite.core.outputs import publish_block

        print(f"wrote the block {target.partition('#')[2]} of {target.partition('#')[0]} and "
              f"{publish_block(target, table, data)}")


def add_publish_flag(parser, example):
    """``--publish DOC#NAME``: the script's table into a page's generated block, its data kept beside the page."""
    parser.add_argument("--publish", metavar="DOC#NAME", help=f"write the table into DOC's generated block NAME and "
                                                             f"keep its data in docs/reports/data/NAME.json ({example})")


def check_publish_target(parser, target):
    """Refuses ``--publish`` before any work when it names no page, or a page without the block's markers."""
    if not target:
        return
    from pathlib import Path

    from navseg_keras.lite.core.outputs import generated_block

    doc, _, name = target.partition("#")
    if not name or not Path(doc).is_file() or generated_block(Path(doc).read_text(), name) is None:
        parser.error(f"--publish {target}: expected DOC#NAME, DOC a page holding the markers "
                     "<!-- generated: NAME --> and <!-- /generated: NAME -->")


def add_thread_counts_flags(parser, default="1,2"):
    """What a timing command runs at: ``--thread-counts 1,2`` (each timed side by side), or ``--threads N``,
    the one count every other command takes, for that count alone."""
    parser.add_argument("--threads", type=_one_thread_count, metavar="N",
                        help="time at this one thread count (instead of --thread-counts)")
    parser.add_argument("--thread-counts", default=default, metavar="LIST",
                        help=f"comma-separated thread counts, each timed (default: {default})")


def thread_counts(args):
    """The checked counts of :func:`add_thread_counts_flags`'s flags, as a tuple."""
    if args.threads is not None:
        return check_threads((args.threads,))
    try:
        counts = tuple(int(t) for t in args.thread_counts.split(","))
    except ValueError:
        raise UserError(f"--thread-counts expects numbers such as 1,2; got {args.thread_counts!r}") from None
    return check_threads(counts, "--thread-counts")


def add_backend_flag(parser):
    """``--backend``, one default for every command: litert, the API's (scores reproduce the cards';
    ``auto`` picks the fastest installed runtime by timing it)."""
    from navseg_keras.lite.runtime.backends import BACKENDS

    default = BACKENDS[0]
    parser.add_argument("--backend", default=default, choices=(*BACKENDS, "auto"),
                        help=f"runtime for .tflite files: litert, openvino (pip install "
                             f"'navseg-keras[openvino]'), or auto: the installed one that runs the file "
                             f"fastest here, timed on a few frames at start (default: {default}); "
                             f"OpenVINO IR .xml files run on openvino")


def check_threads(threads, option="--threads"):
    """The thread counts to run with, checked against what the process may use: counts below 1 are
    refused (LiteRT would read them as 'choose for me'), and so are counts above this process's cores
    (more threads than cores only contend), the limit in the message. Takes and returns one count or
    a tuple (without repeats)."""
    from navseg_keras.lite.runtime.backends import available_cores

    counts = tuple(threads) if isinstance(threads, (tuple, list)) else (threads,)
    if not counts:
        raise UserError(f"{option}: give at least one thread count")
    cores = available_cores()
    for count in counts:
        if count < 1 or count > cores:
            raise UserError(f"{option} {count}: this process may use {cores} cores; give 1 to {cores}")
    unique = tuple(dict.fromkeys(counts))
    return unique if isinstance(threads, (tuple, list)) else unique[0]


def check_positive(value, option):
    """Refuses counts below 1 for an option such as --runs, naming it."""
    if value < 1:
        raise UserError(f"{option} {value}: must be at least 1")
    return value


def add_foxglove_flags(parser):
    parser.add_argument("--foxglove", metavar="HOST:PORT",
                        help="serve a live Foxglove view (frame, mask, free-space boundary) over WebSocket, e.g. "
                             "127.0.0.1:8765 (pip install 'navseg-keras[foxglove]')")
    parser.add_argument("--foxglove-mcap", metavar="FILE", help="also record that view to an MCAP file Foxglove opens")


def open_foxglove_view(args):
    """The :class:`~navseg_keras.lite.ros.foxglove_view.FoxgloveView` that ``--foxglove`` and
    ``--foxglove-mcap`` ask for, or None."""
    if not (args.foxglove or args.foxglove_mcap):
        return None
    from navseg_keras.lite.core.outputs import check_output_file
    from navseg_keras.lite.ros.foxglove_view import FoxgloveView

    if args.foxglove_mcap:
        check_output_file(args.foxglove_mcap, "--foxglove-mcap", (".mcap",))
    return FoxgloveView(args.foxglove, args.foxglove_mcap)


def add_camera_flag(parser):
    parser.add_argument("--camera", metavar="FILE",
                        help="camera calibration YAML (ROS camera_calibration, CameraInfo, Kalibr or OpenCV) with a "
                             "mount: section (height_m, pitch_deg positive looking down, roll_deg): puts the free-space "
                             "boundary on the ground as a LaserScan (/navseg/scan) and an OccupancyGrid (/navseg/grid); "
                             "docs/guides/ros2.md")


def open_scanner(args):
    """The :class:`~navseg_keras.lite.scan.GroundScanner` that ``--camera`` asks for, or None; the
    file is checked here, before any model loads."""
    if not getattr(args, "camera", None):
        return None
    from navseg_keras.lite.scan import GroundScanner, load_camera

    return GroundScanner(load_camera(args.camera))
