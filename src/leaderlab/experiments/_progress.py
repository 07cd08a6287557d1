"""Progress on stderr: counts, rate, ETA.

On a terminal, one bar redrawn in place. Elsewhere (a log file, CI, ``nohup``), one line every
``LOG_INTERVAL`` seconds, so a long run is never silent between its first and last lines.
Nothing when quiet.
"""

import sys
import threading
import time

__all__ = ["Progress", "RunProgress", "format_duration", "say"]

#: Seconds between progress lines when stderr is not a terminal.
LOG_INTERVAL = 20.0


def say(text, *, quiet=False, stream=None):
    """One line ``leaderlab: text`` on stderr (or ``stream``), unless quiet."""
    if not quiet:
        print(f"leaderlab: {text}", file=sys.stderr if stream is None else stream, flush=True)


def format_duration(seconds):
    """``3725.0 -> '1h 02m'``, ``75 -> '1m 15s'``, ``4.2 -> '4.2s'``."""
    if seconds != seconds or seconds == float("inf"):
        return "?"
    seconds = max(0.0, float(seconds))
    if seconds < 10:
        return f"{seconds:.1f}s"
    s = int(round(seconds))
    d, s = divmod(s, 86400)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    if d:
        return f"{d}d {h:02d}h"
    if h:
        return f"{h}h {m:02d}m"
    if m:
        return f"{m}m {s:02d}s"
    return f"{s}s"


class Progress:
    """Progress of ``total`` tasks of which ``done`` are finished already.

    ``update(n)`` adds n finished tasks; the bar is redrawn at most every ``interval`` seconds.
    The rate is this session's tasks (those finished since, not the ``done`` before) over this
    session's wall time, from ``start`` (a time of ``clock``; default: now).

    >>> import io
    >>> out, now = io.StringIO(), [100.0]
    >>> bar = Progress(10, 4, stream=out, clock=lambda: now[0], start=90.0, log_interval=20)
    >>> now[0] = 130.0
    >>> bar.update(2)
    >>> print(out.getvalue(), end='')
    leaderlab: 6/10 tasks (60.0%), 0.05/s, ETA 1m 20s
    """

    def __init__(self, total, done=0, *, quiet=False, stream=None, interval=0.2, label="tasks",
                 log_interval=LOG_INTERVAL, clock=time.perf_counter, ticker=False, eta=None, start=None):
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", lambda: False)
        try:
            tty = bool(isatty())
        except (ValueError, OSError):
            tty = False
        self.enabled = not quiet and tty
        self.logging = not quiet and not tty
        self.log_interval = float(log_interval)
        self.clock = clock
        self.total = int(total)
        self.done = int(done)
        self.start_done = int(done)
        self.label = label
        self.interval = interval
        self.t0 = clock() if start is None else float(start)
        self._last = 0.0
        self._last_log = clock()
        self._width = 0
        self._lock = threading.Lock()
        # A function giving the seconds left from measured costs (None: not known yet); without
        # one, the ETA is the tasks left over this session's rate.
        self.eta = eta
        self._stop = None
        if ticker and self.logging and self.done < self.total:
            # A line every log_interval even while no task finishes (workers starting, compiling,
            # or a task that runs for minutes): a log is never silent for longer.
            self._stop = threading.Event()
            threading.Thread(target=self._tick, daemon=True, name="leaderlab-progress").start()

    def _tick(self):
        while not self._stop.wait(min(1.0, self.log_interval)):
            now = self.clock()
            with self._lock:
                if now - self._last_log >= self.log_interval and self.done < self.total:
                    self._last_log = now
                    self._log(now)

    def _log(self, now):
        if self.done > self.start_done:
            rate = self._rate_eta()
        else:
            rate = f"none finished yet in this session ({format_duration(now - self.t0)} so far)"
        self.stream.write(f"leaderlab: {self.done}/{self.total} {self.label} "
                          f"({100 * self.done / max(self.total, 1):.1f}%), {rate}\n")
        self.stream.flush()

    def line(self):
        elapsed = self.clock() - self.t0
        new = self.done - self.start_done
        rate = new / elapsed if elapsed > 0 else 0.0
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(frac * 24)
        return (f"[{bar:<24}] {self.done}/{self.total} {self.label} {100 * frac:5.1f}%  "
                f"{rate:.2f}/s  {self._eta(rate)}")

    def update(self, n=1, *, force=False):
        if self.logging:
            with self._lock:
                self.done += n
                now = self.clock()
                if now - self._last_log >= self.log_interval and self.done < self.total:
                    self._last_log = now
                    self._log(now)
            return
        self.done += n
        if not self.enabled:
            return
        now = self.clock()
        if force or now - self._last >= self.interval or self.done >= self.total:
            self._last = now
            text = self.line()
            pad = max(0, self._width - len(text))
            self._width = len(text)
            self.stream.write("\r" + text + " " * pad)
            self.stream.flush()

    def _eta(self, rate):
        if self.eta is not None:
            left = self.eta()
            return "ETA once the first tasks are timed" if left is None else f"ETA {format_duration(left)}"
        return f"ETA {format_duration((self.total - self.done) / rate if rate > 0 else float('nan'))}"

    def _rate_eta(self):
        elapsed = self.clock() - self.t0
        new = self.done - self.start_done
        rate = new / elapsed if elapsed > 0 else 0.0
        return f"{rate:.3g}/s, {self._eta(rate)}"

    def close(self):
        if self._stop is not None:
            self._stop.set()
        if self.enabled and self._width:
            self.update(0, force=True)
            self.stream.write("\n")
            self.stream.flush()


