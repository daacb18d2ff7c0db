"""Reports whose figures come from a run's JSON, kept beside them in docs/reports/data/: rendering that
JSON again gives the committed text, so no figure in them was typed or edited by hand."""

import json
import re
import subprocess
import sys

import pytest
from conftest import REPO

from navseg_keras.lite.core.outputs import (
    OutputError,
    compact_json,
    generated_block,
    publish_report,
    with_generated_block,
)

DATA = REPO / "docs" / "reports" / "data"
# report, its data, the script that renders it, and the block of the report it writes (None: the whole file)
REPORTS = [
    ("docs/reports/confidence.md", "confidence.json", "experiments/confidence.py --doc", None),
    ("docs/reports/adaptation.md", "adapt_camvid.json", "experiments/adapt_curve.py", "adapt_camvid"),
    ("docs/reports/adaptation.md", "adapt_dhcn.json", "experiments/adapt_curve.py", "adapt_dhcn"),
    ("docs/reports/adaptation.md", "adapt_dhcn_counts.json", "experiments/adapt_curve.py", "adapt_dhcn_counts"),
    ("docs/reports/adaptation.md", "adapt_dhcn_epochs.json", "experiments/adapt_curve.py", "adapt_dhcn_epochs"),
    ("docs/reports/skip_decoder.md", "decoder_compare.json", "experiments/decoder_compare.py", "decoder_compare"),
    ("docs/reports/skip_decoder.md", "decoder_seeds.json", "experiments/decoder_seeds.py", "decoder_seeds"),
    ("docs/reports/skip_decoder.md", "decoder_seeds_camvid.json", "experiments/decoder_seeds.py", "decoder_seeds_camvid"),
    ("docs/reports/latency.md", "latency_vs_enet.json", "bench/latency.py", "latency_vs_enet"),
    ("docs/reports/latency.md", "paced_latency.json", "bench/paced_latency.py", "paced_latency"),
    ("docs/reports/latency.md", "export_graph.json", "experiments/investigations/export_graph.py", "export_graph"),
    ("docs/reports/latency.md", "int8_kernels.json", "experiments/investigations/int8_kernels.py", "int8_kernels"),
    ("docs/reports/latency.md", "stage_latency.json", "experiments/investigations/stage_latency.py", "stage_latency"),
    ("docs/reports/latency.md", "matmul_share.json", "experiments/investigations/matmul_ceiling.py", "matmul_share"),
    ("docs/reports/onboard.md", "corun.json", "bench/corun.py", "corun"),
    ("docs/reports/onboard.md", "runtimes.json", "bench/runtimes.py", "runtimes"),
    ("docs/reports/onboard.md", "hard_swish.json", "experiments/investigations/hard_swish.py", "hard_swish"),
    ("docs/reports/onboard.md", "nncf_idle.json", "experiments/investigations/openvino_int8.py", "nncf_idle"),
    ("docs/reports/onboard.md", "nncf_busy.json", "experiments/investigations/openvino_int8.py", "nncf_busy"),
    ("docs/reports/onboard.md", "stream_runtimes.json", "bench/stream_runtimes.py", "stream_runtimes"),
    ("docs/reports/onboard.md", "peers_latency.json", "experiments/investigations/peers_latency.py", "peers_latency"),
    ("docs/reports/onboard.md", "activations.json", "experiments/investigations/activations_by_scale.py", "activations"),
    ("docs/reports/navseg_v2.md", "v2_runtimes_2.json", "bench/runtimes.py", "v2_runtimes_2"),
    ("docs/reports/navseg_v2.md", "v2_runtimes_1.json", "bench/runtimes.py", "v2_runtimes_1"),
    ("docs/reports/navseg_v2.md", "zoo_pareto.json", "bench/pareto.py", "zoo_pareto"),
    ("docs/reports/shallow_encoder.md", "decoder_cut.json", "experiments/investigations/decoder_cut.py", "decoder_cut"),
    ("docs/reports/pruning.md", "prune_ablation.json", "experiments/prune_ablation.py", "prune_ablation"),
    ("docs/reports/shallow_encoder.md", "shallow_accuracy.json", "experiments/decoder_compare.py", "shallow_accuracy"),
    ("docs/reports/stream.md", "stream.json", "bench/stream_fps.py --report", None),
    ("docs/reports/bag_io.md", "bag_io.json", "bench/bag_io.py --report", None),
    ("docs/reports/scan.md", "scan.json", "bench/scan.py --report", None),
    ("docs/reports/label_free.md", "label_free.json", "experiments/label_free.py --report", None),
    ("docs/reports/soak.md", "soak.json", "bench/soak.py --report", None),
    ("docs/reports/transfer.md", "transfer.json", "experiments/transfer_curve.py --report", None),
    ("docs/reports/robustness.md", "robustness.json", "experiments/robustness_zoo.py --report", None),
    ("docs/reports/paper_tables.md", "paper_tables.json", "experiments/paper_tables.py --report", None),
    ("docs/reports/results.md", "results.json", "experiments/camvid_report.py --out", None),
]
# Rendered from saved_models/zoo.yaml and checked against it by tests/lite/test_zoo.py.
FROM_THE_ZOO = {"docs/reports/generalization.md"}
# Pages whose figures were printed by the commands they name and copied in by hand, the runs not kept: each
# says so under its title (TYPED_NOTE); what would let it be rendered from data.
TYPED = {
    "docs/reports/latency.md": "outside its block: the Intel AMX figures and the investigations, which keep no data",
    "docs/reports/skip_decoder.md": "outside its blocks: the Intel AMX latency (an AMX machine's run, not kept)",
}
TYPED_NOTE = "> Copied by hand"


