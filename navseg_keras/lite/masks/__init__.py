"""Reading a ground mask: the free-space boundary a planner takes from it, how far to trust it
(confidence and its calibration), and the mask drawn over its frame."""