class RunProgress:
    """Progress of one long run, as ``simulate(..., progress=RunProgress(...))`` calls it
    between chunks of steps: a line ``leaderlab: simulating: ...`` (simulated time of the budget,
    steps per second, the time left at most) every ``log_interval`` seconds of ``clock``, on
    a terminal or not; nothing when quiet or before the first interval has passed.

    >>> import io
    >>> out, now = io.StringIO(), [0.0]
    >>> tell = RunProgress(1e-3, stream=out, clock=lambda: now[0])
    >>> now[0] = 25.0
    >>> tell(50_000, 2_000_000)
    >>> print(out.getvalue(), end='')
    leaderlab: simulating: 50 s of 2000 s simulated (2.5%), 2e+03 steps/s, at most 16m 15s left
    """

    def __init__(self, dt, *, quiet=False, stream=None, log_interval=LOG_INTERVAL, clock=time.perf_counter):
        self.dt = float(dt)
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.log_interval = float(log_interval)
        self.clock = clock
        self.t0 = self._last = clock()
        self.lines = 0

    def __call__(self, steps, max_steps):
        now = self.clock()
        if self.quiet or now - self._last < self.log_interval:
            return
        self._last = now
        rate = steps / (now - self.t0) if now > self.t0 else 0.0
        left = (max_steps - steps) / rate if rate > 0 else float("nan")
        self.stream.write(f"leaderlab: simulating: {steps * self.dt:.4g} s of {max_steps * self.dt:.4g} s "
                          f"simulated ({100 * steps / max(max_steps, 1):.1f}%), {rate:.3g} steps/s, "
                          f"at most {format_duration(left)} left\n")
        self.stream.flush()
        self.lines += 1


class Heartbeat:
    """Context: a line on stderr when the work starts, then every ``interval`` seconds while it
    runs (with ``status``, which the caller may update), and when it ends; for steps that report
    no counts of their own (the report, an animation). Nothing when quiet.

    >>> import io
    >>> out = io.StringIO()
    >>> with Heartbeat("building the report", stream=out, interval=60) as beat:
    ...     beat.status = "figures"
    >>> out.getvalue().splitlines()[0]
    'leaderlab: building the report'
    """

    def __init__(self, what, *, quiet=False, stream=None, interval=15.0):
        self.what = what
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.interval = float(interval)
        self.status = ""
        self._done = None
        self._thread = None

    def _line(self, text):
        say(text, quiet=self.quiet, stream=self.stream)

    def _beat(self):
        t0 = time.monotonic()
        while not self._done.wait(self.interval):
            status = f": {self.status}" if self.status else ""
            self._line(f"{self.what}{status} ({format_duration(time.monotonic() - t0)} so far)")

    def __enter__(self):
        import threading

        self._t0 = time.monotonic()
        self._line(self.what)
        if not self.quiet:
            self._done = threading.Event()
            self._thread = threading.Thread(target=self._beat, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, exc_type, *exc):
        if self._thread is not None:
            self._done.set()
            self._thread.join()
        if exc_type is None:
            self._line(f"{self.what}: done in {format_duration(time.monotonic() - self._t0)}")
        return False
