"""Progress on stderr: redrawn in place on a terminal, whole lines in a log file or a pipe."""

import io

from cybhand_drake.progress import RunProgress, progress_bar


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_a_bar_in_a_log_writes_a_whole_line_at_every_tenth_and_no_carriage_return():
    log = io.StringIO()
    with progress_bar(total=50, desc="patterns", unit="task", file=log, mininterval=0, miniters=1) as bar:
        for _ in range(50):
            bar.update()
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    assert [line.split("|")[0] for line in text.splitlines()] == [f"patterns: {p:3d}%" for p in range(0, 101, 10)]


def test_a_bar_in_a_log_stopped_early_ends_with_where_it_stopped():
    log = io.StringIO()
    for epoch in progress_bar(range(40), desc="training", unit="epoch", file=log, mininterval=0, miniters=1):
        if epoch == 6:
            break
    lines = log.getvalue().splitlines()
    assert [line.split("|")[0] for line in lines] == ["training:   0%", "training:  10%", "training:  15%"]
    assert "| 6/40 [" in lines[-1]


def test_a_bar_on_a_terminal_is_redrawn_in_place_and_ends_its_line():
    terminal = Terminal()
    with progress_bar(total=3, desc="runs", file=terminal, mininterval=0, miniters=1) as bar:
        for _ in range(3):
            bar.update()
    text = terminal.getvalue()
    assert text.startswith("\rruns:   0%") and text.count("\r") >= 4 and text.endswith("\n") and text.count("\n") == 1


def test_a_runs_progress_opens_at_its_first_check_and_ends_at_the_run_time():
    log = io.StringIO()
    with RunProgress("simulating", file=log):
        pass  # a run refused before it starts
    assert log.getvalue() == ""
    with RunProgress("simulating", file=log) as progress:
        for k in range(1, 51):
            progress(0.01 * k, 0.5)
    assert log.getvalue().splitlines()[-1] == "simulating   0.50 / 0.50 s" and "\r" not in log.getvalue()
