"""Progress of a long job (a sweep's runs, a training's iterations) that reads well where
it is written: tqdm's bar on a terminal; elsewhere (CI, `nohup`, a Slurm log, `> log`) one
plain line every LOG_EVERY_S seconds or tenth of the job (the first with work done after
FIRST_LINE_S, which shows the job under way and its rate), and one at its end, instead of
hundreds of carriage-return updates in a single line."""

import sys
import time

LOG_EVERY_S = 10.0
FIRST_LINE_S = 2.0


def progress_bar(total, desc, unit, disable=False, stream=None):
    """A tqdm bar on a terminal, a LogProgress elsewhere; both take update(n),
    set_postfix(...), write(line) and close(), and count in `n`."""
    stream = stream or sys.stderr
    if not disable and stream.isatty():
        from tqdm import tqdm
        return tqdm(total=total, desc=desc, unit=unit, file=stream)
    return LogProgress(total, desc, unit, disable, stream)


class LogProgress:
    """Plain lines: 'sweep: 12/40 runs, failed=1, 2.31 runs/s, ~12 s left'."""

    def __init__(self, total, desc, unit, disable=False, stream=None):
        self.total, self.desc, self.unit, self.disable = total, desc, unit, disable
        self.stream = stream or sys.stderr
        self.n, self.postfix = 0, {}
        self.started = self.last_line = time.monotonic()
        self.last_n = 0  # the count of the last line: 0 until a line shows work done
        self.step = max(1, total // 10) if total else 1

    def update(self, n=1):
        self.n += n
        now = time.monotonic()
        every = LOG_EVERY_S if self.last_n or not self.n else FIRST_LINE_S
        if self.n - self.last_n >= self.step or now - self.last_line >= every:
            self._line(now)

    def set_postfix(self, ordered_dict=None, refresh=True, **values):
        self.postfix.update(ordered_dict or {}, **values)

    def write(self, line):
        if not self.disable:
            print(line, file=self.stream, flush=True)

    def close(self):
        if self.n != self.last_n or not self.n:
            self._line(time.monotonic())
        self.disable = True  # a second close says nothing

    def _line(self, now):
        self.last_line, self.last_n = now, self.n
        elapsed = now - self.started
        rate = self.n / elapsed if elapsed > 0 else 0.0
        parts = [f'{self.desc}: {self.n}/{self.total} {self.unit}s']
        parts += [f'{key}={value}' for key, value in self.postfix.items()]
        parts.append(f'{rate:.2f} {self.unit}s/s')
        if rate > 0 and self.total:
            parts.append(f'~{(self.total - self.n) / rate:.0f} s left')
        self.write(', '.join(parts))
