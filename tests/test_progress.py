"""The progress display: tqdm on a terminal, whole lines without carriage returns in a log."""

import io
import re

from torch_rwpo.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_log_gets_whole_lines_with_rate_and_eta():
    log = io.StringIO()
    with Progress(50, file=log, interval=0.0) as progress:
        for done in range(1, 51):
            progress.update(done)
    text = log.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert len(lines) == 50
    assert re.fullmatch(r"RWPO: 50/50 iterations \(100%\) in \d\d:\d\d, .*it/s, ETA 00:00",
                        lines[-1]), lines[-1]
    assert all("it/s" in line and "ETA" in line for line in lines[1:])


def test_a_log_is_quiet_between_intervals():
    log = io.StringIO()
    with Progress(100, file=log, interval=float("inf")) as progress:
        for done in range(1, 101):
            progress.update(done)
    # the first line, then nothing until the last
    assert [line.split(" iterations")[0] for line in log.getvalue().splitlines()] == [
        "RWPO: 1/100", "RWPO: 100/100"]


def test_a_run_that_stops_early_says_where_it_stopped():
    log = io.StringIO()
    with Progress(100, file=log, interval=float("inf")) as progress:
        for done in range(1, 31):
            progress.update(done)
    assert log.getvalue().splitlines()[-1].startswith("RWPO: 30/100 iterations (30%)")


def test_a_resumed_run_counts_from_where_it_was():
    log = io.StringIO()
    with Progress(10, initial=6, file=log, interval=0.0) as progress:
        for done in range(7, 11):
            progress.update(done)
    assert log.getvalue().splitlines()[0].startswith("RWPO: 7/10 iterations (70%)")


def test_nothing_is_drawn_before_the_first_update():
    for stream in (io.StringIO(), Terminal()):
        Progress(10, file=stream).close()
        assert stream.getvalue() == ""


def test_a_terminal_gets_a_tqdm_bar():
    term = Terminal()
    with Progress(20, file=term) as progress:
        for done in range(1, 21):
            progress.update(done)
    text = term.getvalue()
    assert "\r" in text  # redrawn in place
    assert "20/20" in text and "it/s" in text and "100%" in text
