"""Progress of long work (evaluation, export's calibration and verification, frame selection, the
robustness benchmark): a tqdm bar on a terminal, nothing when stderr is piped or captured (a log, CI)."""


def progress(iterable, what, total=None, unit="frame"):
    """``iterable``, with a bar named ``what`` on stderr while stderr is a terminal."""
    from tqdm import tqdm

    return tqdm(iterable, desc=what, total=total, unit=unit, leave=False, disable=None, dynamic_ncols=True)
