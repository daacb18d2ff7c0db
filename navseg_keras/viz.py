"""Overlays and plots: masks drawn over frames, training curves."""

from pathlib import Path

import cv2
import numpy as np

GROUND_RGB = np.array([40, 220, 90], np.float32)
MISSED_RGB = np.array([240, 60, 40], np.float32)  # ground the model missed
FALSE_RGB = np.array([250, 200, 0], np.float32)  # predicted ground that is not ground


def overlay(image_rgb, predicted, labels=None, alpha=0.45):
    """Colours predicted ground green over an RGB image (uint8 or float in [0, 1]).

    With ``labels`` the errors are coloured too: missed ground red, false ground yellow.
    """
    image = np.asarray(image_rgb, np.float32)
    if image.max() <= 1.0:
        image = image * 255.0
    out = image.copy()
    predicted = np.asarray(predicted).astype(bool)
    colours = [(predicted, GROUND_RGB)]
    if labels is not None:
        labels = np.asarray(labels)
        colours = [(predicted & (labels == 1), GROUND_RGB), (~predicted & (labels == 1), MISSED_RGB),
                   (predicted & (labels == 0), FALSE_RGB)]
    for where, colour in colours:
        out[where] = out[where] * (1 - alpha) + colour * alpha
    return np.clip(out, 0, 255).astype(np.uint8)


def save_overlay(path, image_rgb, predicted, labels=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(overlay(image_rgb, predicted, labels), cv2.COLOR_RGB2BGR))


def plot_training_curves(csv_paths, out_path, metric="val_ground_iou"):
    """Plots loss and ``metric`` per epoch for one or more runs' log.csv files."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for label, path in csv_paths.items():
        with open(path, newline="") as handle:
            rows = list(csv.DictReader(handle))
        epochs = [int(r["epoch"]) + 1 for r in rows]
        axes[0].plot(epochs, [float(r["loss"]) for r in rows], label=f"{label} train")
        if "val_loss" in rows[0]:
            axes[0].plot(epochs, [float(r["val_loss"]) for r in rows], "--", label=f"{label} val")
        axes[1].plot(epochs, [float(r[metric]) for r in rows], label=label)
    axes[0].set(xlabel="epoch", ylabel="loss", title="loss")
    axes[1].set(xlabel="epoch", ylabel=metric, title=metric)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
