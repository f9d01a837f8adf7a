"""The progress bar shows on a terminal only, with its counts, and never on a pipe."""

import io

from pvs_verify.runtime.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_on_a_terminal_shows_counts_label_and_rate():
    stream = Terminal()
    bar = Progress(unit="scenario", stream=stream)
    for i in range(4):
        bar(i + 1, 4, f"run {i}")
    bar.done()
    text = stream.getvalue()
    assert "4/4" in text and "run 3" in text and "scenario/s" in text
    assert text.rstrip().endswith("s") and "done in" in text


def test_progress_on_a_pipe_writes_nothing():
    stream = io.StringIO()
    bar = Progress(stream=stream)
    bar(1, 2, "x")
    bar.done()
    assert stream.getvalue() == ""
