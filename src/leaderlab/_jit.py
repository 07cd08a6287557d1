"""numba's ``njit`` with its on-disk cache where one can be written, and without it elsewhere.

numba caches compiled functions beside their source (``__pycache__``), else in the user's cache
directory (``NUMBA_CACHE_DIR``, else under ``HOME``); when none is writable (a read-only
install run with HOME unset or pointing nowhere) ``njit(cache=True)`` raises at import, "cannot
cache function ...: no locator available". There every kernel is compiled without a cache
instead (in each process, so a few seconds more per process), with one warning per run: the
variable set below tells worker processes it was given.
"""

import os
import warnings

__all__ = ["njit"]

_WARNED = "LEADERLAB_NUMBA_CACHE_WARNED"


def _warn_once(exc):
    if os.environ.get(_WARNED):
        return
    os.environ[_WARNED] = "1"  # inherited by worker processes: one warning per run
    warnings.warn(f"leaderlab: numba cannot cache compiled kernels on disk ({exc}); they are compiled "
                  "in every process (set NUMBA_CACHE_DIR to a writable directory to keep them)",
                  RuntimeWarning, stacklevel=3)


def njit(**options):
    """``numba.njit(cache=True, **options)``, falling back to ``numba.njit(**options)``."""
    import numba

    def wrap(fn):
        try:
            return numba.njit(cache=True, **options)(fn)
        except RuntimeError as exc:
            if "no locator available" not in str(exc):
                raise
            _warn_once(exc)
            return numba.njit(**options)(fn)

    return wrap
