"""Where sweep tasks run: in this process, in worker processes, or on a Dask cluster.

Every executor runs ``fn(shared, item)`` for each item and yields ``(item, result)`` in the
order results arrive, until ``should_stop()`` is true (then queued tasks are dropped). ``fn``
must be a module-level function (it is pickled by reference) and must not depend on which worker
runs it; results are written by the caller only.

BLAS and OpenMP threads are limited to one per worker (and in serial mode too, so that every
executor computes with the same thread count and gives the same numbers).
"""

import numbers
import os
import re
import signal
import sys
import time

from .._errors import LeaderlabError

__all__ = ["EXECUTORS", "make_executor", "limit_threads", "default_workers"]

EXECUTORS = ("serial", "processes", "dask")

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

_LIMITED = False

# Seconds to wait for a dask scheduler to answer, and with no worker left before giving up.
CONNECT_TIMEOUT = 10.0
NO_WORKER_TIMEOUT = 60.0
_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ucx|ws|wss|inproc)://)?[^\s:/]+(?::\d{1,5})?/?$")


def default_workers():
    """Every core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _import_numerics():
    # Load every library that may start threads, so that threadpoolctl sees them all.
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    import sklearn.cluster  # noqa: F401

    for mod in ("leaderlab.selection", "leaderlab.dynamics._simulate"):
        try:
            __import__(mod)
        except ImportError:
            pass


def _in_worker():
    """True in a worker process (multiprocessing child or dask worker), False in the client."""
    import multiprocessing as mp

    if mp.parent_process() is not None:
        return True
    if "distributed" in sys.modules:
        try:
            sys.modules["distributed"].get_worker()
            return True
        except (ValueError, AttributeError):
            return False
    return False


def limit_threads():
    """Limit BLAS, OpenMP and numba to one thread in this process, for good: in worker
    processes only. The client process (serial runs, the estimate, help while workers start)
    limits threads only for the duration, with :class:`_LimitedThreads`."""
    global _LIMITED
    if _LIMITED or not _in_worker():
        return
    for var in THREAD_VARS:
        os.environ[var] = "1"
    _import_numerics()
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    if "numba" in sys.modules:
        try:
            sys.modules["numba"].set_num_threads(1)
        except Exception:  # pragma: no cover - numba without a threading layer
            pass
    _LIMITED = True


class _LimitedThreads:
    """Context: one BLAS/OpenMP/numba thread in this process, restored on exit (serial mode)."""

    def __enter__(self):
        from threadpoolctl import threadpool_limits

        _import_numerics()
        self._ctl = threadpool_limits(limits=1)
        self._numba = None
        if "numba" in sys.modules:
            try:
                numba = sys.modules["numba"]
                self._numba = numba.get_num_threads()
                numba.set_num_threads(1)
            except Exception:  # pragma: no cover
                self._numba = None
        return self

    def __exit__(self, *exc):
        self._ctl.restore_original_limits()
        if self._numba is not None:
            sys.modules["numba"].set_num_threads(self._numba)


class SerialExecutor:
    name = "serial"

    def __init__(self, workers=None):
        self.workers = 1

    def __enter__(self):
        self._limits = _LimitedThreads().__enter__()
        return self

    def __exit__(self, *exc):
        self._limits.__exit__(*exc)

    def run(self, fn, shared, items, should_stop=lambda: False):
        for item in items:
            if should_stop():
                return
            yield item, fn(shared, item)


class _Lookahead:
    """An iterator that can say whether it has another item (``bool``) without losing it."""

    _END = object()

    def __init__(self, items):
        self._it = iter(items)
        self._next = next(self._it, self._END)

    def __bool__(self):
        return self._next is not self._END

    def next(self):
        item, self._next = self._next, next(self._it, self._END)
        return item


# -- worker processes --------------------------------------------------------------------------
_WORKER = {}


def _die_with_parent(parent):
    """End this worker when ``parent`` (the client that started it) ends, even by SIGKILL (the
    OOM killer's): on Linux the kernel sends this process SIGKILL (``PR_SET_PDEATHSIG``), which
    reaches it inside compiled code too; elsewhere a thread polls the parent's pid every second."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        ok = libc.prctl(1, int(signal.SIGKILL), 0, 0, 0) == 0  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        ok = False
    if os.getppid() != parent:  # the parent ended before the request took effect
        os._exit(1)
    if ok:
        return
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="leaderlab-parent-watch").start()


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _signals_blocked:
    """Block Ctrl-C and SIGTERM in this thread (and so in processes it spawns, which inherit the
    mask) for the ``with`` block; where ``pthread_sigmask`` does not exist, do nothing."""

    def __enter__(self):
        self._old = (signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
                     if hasattr(signal, "pthread_sigmask") else None)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self._old)
        return False


