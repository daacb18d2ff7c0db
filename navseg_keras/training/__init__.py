"""Training: config, run directory (checkpoints, state, log, lock), data setup, optimizer, the fit
loop, multi-worker training, losses, metrics, distillation and structural pruning."""
