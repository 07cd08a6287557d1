"""A read-only install (issue 27): where numba can write no on-disk cache (no writable
``__pycache__``, HOME unset or pointing nowhere), the compiled kernels are compiled without one,
with one warning, and give the same numbers."""

import os
import subprocess
import sys

import pytest

import leaderlab as ll

# Only the user-provided cache directory may be used, and it cannot be made (a path below a
# character device): numba then has no cache locator at all, as in a read-only install without
# HOME (root can write any read-only directory, so this is how a test reproduces it).
NO_CACHE = {"NUMBA_CACHE_DIR": "/dev/null/numba", "NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator",
            "HOME": "/nonexistent"}


def _env():
    env = dict(os.environ, **NO_CACHE)
    env.pop("LEADERLAB_NUMBA_CACHE_WARNED", None)
    return env


def test_every_kernel_module_imports_without_a_cache_with_one_warning():
    # numba raises at decoration, so importing every module with compiled kernels is the check
    # (compiling them is the slow test below).
    code = ("import leaderlab.dynamics._simulate, leaderlab.dynamics._physical, leaderlab.selection\n"
            "from leaderlab.dynamics._kernels import _avoid, _common, _linear, _linear_batch, _unicycle\n"
            "from leaderlab.dynamics._physical import _loop\nprint('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env())
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]
    assert out.stderr.count("numba cannot cache compiled kernels on disk") == 1, out.stderr


@pytest.mark.slow
def test_no_writable_numba_cache_falls_back_to_compiling(tmp_path):
    net = tmp_path / "net.npz"
    ll.save_network(ll.random_geometric_network(30, seed=1), net)
    argv = [sys.executable, "-m", "leaderlab", "simulate", str(net), "--leaders", "0,3", "--model", "saturated",
            "--seed", "1", "--json"]
    cached = subprocess.run(argv, capture_output=True, text=True)
    assert cached.returncode == 0, cached.stderr
    out = subprocess.run(argv, capture_output=True, text=True, env=_env())
    assert out.returncode == 0, out.stderr[-3000:]
    assert "Traceback" not in out.stderr
    assert out.stderr.count("numba cannot cache compiled kernels on disk") == 1, out.stderr
    assert out.stdout == cached.stdout  # the same run, bit for bit in its JSON
