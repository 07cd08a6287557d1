"""Ctrl-C while workers start: they are spawned with SIGINT and SIGTERM blocked, so a signal that
comes while a worker is still importing stays pending until the worker ignores it (before: a
KeyboardInterrupt traceback from the worker, in 5 of 10 interrupted ``reproduce --quick``)."""

import multiprocessing as mp
import signal

import pytest

from leaderlab.experiments._executors import ProcessExecutor, _signals_blocked

pytestmark = pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")


def _state(shared, item):
    # In the worker: which stop signals are blocked, and how SIGINT is handled.
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    return sorted(int(s) for s in blocked & {signal.SIGINT, signal.SIGTERM}), signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def _report_mask(queue):
    queue.put(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])
                     & {signal.SIGINT, signal.SIGTERM}))


def test_a_process_spawned_inside_the_block_starts_with_the_stop_signals_blocked():
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    with _signals_blocked():
        p = ctx.Process(target=_report_mask, args=(queue,))
        p.start()
    assert queue.get(timeout=120) == sorted([int(signal.SIGINT), int(signal.SIGTERM)])
    p.join(timeout=60)
    # and this thread's mask is what it was
    assert not signal.pthread_sigmask(signal.SIG_BLOCK, []) & {signal.SIGINT, signal.SIGTERM}


def test_workers_end_their_start_ignoring_the_stop_signals_and_the_client_is_unblocked():
    with ProcessExecutor(2, help_while_starting=False) as ex:
        out = [r for _, r in ex.run(_state, None, range(4))]
        client = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    assert out == [([], True)] * 4  # nothing blocked any more, SIGINT ignored
    assert not client & {signal.SIGINT, signal.SIGTERM}
