"""bench/soak.py for two minutes on the real video: every sample written, every delivered frame
accounted for, file descriptors and threads constant. Its latency targets are a benchmark's
(docs/guides/reliability.md), not asserted here."""

import csv
import json
import subprocess
import sys

import pytest
from conftest import REPO, SHIPPED_INT8, VIDEO, require


@pytest.mark.slow
def test_a_two_minute_soak_accounts_for_every_frame_and_keeps_its_descriptors(tmp_path):
    require(VIDEO)
    out = tmp_path / "soak"
    result = subprocess.run([sys.executable, str(REPO / "bench" / "soak.py"), "--model", str(SHIPPED_INT8),
                             "--video", str(VIDEO), "--minutes", "2", "--out", str(out)],
                            cwd=REPO, capture_output=True, text=True, timeout=400)
    rows = list(csv.DictReader(open(out / "soak.csv")))
    assert [float(row["minute"]) for row in rows] == pytest.approx([0, 1, 2], abs=0.05)
    report = json.loads((out / "soak.json").read_text())
    targets = report["targets"]
    # exit 1 means a target missed, and only the latency tail's may be (a benchmark's, on a shared host)
    missed = [name for name, target in targets.items() if not target["met"]]
    assert result.returncode == (1 if missed else 0), result.stdout + result.stderr
    assert all("latency" in name for name in missed), (missed, result.stdout)
    for name in ("frames delivered but not accounted for", "distinct fd counts after the first minute",
                 "distinct thread counts after the first minute"):
        assert targets[name]["met"], (name, targets[name], result.stdout)
    summary = report["summary"]
    assert summary["frames_read"] == report["frames_delivered"] > 0
    assert report["freespace_lines"] == summary["frames_processed"]
    assert (out / "soak.png").stat().st_size > 0


def test_the_soak_refuses_bad_numbers_in_one_line(tmp_path):
    for args, fragment in ((["--minutes", "0"], "--minutes 0"), (["--fps", "-5"], "--fps -5"),
                           (["--busy-cores", "-1"], "--busy-cores -1"), (["--threads", "0"], "--threads 0"),
                           (["--minutes", "0.5", "--interval", "60"], "no sample would be taken")):
        result = subprocess.run([sys.executable, str(REPO / "bench" / "soak.py"), *args, "--out", str(tmp_path)],
                                cwd=REPO, capture_output=True, text=True, timeout=120)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], \
            result.stdout + result.stderr
