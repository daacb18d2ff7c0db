"""The machine a measurement ran on, for the line every benchmark prints beside its timings."""

import os


def cpu_name():
    """The CPU's model name (/proc/cpuinfo on Linux), or ``unknown CPU``."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def machine_line():
    """``CPU NAME, N cores``: the CPU named beside every timing."""
    return f"{cpu_name()}, {len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count()} cores"