def _init_worker(fn, shared, parent=None):
    # Ctrl-C and SIGTERM sent to the process group are the client's to handle: it stops after
    # the running tasks and then ends the workers itself (with SIGKILL). Ignored first, then
    # unblocked (the client starts workers with them blocked): one that came during the start
    # is discarded here.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    if parent is not None:
        _die_with_parent(parent)
    limit_threads()
    _WORKER["fn"] = fn
    _WORKER["shared"] = shared


def _call_in_worker(item):
    return _WORKER["fn"](_WORKER["shared"], item)


def _worker_ready():
    return True


_STOPPED = object()


def _help(fn, shared, item, should_stop):
    """``fn(shared, item)`` computed in a thread while this (main) thread waits, so that Ctrl-C
    and SIGTERM are handled at once even when the task runs for minutes in compiled code (every
    kernel releases the GIL). ``_STOPPED`` if a stop was requested first: the task's thread is
    left to end with the process, its result dropped (the task is not stored)."""
    import threading

    out = {}

    def work():
        try:
            # OpenMP's and numba's thread counts are per thread: limited again in this one.
            with _LimitedThreads():
                out["result"] = fn(shared, item)
        except BaseException as exc:  # noqa: B036 - raised again in the waiting thread
            out["error"] = exc

    thread = threading.Thread(target=work, daemon=True, name="leaderlab-help")
    thread.start()
    while thread.is_alive():
        thread.join(0.1)
        if thread.is_alive() and should_stop():
            return _STOPPED
    if "error" in out:
        raise out["error"]
    return out["result"]


