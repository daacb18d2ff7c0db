"""Scores: the paper's Table 2 and IoU from confusion matrices and for any predictor on a dataset
split, and the same under corruptions (the robustness benchmark)."""
