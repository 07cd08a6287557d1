"""Files that are not what they seem (issue 27): a FIFO, a device or a link to one given where a
file is read or written is named for what it is, never read without a limit, never replaced."""

import os
import threading
from pathlib import Path

import pytest

import leaderlab as ll
from leaderlab.cli import main

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _unblock(fifo, delay=2.0):
    """Open ``fifo`` for writing after ``delay`` and close it, so that a reader that opened it
    (as the code before this check did) reads an empty file instead of waiting for ever."""
    def poke():
        import time

        time.sleep(delay)
        try:
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            os.close(fd)
        except OSError:
            pass  # no reader: nothing blocks

    t = threading.Thread(target=poke, daemon=True)
    t.start()
    return t


def test_a_fifo_as_config_is_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "cfg.toml"
    os.mkfifo(fifo)
    _unblock(fifo)
    code, _, err = run(capsys, "run", fifo, "--db", tmp_path / "r.sqlite")
    assert code == 2 and "FIFO" in err and "not a regular file" in err, err
    assert not (tmp_path / "r.sqlite").exists()


def test_a_config_larger_than_the_limit_is_refused(tmp_path, capsys):
    from leaderlab.experiments._config import CONFIG_MAX_BYTES

    from leaderlab.experiments._presets import preset_text

    cfg = tmp_path / "big.toml"
    text = preset_text("tiny")
    cfg.write_text(text + "#" * (CONFIG_MAX_BYTES + 1) + "\n")
    code, _, err = run(capsys, "run", cfg, "--db", tmp_path / "r.sqlite")
    assert code == 2 and f"at most {CONFIG_MAX_BYTES}" in err, err


@pytest.mark.parametrize("kind", ["fifo", "devzero"])
def test_a_fifo_or_device_as_network_or_database_is_named(tmp_path, capsys, kind):
    for name, argv in [("net.npz", ["network", "info"]), ("r.sqlite", ["summary"])]:
        path = tmp_path / name
        if kind == "fifo":
            os.mkfifo(path)
            what = "FIFO"
        else:
            os.symlink("/dev/zero", path)
            what = "character device"
        code, _, err = run(capsys, *argv, path)
        assert code == 2 and what in err and "not a regular file" in err, err
        assert "no such" not in err and "does not exist" not in err, err


@pytest.fixture(scope="module")
def db(tmp_path_factory, tiny_sweep_db):
    import shutil

    d = tmp_path_factory.mktemp("paths")
    shutil.copy(tiny_sweep_db, d / "r.sqlite")  # the tiny preset's sweep (tests/cli/conftest.py)
    return d / "r.sqlite"


def test_export_into_a_fifo_writes_through_and_keeps_the_fifo(db, tmp_path, capsys):
    fifo = tmp_path / "rows.csv"
    os.mkfifo(fifo)
    got = {}

    def read():
        with open(fifo, "rb") as fh:
            got["bytes"] = fh.read()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    code, out, err = run(capsys, "export", db, "-o", fifo)
    if code == 0 and not got:  # the FIFO was replaced: free the reader
        _unblock(fifo, 0)
    reader.join(30)
    assert code == 0, err
    assert Path(fifo).is_fifo(), "the FIFO was replaced by a regular file"
    lines = got["bytes"].decode().splitlines()
    assert lines[0].startswith("run_id") or "method" in lines[0]
    assert len(lines) == 1 + len(ll.read_results(db))
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_export_through_a_symlink_writes_its_target(db, tmp_path, capsys):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    os.symlink(target, link)
    code, _, err = run(capsys, "export", db, "-o", link)
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert len(target.read_text().splitlines()) == 1 + len(ll.read_results(db))


def test_save_network_into_a_symlink_keeps_the_link(tmp_path):
    target = tmp_path / "real.npz"
    link = tmp_path / "link.npz"
    os.symlink(target, link)
    ll.save_network(ll.path_network(5), link)
    assert link.is_symlink() and ll.load_network(target).n == 5


def test_write_targets_that_cannot_be_written_through_are_refused(tmp_path):
    import socket

    from leaderlab import LeaderlabError
    from leaderlab._files import replace_target

    sock = tmp_path / "s.csv"
    s = socket.socket(socket.AF_UNIX)
    try:
        s.bind(str(sock))
        with pytest.raises(LeaderlabError, match="socket"):
            replace_target(sock)
        with pytest.raises(LeaderlabError, match="socket"):
            ll.save_network(ll.path_network(3), tmp_path / "s.csv")
    finally:
        s.close()
    assert replace_target(tmp_path / "new.csv") == (tmp_path / "new.csv", False)


def test_temporary_files_of_killed_writers_are_removed_by_the_next(db, tmp_path, capsys):
    import subprocess
    import sys

    # A writer killed between creating its temporary file and renaming it (kill -9) leaves
    # .rows.csv.PID.XXXX.tmp; the next export of the same name removes it, and no other.
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    left = tmp_path / f".rows.csv.{dead}.abc123.tmp"
    left.write_text("partial")
    mine = tmp_path / f".rows.csv.{os.getpid()}.def456.tmp"  # a live writer's: kept
    mine.write_text("in use")
    other = tmp_path / f".other.csv.{dead}.abc123.tmp"  # another file's: not ours to remove
    other.write_text("x")
    code, _, err = run(capsys, "export", db, "-o", tmp_path / "rows.csv")
    assert code == 0, err
    assert not left.exists() and mine.exists() and other.exists()
    ll.save_network(ll.path_network(3), tmp_path / "p.npz")
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".tmp") == sorted([mine.name, other.name])
