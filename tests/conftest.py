"""Shared by every test directory: pytest puts the directory of this file on ``sys.path`` (its
rule for a ``conftest.py`` outside a package), so the references in ``tests/scale_reference.py``
import as ``scale_reference`` from any test module.

The tests' own dense linear algebra (the references: numpy's eigensolvers and solves) runs with
one BLAS thread, as leaderlab's does (``leaderlab/_threads.py``): on a busy 2-core machine
OpenBLAS's default two threads made a 1700 x 1700 ``numpy.linalg.eigvalsh`` take 5 to 12 s
against 0.9 s with one. It is this process's setting, as a user's own ``threadpool_limits`` would
be (leaderlab keeps it, or raises it for large problems, and restores it after each call; the
tests of that behaviour set their own counts); processes the tests start keep their defaults.
"""

import pytest


def pytest_configure(config):
    import numpy  # noqa: F401  (numpy and scipy each bring their own OpenBLAS: load both first)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    config._leaderlab_blas_limit = threadpool_limits(limits=1, user_api="blas")


def pytest_unconfigure(config):
    limit = getattr(config, "_leaderlab_blas_limit", None)
    if limit is not None:
        limit.restore_original_limits()


@pytest.fixture
def two_blas_threads():
    """A user's setting of two BLAS threads for the test's duration (tests of the thread limits:
    under the suite's one thread, a limit that leaked would go unseen)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=2, user_api="blas"):
        yield
