"""What every room stands on: user errors, text files and sizes read one way, checked outputs,
label groupings, dataset layouts, the synthetic scenes, results keyed by content, progress, the
machine a measurement ran on, and silencing C++ log lines."""
