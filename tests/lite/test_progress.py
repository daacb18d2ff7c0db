"""Long work shows a bar on a terminal and writes nothing when stderr is piped (a log, CI)."""

import io
import sys

from navseg_keras.lite.core.progress import progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_bar_on_a_terminal_and_nothing_when_piped(monkeypatch):
    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        assert list(progress(range(5), "scoring split 'val'")) == list(range(5))
        assert ("scoring split 'val'" in stream.getvalue()) == shown, stream.getvalue()
        assert ("0/5" in stream.getvalue()) == shown  # its total, then cleared (leave=False)