def _render(script, data, tmp_path):
    """What ``script --render-from data`` writes (to its report flag's file) or prints."""
    script, _, report_flag = script.partition(" ")
    command = [sys.executable, str(REPO / script), "--render-from", str(data)]
    if not report_flag:
        return subprocess.run(command, check=True, cwd=tmp_path, capture_output=True, text=True).stdout
    out = tmp_path / "report.md"
    subprocess.run([*command, report_flag, str(out)], check=True, cwd=tmp_path, capture_output=True)
    return out.read_text()


@pytest.mark.parametrize(("report", "data", "script", "block"), REPORTS, ids=[r[1] for r in REPORTS])
def test_rendering_a_reports_data_again_gives_the_committed_report(report, data, script, block, tmp_path):
    text = (REPO / report).read_text()
    committed = text if block is None else generated_block(text, block)
    assert committed is not None, f"{report} has no block {block}"
    assert _render(script, DATA / data, tmp_path) == committed


@pytest.mark.parametrize(("report", "data", "script", "block"), REPORTS, ids=[r[1] for r in REPORTS])
def test_a_figure_changed_in_the_data_shows_in_the_rendered_report(report, data, script, block, tmp_path):
    """The check above can fail: one score moved in the data is a different report."""
    values = json.loads((DATA / data).read_text())
    if "arms" in values:  # the pruning ablation
        values["arms"]["L1 pruning + fine-tune"]["ground_iou_mean"] += 0.01
    elif "evaluations" in values:  # experiments/camvid.sh's CamVid runs: Table 2
        values["evaluations"]["enet"]["best_keras"]["ground_iou"] += 0.01
    elif "exports" in values:  # the paper's tables: Table 3's profile
        values["profile"][0]["p50_ms"] += 1
    elif "load" in values and "means" in values:  # NNCF's int8 against the TFLite int8 file
        values["means"][next(iter(values["means"]))] += 1
    elif "means" in values:  # the export's graph rewrites
        means = values["means"][next(iter(values["means"]))]
        means[next(iter(means))] += 1
    elif "medians" in values:  # the decoder and encoder cuts, LR-ASPP's hard-swish
        medians = values["medians"][next(iter(values["medians"]))]
        medians[next(name for name in medians if name != "enet fp32")] += 1
    elif "entries" in values:  # the zoo's Pareto front
        values["entries"][0]["ground_iou"] += 0.01
    elif "video" in values and "versions" in values:  # the stream on LiteRT against OpenVINO
        values["rows"][0]["end_to_end_fps"] += 1
    elif "versions" in values:  # LiteRT against OpenVINO, the peers' harness
        values["rows"][0]["mean_ms"] += 1
    elif isinstance(values.get("models"), list) and "total_bytes" in values["models"][0]:  # activations by scale
        values["models"][1]["total_bytes"] += 1e6
    elif "seeds" in values and "runs" in values:  # the two decoders over seeds
        values["runs"][0]["ground_iou"] += 0.01
    elif "slam_alone" in values:  # segmentation beside SLAM
        values["slam_alone"]["fps"] += 1
    elif "rounds" in values and "amx" in values:  # latency at a camera's pace
        values["rows"][0]["p50_ms"]["back to back"] += 1
    elif "decoders" in values:  # the matmul share
        values["decoders"][next(iter(values["decoders"]))]["conv_share"] += 0.01
    elif "sections" in values:  # where the time goes, section by section
        values["sections"][next(iter(values["sections"]))]["fp32"] += 1
    elif "processes" in values and "costs" in values["processes"][0]:  # one convolution, int8 against fp32
        costs = values["processes"][0]["costs"]
        costs[next(iter(costs))]["int8"] += 1
    elif "processes" in values:  # latency against ENet
        values["processes"][0]["ratios"]["1"]["navseg64_fp32"] += 0.01
    elif "amx" in values:  # the decoder comparison
        values["rows"][0]["ground_iou"] += 0.01
    elif "baseline" in values:  # the corruption benchmark
        next(iter(values["results"].values()))["clean"]["ground_iou"] -= 0.01
    elif "cells" in values:  # an adaptation curve
        values["cells"][0]["ground_iou"] += 0.01
    elif "results" in values:  # confidence
        next(iter(values["results"].values()))["mean_iou"] += 0.01
    elif "panels" in values:  # the transfer curve
        next(iter(next(iter(values["panels"].values())).values()))["10"][0] += 0.01
    elif "scores" in values:  # label-free adaptation
        values["scores"]["label-free"]["ground_iou"]["dhcn_indoor"] += 0.01
    elif "targets" in values.get("report", {}):  # the soak
        values["report"]["latency_ms"]["p99"] += 1
    elif "geometry" in values.get("report", {}):  # the scan
        values["report"]["geometry"][0]["range_error_max"] += 0.01
    elif "report" in values:  # the stream
        values["report"]["models"][0]["model_only_fps"] += 1
    else:  # bag I/O rows: model, ms alone, ...
        values["rows"][0][1] += 1
    moved = tmp_path / data
    moved.write_text(json.dumps(values))
    text = (REPO / report).read_text()
    committed = text if block is None else generated_block(text, block)
    assert _render(script, moved, tmp_path) != committed


