"""A worker thread that always works on the newest item: what a live view or a publisher needs
so that a slow consumer never holds the segmentation back."""

import threading


class NewestWorker:
    """Runs ``work(*item)`` in its own thread on the newest item offered.

    :meth:`offer` never waits: an item offered while another still waits replaces it, counted in
    ``dropped``. :meth:`close` lets the waiting item run, then stops the thread.
    """

    def __init__(self, work):
        self.work, self.dropped = work, 0
        self._pending, self._ready, self._stop = None, threading.Condition(), False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def offer(self, *item):
        with self._ready:
            if self._pending is not None:
                self.dropped += 1
            self._pending = item
            self._ready.notify()

    def _run(self):
        while True:
            with self._ready:
                while self._pending is None and not self._stop:
                    self._ready.wait()
                if self._pending is None:
                    return
                item, self._pending = self._pending, None
            self.work(*item)

    def close(self, timeout=10):
        with self._ready:
            self._stop = True
            self._ready.notify()
        self._thread.join(timeout=timeout)
