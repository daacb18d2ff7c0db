"""The TensorFlow-free half: what a board installs (LiteRT, numpy and OpenCV only), in rooms by job.

- ``core``: user errors, text files and sizes, outputs, label groupings, dataset layouts, synthetic scenes
- ``runtime``: model files, backends (LiteRT, OpenVINO), the predictor interface and its preprocessing
- ``masks``: the free-space boundary, confidence, overlays
- ``scoring``: Table 2 scores, on a split and under corruptions
- ``video``: sources, the frame engine, sinks, ``run_stream``; ``scan``: the ground plane, LaserScan,
  OccupancyGrid; ``ros``: bags and live ROS 2 topics
- ``labelling``: frames to label, labelling-tool formats, pseudo-labels
- ``recipe``: the one typed config of every command; ``zoo``: the shipped models as data
- ``cli``: what the commands share (one-line errors, common flags)

Nothing here imports TensorFlow, Keras or another room of the package, and the rooms import each
other without a cycle (``tests/lite/test_layout.py`` checks both); the TensorFlow half builds on this
one, never the reverse.
"""
