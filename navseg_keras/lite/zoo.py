"""The shipped models' cards as data: which scores a card states and by which evaluation, and that
evaluation rerun on a file. The ship step (experiments/ship.py) and the re-scoring test use it.

A card states its int8 ``.tflite`` file's ground IoU either on CamVid val alone (the paper's
Table 2 columns) or on the general mix's three val splits (CamVid, LUMS campus, DHCN indoor), each
scored at its labels' resolution; ``navseg_keras.evaluate.rescore`` reruns that evaluation.
"""

import re
from pathlib import Path

from navseg_keras.lite.errors import UserError

TOLERANCE = 0.002  # ground IoU a re-measured score may move from its card (runtimes and CPUs round apart)
# a general card's columns, by the dataset names the general mix's evaluation reports
GENERAL_COLUMNS = {"CamVid": "camvid", "LUMS campus": "lums_campus", "DHCN indoor": "dhcn_indoor"}
CAMVID_COLUMNS = {"recall": "recall", "precision": "precision", "accuracy": "accuracy", "ground IoU": "ground_iou",
                  "mean IoU": "mean_iou"}
INT8_ROW = "| int8 `.tflite` |"


def card_scores(card):
    """``(kind, scores)`` of the card's int8 ``.tflite`` row: ``kind`` ``"camvid"`` (CamVid val alone:
    ``{"camvid:recall": ..., "camvid:ground_iou": ...}``, Table 2's five columns) or ``"general"``
    (``{dataset: ground IoU}`` on the three domains' val splits)."""
    lines = Path(card).read_text(encoding="utf-8").splitlines()
    header = next((line for line in lines if line.startswith("| file |")), None)
    row = next((line for line in lines if line.startswith(INT8_ROW)), None)
    if header is None or row is None:
        raise UserError(f"{card}: no validation table with an int8 `.tflite` row; a card states what its file scores")
    names = [cell.strip() for cell in header.strip("|").split("|")]
    values = [cell.strip() for cell in row.strip("|").split("|")]
    if "ground IoU" in names:  # Table 2's columns: every one is checked (two models may share a ground IoU)
        return "camvid", {f"camvid:{key}": float(values[names.index(column)])
                          for column, key in CAMVID_COLUMNS.items()}
    scores = {GENERAL_COLUMNS[re.sub(r" \(\d+\)$", "", name)]: float(value)
              for name, value in zip(names, values, strict=True) if re.sub(r" \(\d+\)$", "", name) in GENERAL_COLUMNS}
    if set(scores) != set(GENERAL_COLUMNS.values()):
        raise UserError(f"{card}: its table names {names[1:]}; expected ground IoU, or {', '.join(GENERAL_COLUMNS)}")
    return "general", scores


def evaluation_args(kind, repo, shared):
    """``navseg evaluate``'s data arguments for a card of ``kind``."""
    if kind == "camvid":
        return ["--data", f"camvid:{Path(shared) / 'datasets' / 'camvid'}"]
    return ["--datasets-from", str(Path(repo) / "configs" / "general_data.yaml")]


def differences(stated, measured):
    """``[(dataset, stated, measured)]`` where they differ by more than :data:`TOLERANCE`."""
    return [(name, value, measured.get(name)) for name, value in stated.items()
            if measured.get(name) is None or abs(measured[name] - value) > TOLERANCE]
