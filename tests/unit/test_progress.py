"""Progress where standard error is not a terminal: plain lines, not a bar's carriage
returns; on a terminal, tqdm's bar."""

import io

from vdp_plant import progress
from vdp_plant.progress import LogProgress, progress_bar


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_log_gets_a_plain_line_every_tenth_and_at_the_end():
    log = io.StringIO()
    bar = progress_bar(40, 'sweep', 'run', stream=log)
    assert isinstance(bar, LogProgress)
    for i in range(40):
        if i == 7:
            bar.write('failed: c_mu5_lam5: diverged at t=3.1')
        bar.set_postfix(failed=int(i >= 7))
        bar.update()
    bar.close()
    lines = log.getvalue().splitlines()
    assert '\r' not in log.getvalue()
    assert lines[0].startswith('sweep: 4/40 runs, failed=0, ') and lines[0].endswith(' s left')
    assert 'failed: c_mu5_lam5: diverged at t=3.1' in lines
    assert lines[-1].startswith('sweep: 40/40 runs, failed=1, ') and 'runs/s' in lines[-1]
    assert len(lines) == 11  # ten lines, one every 4 runs, and the one written


def test_a_line_every_ten_seconds_of_a_slow_job(monkeypatch):
    clock = iter([0.0, 12.0, 13.0, 30.0, 31.0])
    monkeypatch.setattr(progress.time, 'monotonic', lambda: next(clock))
    log = io.StringIO()
    bar = LogProgress(1000, 'DPC mu=1 L=5', 'iteration', stream=log)
    bar.update(3)  # at 12 s: a line although only 3 of 1000 are done
    bar.update(2)  # at 13 s: none
    bar.update(5)  # at 30 s: a line
    assert log.getvalue().splitlines() == [
        'DPC mu=1 L=5: 3/1000 iterations, 0.25 iterations/s, ~3988 s left',
        'DPC mu=1 L=5: 10/1000 iterations, 0.33 iterations/s, ~2970 s left']


def test_the_first_line_of_a_slow_job_comes_after_two_seconds(monkeypatch):
    clock = iter([0.0, 1.5, 2.5, 3.0, 12.0, 12.6])
    monkeypatch.setattr(progress.time, 'monotonic', lambda: next(clock))
    log = io.StringIO()
    bar = LogProgress(1000, 'PIDOC mu=1 L=5', 'iteration', stream=log)
    bar.update(3)  # at 1.5 s: none
    bar.update(2)  # at 2.5 s: the first line, once 2 s have passed
    bar.update(5)  # at 3 s and 12 s (9.5 s after the line): none
    bar.update(5)
    bar.update(5)  # at 12.6 s: the next line, 10 s after the first
    assert log.getvalue().splitlines() == [
        'PIDOC mu=1 L=5: 5/1000 iterations, 2.00 iterations/s, ~498 s left',
        'PIDOC mu=1 L=5: 20/1000 iterations, 1.59 iterations/s, ~617 s left']


def test_the_first_line_waits_for_work_done(monkeypatch):
    """A job still at 0 after 2 s (a training's first phase counts no iteration) gets its
    first line once it has done some, not a '0/1000' line and then 10 s of nothing."""
    clock = iter([0.0, 2.5, 3.0])
    monkeypatch.setattr(progress.time, 'monotonic', lambda: next(clock))
    log = io.StringIO()
    bar = LogProgress(1000, 'PIDOC mu=1 L=5', 'iteration', stream=log)
    bar.update(0)  # at 2.5 s: nothing done, no line
    bar.update(2)  # at 3 s: the first line
    assert log.getvalue().splitlines() == [
        'PIDOC mu=1 L=5: 2/1000 iterations, 0.67 iterations/s, ~1497 s left']


def test_quiet_says_nothing_and_a_terminal_gets_the_bar():
    log = io.StringIO()
    bar = progress_bar(5, 'sweep', 'run', disable=True, stream=log)
    bar.update(5)
    bar.write('a line')
    bar.close()
    assert log.getvalue() == ''
    terminal = Terminal()
    bar = progress_bar(5, 'sweep', 'run', stream=terminal)
    bar.update(5)
    bar.close()
    assert type(bar).__name__ == 'tqdm' and '\r' in terminal.getvalue()
