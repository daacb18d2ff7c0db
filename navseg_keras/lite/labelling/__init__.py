"""Labels for a new site: which frames to label (selection), labelling tools' formats and back
(annotations), and labels without a labeller (pseudo-labels and their guard)."""
