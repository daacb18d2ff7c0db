"""Training curves from run folders' log.csv files."""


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