def test_a_block_is_replaced_between_its_markers_and_a_missing_one_is_named():
    text = "intro\n<!-- generated: t -->\nold\n<!-- /generated: t -->\noutro\n"
    new = with_generated_block(text, "t", "new\n")
    assert new == "intro\n<!-- generated: t -->\nnew\n<!-- /generated: t -->\noutro\n"
    assert generated_block(new, "t") == "new\n"
    with pytest.raises(OutputError, match="generated: other"):
        with_generated_block(text, "other", "x")


def test_a_first_scratch_report_gets_its_folder_and_its_data_beside_it(tmp_path):
    # experiments/camvid.sh's first report under runs/docs/reports/, a folder nothing had made yet
    page = tmp_path / "runs" / "docs" / "reports" / "results.md"
    data_path = publish_report(page, "# page\n", {"score": 0.5})
    assert page.read_text() == "# page\n"
    assert data_path == page.parent / "data" / "results.json" and json.loads(data_path.read_text()) == {"score": 0.5}


def test_a_reports_data_keeps_each_innermost_object_on_one_line_and_reads_back_equal():
    data = {"rows": [{"run": "enet", "ms": 9.18}, {"run": "navseg", "ms": 4.35}], "seeds": [0, 1], "7": {"a": {}}}
    text = compact_json(data)
    assert json.loads(text) == data
    assert text.splitlines() == ['{', '  "rows": [', '    {"run": "enet", "ms": 9.18},', '    {"run": "navseg", "ms": 4.35}',
                                 '  ],', '  "seeds": [0, 1],', '  "7": {', '    "a": {}', '  }', '}']


