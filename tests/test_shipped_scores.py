"""Every shipped int8 model still scores what its card says: each card's int8 row re-measured by the
evaluation the card names (each val split at its labels' resolution), within 0.002: ground IoU per
domain, or on CamVid alone all five of Table 2's columns.

Swapping a model file, or a change in the runtime, the preprocessing, the label mapping or the
scoring that moves a result, fails here. Needs the datasets in ../shared (skipped without them)."""

import pytest
from conftest import CAMVID, REPO, SHARED, require

from navseg_keras.evaluate import rescore
from navseg_keras.lite.zoo import CAMVID_COLUMNS, GENERAL_COLUMNS, card_scores, differences

ZOO = REPO / "saved_models"
CARDS = sorted(p for p in ZOO.glob("*.md") if p.name != "README.md")


def test_every_shipped_model_has_a_card_with_an_int8_row():
    assert len(CARDS) == 15
    for card in CARDS:
        kind, scores = card_scores(card)
        assert (ZOO / f"{card.stem}_int8.tflite").is_file(), card
        expected = {f"camvid:{key}" for key in CAMVID_COLUMNS.values()} if kind == "camvid" else \
            set(GENERAL_COLUMNS.values())
        assert set(scores) == expected, card


@pytest.mark.slow
@pytest.mark.parametrize("card", CARDS, ids=[card.stem for card in CARDS])
def test_the_shipped_int8_model_scores_what_its_card_says(card):
    require(CAMVID)
    require(SHARED / "datasets" / "dhcn_indoor")
    kind, stated = card_scores(card)
    measured = rescore(ZOO / f"{card.stem}_int8.tflite", kind, REPO, SHARED)
    assert not differences(stated, measured), (card.name, differences(stated, measured))
