"""Every shipped int8 model still scores what saved_models/zoo.yaml (and so its card) says: each
entry's int8 scores re-measured by the evaluation the entry names (each val split at its labels'
resolution), within 0.002: ground IoU per domain, or on CamVid alone all five of Table 2's columns (and
a CamVid card's ground IoU on the general mix's other val splits, where it states them).

Swapping a model file, or a change in the runtime, the preprocessing, the label mapping or the
scoring that moves a result, fails here. Needs the datasets in ../shared (skipped without them)."""

import pytest
from conftest import CAMVID, REPO, SHARED, require

from navseg_keras.evaluate import rescore
from navseg_keras.lite.zoo.catalog import card_scores, differences, load_zoo, other_scores

ZOO = load_zoo(REPO / "saved_models")


@pytest.mark.slow
@pytest.mark.parametrize("model", ZOO.models, ids=[model.name for model in ZOO.models])
def test_the_shipped_int8_model_scores_what_its_card_says(model):
    require(CAMVID)
    require(SHARED / "datasets" / "dhcn_indoor")
    kind, stated = card_scores(model)
    measured = rescore(REPO / "saved_models" / model.int8_file(), kind, REPO, SHARED)
    assert not differences(stated, measured), (model.name, differences(stated, measured))
    if others := other_scores(model):  # a CamVid card's scores on the general mix's other val splits
        measured = rescore(REPO / "saved_models" / model.int8_file(), "general", REPO, SHARED)
        assert not differences(others, measured), (model.name, differences(others, measured))