def test_render_from_is_refused_in_one_line_without_a_page_or_with_a_missing_file(tmp_path):
    for args, fragment in ((["--render-from", str(DATA / "scan.json")], "--render-from needs --report"),
                           (["--render-from", str(tmp_path / "gone.json"), "--report", str(tmp_path / "p.md")],
                            "gone.json: no such file")):
        done = subprocess.run([sys.executable, str(REPO / "bench" / "scan.py"), *args], cwd=tmp_path,
                              capture_output=True, text=True)
        assert done.returncode == 2 and fragment in done.stderr.strip().splitlines()[-1], done.stderr
        assert not (tmp_path / "p.md").exists()


def _tables_outside_generated_blocks(page, text):
    for _, _, _, block in (r for r in REPORTS if r[0] == page and r[3]):
        text = text.replace(generated_block(text, block), "")
    return [line for line in text.splitlines() if line.startswith("|")]


@pytest.mark.parametrize("page", sorted(p.relative_to(REPO).as_posix() for p in (REPO / "docs" / "reports").glob("*.md")))
def test_every_report_table_is_rendered_from_kept_data_or_its_page_says_it_was_copied_by_hand(page):
    whole = {r[0] for r in REPORTS if r[3] is None} | FROM_THE_ZOO
    text = (REPO / page).read_text()
    if page in whole:
        assert page not in TYPED, f"{page} is rendered: take it off TYPED"
        return
    typed = _tables_outside_generated_blocks(page, text)
    if page not in TYPED:
        assert not typed, (f"{page}: {len(typed)} table rows no run's data renders; render them from kept data "
                           f"(core/outputs.publish_report) or list the page in TYPED with {TYPED_NOTE!r} under its title")
        return
    assert typed, f"{page} has no copied table left: take it off TYPED"
    assert any(line.startswith(TYPED_NOTE) for line in text.splitlines()[:4]), f"{page}: no {TYPED_NOTE!r} under its title"


def _how_made(page):
    if page not in TYPED:
        return "rendered from data"
    return "partly rendered" if any(r[0] == page for r in REPORTS) else "copied by hand"


def test_the_docs_index_says_which_reports_are_rendered_and_which_copied():
    index = (REPO / "docs" / "README.md").read_text()
    listed = set()
    for row in (line for line in index.splitlines() if line.startswith("| [")):
        pages = [f"docs/{link}" for link in re.findall(r"\]\((reports/[a-z0-9_]+\.md)\)", row)]
        if not pages:  # a guide
            continue
        listed.update(pages)
        says = row.rstrip(" |").rsplit("|", 1)[1].strip()
        want = {_how_made(p) for p in pages}
        assert len(want) == 1 and says == want.pop(), f"docs/README.md's row for {', '.join(pages)} says {says!r}"
    missing = {p.relative_to(REPO).as_posix() for p in (REPO / "docs" / "reports").glob("*.md")} - listed
    assert not missing, f"docs/README.md lists no row for {sorted(missing)}"


@pytest.mark.parametrize("script", ["bench/latency.py", "bench/paced_latency.py", "bench/corun.py", "bench/runtimes.py",
                                    "bench/pareto.py --zoo saved_models", "experiments/investigations/decoder_cut.py",
                                    "experiments/investigations/export_graph.py", "experiments/investigations/hard_swish.py",
                                    "experiments/investigations/int8_kernels.py", "experiments/investigations/stage_latency.py",
                                    "experiments/investigations/matmul_ceiling.py", "experiments/investigations/openvino_int8.py",
                                    "experiments/decoder_compare.py --models a.keras --data camvid:x",
                                    "bench/stream_runtimes.py", "experiments/investigations/peers_latency.py", "experiments/decoder_seeds.py",
                                    "experiments/prune_ablation.py",
                                    "experiments/investigations/activations_by_scale.py a.tflite"])
def test_a_publish_target_without_its_block_is_refused_in_one_line_before_any_work(script, tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# a page without the block\n")
    script, *rest = script.split()
    done = subprocess.run([sys.executable, str(REPO / script), *rest, "--publish", f"{page}#table"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    last = done.stderr.strip().splitlines()[-1]
    assert done.returncode == 2 and "<!-- generated: NAME -->" in last and str(page) in last, done.stderr
    assert page.read_text() == "# a page without the block\n"
