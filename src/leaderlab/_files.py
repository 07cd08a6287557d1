"""Files that are not what they seem: what every stage checks before it reads or replaces a path.

A path given to read whole (a config, a network) must be a regular file no larger than a stated
limit: a FIFO would block for ever and ``/dev/zero`` would fill memory. A path to be replaced by
a finished temporary file (``os.replace``) must be absent or a regular file; a symbolic link is
written through (its target is replaced), and a device, FIFO, socket or directory is refused,
never turned into a regular file.
"""

import os
import stat
from pathlib import Path

from ._errors import LeaderlabError

__all__ = ["copy_into", "kind_of", "read_limited", "replace_target", "temp_beside"]

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def kind_of(mode):
    """``'a FIFO (named pipe)'``, ``'a character device'``, ... for a non-regular ``st_mode``;
    None for a regular file."""
    for test, name in _KINDS:
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def _stat(path):
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None


def read_limited(path, *, what, limit):
    """The bytes of regular file ``path``, at most ``limit`` of them.

    ``what`` names the file in messages (``"config file"``). Raises FileNotFoundError when the
    path does not exist, and LeaderlabError when it is not a regular file (named for what it is,
    a FIFO or a device: checked before it is opened, so a FIFO cannot block) or is larger than
    ``limit`` (checked while reading too, for files that grow).
    """
    path = Path(path)
    st = _stat(path)
    if st is None:
        raise FileNotFoundError(2, "No such file or directory", str(path))
    kind = kind_of(st.st_mode)
    if kind is not None:
        raise LeaderlabError(f"{what} {str(path)!r} is {kind}, not a regular file")
    if st.st_size > limit:
        raise LeaderlabError(f"{what} {str(path)!r} is {st.st_size} bytes; at most {limit} are read")
    # O_NONBLOCK: should the path have become a FIFO since the check, opening does not block.
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as fh:
        kind = kind_of(os.fstat(fd).st_mode)
        if kind is not None:
            raise LeaderlabError(f"{what} {str(path)!r} is {kind}, not a regular file")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise LeaderlabError(f"{what} {str(path)!r} is more than {limit} bytes; at most {limit} are read")
    return data


def replace_target(path, *, what="output"):
    """Where a finished temporary file goes to write ``path``: ``(target, through)``.

    ``(path, False)`` when ``path`` does not exist or is a regular file: rename the temporary
    file onto it. A symbolic link is written through: its target is renamed onto, the link kept.
    A FIFO or a character device (``-o /dev/stdout``, a pipe) is written through as asked:
    ``(target, True)``, copy the finished file into it, never replace it. A directory, block
    device or socket raises LeaderlabError.
    """
    path = Path(path)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    st = _stat(target)
    if st is None or stat.S_ISREG(st.st_mode):
        return target, False
    if stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode):
        return target, True
    via = f" (the target of the link {str(path)!r})" if target != path else ""
    raise LeaderlabError(f"cannot write {what} {str(target)!r}{via}: it is {kind_of(st.st_mode)}, "
                         "not a regular file")


def copy_into(source, target):
    """Write the bytes of file ``source`` into ``target`` (a FIFO or a device), opened for writing
    without creating or truncating anything else."""
    with open(source, "rb") as src, open(os.open(target, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0)),
                                         "wb", closefd=True) as dst:
        while True:
            chunk = src.read(1 << 20)
            if not chunk:
                break
            dst.write(chunk)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def temp_beside(path, directory=None):
    """A new temporary file ``.NAME.PID.XXXX.tmp`` for writing ``path``, in ``directory`` (default:
    beside it): ``(fd, name)`` as :func:`tempfile.mkstemp` gives. The temporary files a killed
    writer of the same name left behind (their pid no longer running) are removed first, so
    that none accumulates."""
    import re
    import tempfile

    path = Path(path)
    directory = Path(directory) if directory is not None else (path.parent if str(path.parent) else Path("."))
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.(\d+)\.[^.]+\.tmp$")
    try:
        entries = list(os.scandir(directory))
    except OSError:
        entries = []
    for entry in entries:
        m = pattern.match(entry.name)
        if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            try:
                os.unlink(entry.path)
            except OSError:
                pass
    return tempfile.mkstemp(dir=directory, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
