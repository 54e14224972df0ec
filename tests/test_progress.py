"""Progress: a live bar on a terminal, a few plain lines in a log file."""

import fcntl
import io
import os
import pty
import struct
import termios

from bench.sweep.progress import Progress


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_a_log_gets_a_line_at_most_every_10_s_and_a_final_count():
    log, clock = io.StringIO(), Clock()
    p = Progress(200, 20, stream=log, clock=clock)
    statuses = ["optimal"] * 170 + ["failed", "timeout", "infeasible"] + ["optimal"] * 7
    for i, st in enumerate(statuses):
        clock.t += 0.25  # 180 rows in 45 s
        p.show(f"row {i}")
        p.record(st)
    p.close()
    p.close()  # a second close adds nothing
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue()
    progress, final = lines[:-1], lines[-1]
    assert 3 <= len(progress) <= 45 // 10  # one per 10 s of a 45 s run, none more often
    assert progress[0].startswith("trajbench: 60/200 rows")  # 40 rows = 10 s after the start
    assert final == "trajbench: finished 200/200 rows (180 this run, 2 failed) in 0m45s"


def test_a_quiet_run_prints_nothing():
    log, clock = io.StringIO(), Clock()
    p = Progress(10, 0, stream=log, enabled=False, clock=clock)
    for _ in range(10):
        clock.t += 5
        p.record("optimal")
    p.close()
    assert log.getvalue() == ""


def test_a_terminal_gets_the_live_bar():
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))  # a real size
    try:
        with os.fdopen(slave, "w", closefd=False) as tty:
            assert tty.isatty()
            p = Progress(5, 0, stream=tty)
            for i in range(5):
                p.show(f"row {i}")
                p.record("optimal")
            p.close()
            tty.flush()
        out = b""
        while True:  # everything written so far; the pty's buffer holds it
            os.set_blocking(master, False)
            try:
                chunk = os.read(master, 65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            out += chunk
    finally:
        os.close(master)
        os.close(slave)
    text = out.decode(errors="replace")
    assert "\r" in text and "5/5" in text  # tqdm redraws the bar in place
    assert "trajbench: finished" not in text


def test_the_eta_comes_from_the_rows_after_the_warm_up():
    """Two workers' first rows take 100 s (numba's compile), every later row 1 s: the first line's
    ETA is the 88 rows left at 1 s each, not 88 x 110 s / 12; before a row after the warm-up, "?"."""
    log, clock = io.StringIO(), Clock()
    p = Progress(100, 0, stream=log, clock=clock, warmup=2)
    clock.t += 100
    p.record("optimal")
    p.record("optimal")  # both warm-up rows end together, 100 s in: no line says an ETA yet
    assert log.getvalue() == "trajbench: 1/100 rows, 1m40s elapsed, ETA ? (warm-up)\n"
    for _ in range(10):
        clock.t += 1
        p.record("optimal")
    assert log.getvalue().splitlines()[-1] == "trajbench: 12/100 rows, 1m50s elapsed, ETA 1m28s"


def test_the_bar_takes_its_rate_from_the_rows_after_the_warm_up():
    clock = Clock()
    p = Progress(100, 0, stream=io.StringIO(), clock=clock, warmup=1, tty=True)
    clock.t += 60
    p.record("optimal")
    assert p._bar.format_dict["rate"] == 0  # tqdm prints "?" for the rate and the ETA
    for _ in range(4):
        clock.t += 0.5
        p.record("optimal")
    assert p._bar.format_dict["rate"] == 2.0  # rows per second since the warm-up row
    p.close()
