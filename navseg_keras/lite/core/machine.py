"""The machine a measurement ran on, for the line every benchmark prints beside its timings."""

import os

# The vector units that move these networks' timings (int8 above all: XNNPACK's int8 kernels differ with each),
# as /proc/cpuinfo spells them (x86 "flags", Arm "Features"), strongest first; the line names the first of each group.
EXTENSIONS = (
    (("amx_int8", "AMX"),),
    (("avx512_vnni", "AVX-512 VNNI"), ("avx512f", "AVX-512"), ("avx_vnni", "AVX-VNNI"), ("avx2", "AVX2")),
    (("i8mm", "Arm I8MM"), ("asimddp", "Arm dot product"), ("asimd", "NEON")),
)


def _cpuinfo_field(*names):
    """The first /proc/cpuinfo line starting with one of ``names``, its value; None off Linux."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith(names):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_name():
    """The CPU's model name (/proc/cpuinfo on Linux), or ``unknown CPU``."""
    return _cpuinfo_field("model name") or "unknown CPU"


def cpu_flags():
    """The CPU's feature flags (/proc/cpuinfo's x86 "flags" or Arm "Features"), a set; empty off Linux."""
    return set((_cpuinfo_field("flags", "Features") or "").split())


def vector_extensions(flags=None):
    """The vector units of :data:`EXTENSIONS` the CPU has (:func:`cpu_flags`, or the space-separated ``flags``),
    e.g. ``["AVX-512 VNNI"]``: two CPUs of one model name can differ here, and their int8 timings with them."""
    present = cpu_flags() if flags is None else set(flags.split())
    return [next(label for flag, label in group if flag in present) for group in EXTENSIONS
            if any(flag in present for flag, _ in group)]


def machine_line():
    """``CPU NAME (VECTOR UNITS), N cores``: the CPU named beside every timing."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    units = ", ".join(vector_extensions())
    return f"{cpu_name()}{f' ({units})' if units else ''}, {cores} cores"
