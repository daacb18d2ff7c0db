"""The tf.data input pipeline for training (decode, resize, augment, batch, prefetch).

Dataset layouts, labels and the synthetic scenes are TensorFlow-free and live in
:mod:`navseg_keras.lite` (``datasets``, ``labels``, ``synthetic``), since a board evaluates on them too.
"""
