"""The memory bombs of issue 11 (item 2 and 3) under a real address-space cap (``ulimit -v``).

Each bomb runs in a fresh subprocess whose RLIMIT_AS is ``CAP``: a tiny file or a one-line
config that declares gigabytes must be refused with the one-line message (how much it would
need), never by a MemoryError, a crash or the kernel's OOM killer. Slow (a subprocess per bomb,
the 200M x 2 positions file is built here): ``python -m pytest -m slow tests/test_memory_bombs.py``.
"""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

CAP = 3 * 2**30  # bytes of address space; numpy, scipy and leaderlab take about 1.5 GB

pytestmark = pytest.mark.slow


def _cap():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def _under_cap(code):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          preexec_fn=_cap)


def _cli_under_cap(*argv):
    return subprocess.run([sys.executable, "-m", "leaderlab", *map(str, argv)], capture_output=True,
                          text=True, preexec_fn=_cap)


@pytest.fixture(scope="module")
def bombs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bombs")
    (d / "far_id.txt").write_text("0 1000000000 1\n")                  # 15 bytes: was 7.9 GB
    (d / "declared.txt").write_text("# nodes: 1000000000\n0 1 1.0\n")
    w = np.zeros(0)
    # 200M x 2 zero positions compress to a few MB: was 2.7 GB.
    np.savez_compressed(d / "positions.npz", format_version=np.int64(1), n=np.int64(100),
                        indptr=np.zeros(101, np.int64), indices=np.zeros(0, np.int32), data=w,
                        positions=np.zeros((200_000_000, 2)))
    np.savez_compressed(d / "huge_n.npz", format_version=np.int64(1), n=np.int64(200_000_000),
                        indptr=np.zeros(200_000_001, np.int64), indices=np.zeros(0, np.int32), data=w,
                        positions=np.zeros((200_000_000, 2)))
    return d


@pytest.mark.parametrize("name, words", [
    ("far_id.txt", "declare isolated nodes"),
    ("declared.txt", "would need about"),
    ("positions.npz", "positions has shape"),
    ("huge_n.npz", "would need about"),
])
def test_network_files(bombs, name, words):
    r = _cli_under_cap("network", "info", bombs / name)
    assert r.returncode == 2, r.stderr[-3000:]
    assert r.stderr.count("\n") == 1 and words in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("network, words", [
    ('{"generator": "random_geometric", "n": 10**9}', "would need about"),
    ('{"generator": "complete", "n": 100_000}', "would need about"),
    ('{"generator": "erdos_renyi", "n": 1_000_000, "p": 1e-6}', "would need about"),
    ('{"generator": "grid", "rows": 100_000, "cols": 100_000}', "would need about"),
])
def test_configs(network, words):
    r = _under_cap(f"""
        import leaderlab as ll
        try:
            ll.load_config({{"ks": [1], "methods": ["random"], "network": {network}}})
        except ll.LeaderlabError as exc:
            print("REFUSED", exc)
    """)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.startswith("REFUSED") and words in r.stdout, r.stdout


def test_huge_ranges_and_repetitions(tmp_path):
    r = _under_cap(f"""
        import leaderlab as ll
        from leaderlab.experiments._tasks import tasks_of
        net = {{"generator": "random_geometric", "n": 100}}
        try:
            ll.load_config({{"ks": "1:1000000000000", "methods": ["random"], "network": net}})
        except ll.LeaderlabError as exc:
            print("REFUSED", exc)
        cfg = ll.load_config({{"ks": "1:99", "repetitions": 10**9, "methods": ["random", "kmeans"], "network": net}})
        print("TASKS", len(tasks_of(cfg)))
        try:
            ll.run_sweep(cfg, {str(tmp_path / "r.sqlite")!r}, executor="serial", quiet=True)
        except ll.LeaderlabError as exc:
            print("REFUSED", exc)
    """)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.splitlines()
    assert "must be < n == 100" in lines[0]
    assert lines[1] == f"TASKS {10**9 * 99 * 2}"
    assert "of disk" in lines[2]


@pytest.mark.parametrize("argv, words", [
    (["network", "generate", "--n", "1000000000", "-o", "{d}/g.npz"], "would need about"),
    (["network", "generate", "--n", "30000000", "--radius", "3", "-o", "{d}/g.npz"], "would need about"),
])
def test_cli_sizes(tmp_path, argv, words):
    r = _cli_under_cap(*[a.format(d=tmp_path) for a in argv])
    assert r.returncode == 2, r.stderr[-3000:]
    assert r.stderr.count("\n") == 1 and words in r.stderr, r.stderr
    assert not (tmp_path / "g.npz").exists()


def test_a_huge_settle_window_runs_in_bounded_memory():
    # settle_window = 1e6 s allocated 2e7 samples of 100 robots up front (59.6 GiB, MemoryError);
    # it is longer than the run, so the ring has one slot and the run completes under the cap.
    r = _under_cap("""
        import leaderlab as ll
        net = ll.random_geometric_network(100, seed=1)
        res = ll.simulate(net, [0, 50], model="physical", settle_window=1e6, max_steps=2000, seed=1)
        print("RAN", res.steps, res.settle_time)
    """)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip() == "RAN 2000 inf", r.stdout


@pytest.mark.parametrize("target", ["/dev/zero", "/dev/urandom"])
def test_a_device_as_config_is_refused_under_the_cap(tmp_path, target):
    # /dev/zero as a config was read whole: 3.8 GB before a MemoryError (issue 27).
    import os

    link = tmp_path / "cfg.toml"
    os.symlink(target, link)
    out = subprocess.run([sys.executable, "-m", "leaderlab", "run", str(link), "--db", str(tmp_path / "r.sqlite")],
                         capture_output=True, text=True, preexec_fn=_cap, timeout=300)
    assert out.returncode == 2 and "character device, not a regular file" in out.stderr, out.stderr[-2000:]
    assert "Traceback" not in out.stderr and "MemoryError" not in out.stderr
