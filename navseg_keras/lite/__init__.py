"""The TensorFlow-free half: what a board installs (LiteRT, numpy and OpenCV only).

Runtime and predictor interface, the one preprocessing definition, dataset layouts and labels,
the synthetic scenes, scores, evaluation, the free-space boundary, video streams, overlays and
AMX control. Nothing here imports TensorFlow, Keras or another room of the package
(``tests/lite/test_layout.py`` checks it); the TensorFlow half builds on this one, never the reverse.
"""
