"""Every cached kernel compiles through ``leaderlab._jit.njit`` (its fallback when no cache can be
written), never ``numba.njit(cache=True)`` directly: a read-only install would fail at import."""

import re
from pathlib import Path

import leaderlab

DIRECT = re.compile(r"numba\.n?jit\([^)]*cache\s*=\s*True")


def test_no_kernel_asks_numba_for_a_cache_directly():
    root = Path(leaderlab.__file__).parent
    offenders = [f"{p.relative_to(root)}:{i}" for p in sorted(root.rglob("*.py")) if p.name != "_jit.py"
                 for i, line in enumerate(p.read_text().splitlines(), 1) if DIRECT.search(line)]
    assert offenders == []