class ProcessExecutor:
    """A pool of ``workers`` processes started with ``spawn`` (no inherited threads or state).

    Starting a worker costs about 3 s of imports (scipy, scikit-learn, numba) and kernel
    loading; while no worker has started yet, this process computes tasks itself (from the end
    of the list, with one thread), so a short sweep on few cores does not idle through the
    start-up. ``help_while_starting=False`` turns that off.
    """

    name = "processes"

    def __init__(self, workers=None, *, help_while_starting=True):
        self.workers = default_workers() if workers is None else int(workers)
        self.help_while_starting = help_while_starting
        self.helped_until = None
        self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self._shutdown(abort=exc_type is not None)

    def _shutdown(self, abort):
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if abort:
            procs = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                try:
                    p.kill()  # the workers ignore SIGTERM (see _init_worker)
                except Exception:  # pragma: no cover
                    pass
            for p in procs:
                p.join(timeout=5)
        else:
            pool.shutdown(wait=True)

    def run(self, fn, shared, items, should_stop=lambda: False):
        import concurrent.futures as cf
        import multiprocessing as mp

        self._pool = cf.ProcessPoolExecutor(
            max_workers=self.workers, mp_context=mp.get_context("spawn"),
            initializer=_init_worker, initargs=(fn, shared, os.getpid()),
        )
        # Items are drawn lazily (the task list can be far larger than memory).
        pending = _Lookahead(items)
        window = 2 * self.workers
        running = {}
        try:
            # A no-op per worker, queued first: the first to finish says a worker has started.
            # The first submit starts every worker (spawn); with Ctrl-C and SIGTERM blocked
            # meanwhile, a signal that comes while a worker is still importing stays pending
            # until _init_worker ignores it (else: a KeyboardInterrupt traceback from the worker).
            # Here it is delivered when the block ends, and handled as before.
            with _signals_blocked():
                ready = [self._pool.submit(_worker_ready) for _ in range(self.workers)]
            while pending and len(running) < window:
                item = pending.next()
                running[self._pool.submit(_call_in_worker, item)] = item
            if self.help_while_starting and pending:
                with _LimitedThreads():
                    while pending and not should_stop() and not any(f.done() for f in ready):
                        item = pending.next()
                        result = _help(fn, shared, item, should_stop)
                        if result is _STOPPED:
                            return
                        yield item, result
                        # Until here this process computed beside the workers (the sweep's
                        # estimate leaves the items that overlapped it out of its timing).
                        self.helped_until = time.time()
            while (pending or running) and not should_stop():
                while pending and len(running) < window:
                    item = pending.next()
                    running[self._pool.submit(_call_in_worker, item)] = item
                done, _ = cf.wait(running, timeout=0.25, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    item = running.pop(fut)
                    yield item, fut.result()
        except cf.process.BrokenProcessPool as exc:
            raise LeaderlabError(f"a worker process died ({exc}); run again to resume") from None
        finally:
            if running:  # stopped early or failed: do not wait for the queued tasks
                self._shutdown(abort=True)


# -- dask ----------------------------------------------------------------------------------------
class DaskExecutor:
    """Tasks on a ``dask.distributed`` cluster: ``scheduler`` (``tcp://HOST:PORT``) or a new
    ``LocalCluster`` of ``workers`` single-threaded worker processes."""

    name = "dask"

    def __init__(self, workers=None, scheduler=None, *, connect_timeout=None, no_worker_timeout=None):
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise LeaderlabError("--executor dask needs dask.distributed: pip install 'dask[distributed]'") from None
        self.scheduler = scheduler
        self.workers = default_workers() if workers is None else int(workers)
        self.connect_timeout = float(CONNECT_TIMEOUT if connect_timeout is None else connect_timeout)
        self.no_worker_timeout = float(NO_WORKER_TIMEOUT if no_worker_timeout is None else no_worker_timeout)
        self._client = None
        self._cluster = None

    def __enter__(self):
        import logging

        from distributed import Client, LocalCluster

        try:
            if self.scheduler:
                self._client = Client(self.scheduler, timeout=f"{self.connect_timeout}s")
            else:
                self._cluster = LocalCluster(
                    n_workers=self.workers, threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.WARNING,
                )
                self._client = Client(self._cluster)
        except BaseException as exc:  # noqa: B036 - any failure to connect is reported in one line
            self.__exit__(None, None, None)
            if isinstance(exc, KeyboardInterrupt):
                raise
            if isinstance(exc, MemoryError):
                # The peer answered with bytes that decode as an absurd frame length: it is not
                # a dask scheduler (an HTTP server, say).
                why = "the address answered, but not as a dask scheduler"
            elif isinstance(exc, (TimeoutError, OSError)) or "Timed out" in str(exc):
                why = f"no dask scheduler answered within {self.connect_timeout:g} s ({exc})"
            else:
                why = f"{type(exc).__name__}: {exc}"
            if not self.scheduler:
                raise LeaderlabError(f"cannot start a local dask cluster: {why}") from None
            raise LeaderlabError(f"cannot connect to the dask scheduler {self.scheduler!r}: {why}") from None
        return self

    def __exit__(self, *exc):
        for obj in (self._client, self._cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # pragma: no cover
                    pass
        self._client = self._cluster = None

    def _n_workers(self):
        try:
            return len(self._client.scheduler_info().get("workers", {}))
        except Exception:  # the scheduler itself is gone: as good as no workers
            return 0

    def _threads(self):
        try:
            return max(1, sum(self._client.nthreads().values()))
        except Exception:  # pragma: no cover
            return max(1, self.workers)

    def run(self, fn, shared, items, should_stop=lambda: False):
        from distributed import as_completed

        client = self._client
        # The config travels with each task (a few kB): no scatter, which would need workers
        # to be connected already.
        shared_f = shared
        pending = _Lookahead(items)
        futures = {}
        ac = as_completed()
        last_check, window = 0.0, 0

        def refill():
            nonlocal last_check, window
            now = time.monotonic()
            if now - last_check > 5:
                last_check, window = now, max(16, 4 * self._threads())
            while pending and len(futures) < window:
                item = pending.next()
                fut = client.submit(fn, shared_f, item, pure=False)
                futures[fut] = item
                ac.add(fut)

        no_workers_since = None
        last_seen = 0.0
        try:
            refill()
            while futures and not should_stop():
                if not ac.has_ready():
                    now = time.monotonic()
                    if now - last_seen >= min(2.0, self.no_worker_timeout / 2):
                        last_seen = now
                        if self._n_workers() == 0:
                            no_workers_since = no_workers_since or now
                            if now - no_workers_since >= self.no_worker_timeout:
                                raise LeaderlabError(
                                    f"no dask workers for {self.no_worker_timeout:g} s "
                                    f"(scheduler {self.scheduler or 'local'}): stopped; finished tasks "
                                    "are stored, run again to resume")
                        else:
                            no_workers_since = None
                    time.sleep(0.02)
                    continue
                fut = next(ac)
                item = futures.pop(fut)
                result = fut.result()
                fut.release()
                refill()
                yield item, result
        finally:
            if futures:
                client.cancel(list(futures))


def make_executor(name="processes", *, workers=None, scheduler=None):
    if name not in EXECUTORS:
        raise LeaderlabError(f"executor == {name!r}, must be one of {', '.join(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, numbers.Integral)
                                or workers < 1):
        raise LeaderlabError(f"workers == {workers!r}, must be an integer >= 1")
    if scheduler is not None and name != "dask":
        raise LeaderlabError("--scheduler needs --executor dask")
    if scheduler is not None and (not isinstance(scheduler, str) or not _ADDRESS.match(scheduler)
                                  or "://" not in scheduler and ":" not in scheduler):
        raise LeaderlabError(f"scheduler == {scheduler!r} is not a dask address such as tcp://HOST:8786")
    if name == "serial":
        return SerialExecutor()
    if name == "processes":
        return ProcessExecutor(workers)
    return DaskExecutor(workers, scheduler)
