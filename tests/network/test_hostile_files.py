"""Hostile network files and arrays: each is refused with a one-line LeaderlabError naming what is
wrong, before any scipy routine or large allocation touches it (issue 11, items 1, 2, 4, 14, 15).

The files are small; the memory bombs among them declare gigabytes. Where today's code crashed
the interpreter (a segfault in scipy's C++), the check runs in a subprocess so that a regression
fails this test instead of killing the test run.
"""

import subprocess
import sys
import textwrap

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

import leaderlab as ll
from leaderlab import LeaderlabError


def _good():
    return ll.random_geometric_network(100, seed=1)


class Zeros:
    """An all-zero array of ``shape`` and ``dtype`` that is never allocated: written into an
    archive by :func:`_savez_zeros` (a memory bomb's gigabytes cost no time to write)."""

    def __init__(self, shape, dtype=np.float64):
        self.shape, self.dtype = tuple(shape), np.dtype(dtype)


def _crc32_zeros(crc, n):
    """``zlib.crc32(bytes(n), crc)`` without the n bytes: one zero byte maps CRC-32's register
    linearly (eight shifts with the polynomial), so n of them are that map's n-th power."""
    def apply(mat, v):
        out, i = 0, 0
        while v:
            if v & 1:
                out ^= mat[i]
            v >>= 1
            i += 1
        return out

    def zero_byte(r):
        for _ in range(8):
            r = (r >> 1) ^ (0xEDB88320 if r & 1 else 0)
        return r

    mat = [zero_byte(1 << i) for i in range(32)]
    r = crc ^ 0xFFFFFFFF
    while n:
        if n & 1:
            r = apply(mat, r)
        mat = [apply(mat, c) for c in mat]
        n >>= 1
    return r ^ 0xFFFFFFFF


def _savez_zeros(path, arrays):
    """What ``np.savez_compressed(path, **arrays)`` writes (a zip of deflated .npy files, the
    same arrays when read back), where each :class:`Zeros` is deflated without being built:
    its zeros are one fully flushed deflate segment of 16 MiB repeated (a full flush ends on a
    byte boundary and refers to nothing before it, so copies of it concatenate into one valid
    stream) and a last segment; its CRC from :func:`_crc32_zeros`."""
    import io
    import struct
    import zlib

    chunk = 1 << 24
    co = zlib.compressobj(6, zlib.DEFLATED, -15)
    segment = co.compress(bytes(chunk)) + co.flush(zlib.Z_FULL_FLUSH)
    members, offset = [], 0
    with open(path, "wb") as fh:
        for name, a in arrays.items():
            head = io.BytesIO()
            if isinstance(a, Zeros):
                np.lib.format.write_array_header_1_0(
                    head, {"descr": np.lib.format.dtype_to_descr(a.dtype), "fortran_order": False,
                           "shape": a.shape})
                zeros = int(np.prod(a.shape, dtype=object)) * a.dtype.itemsize
            else:
                np.lib.format.write_array(head, np.asanyarray(a), allow_pickle=False)
                zeros = 0
            head = head.getvalue()
            size = len(head) + zeros
            assert size < 2**32 - 1  # no zip64 records needed
            crc = _crc32_zeros(zlib.crc32(head), zeros)
            co = zlib.compressobj(6, zlib.DEFLATED, -15)
            body = [co.compress(head) + co.flush(zlib.Z_FULL_FLUSH)] + [segment] * (zeros // chunk)
            co = zlib.compressobj(6, zlib.DEFLATED, -15)
            body.append(co.compress(bytes(zeros % chunk)) + co.flush())
            csize = sum(map(len, body))
            fname = f"{name}.npy".encode()
            fields = (20, 0, 8, 0, 0x21, crc, csize, size, len(fname))
            fh.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, *fields, 0) + fname)
            for part in body:
                fh.write(part)
            members.append((fields, fname, offset))
            offset += 30 + len(fname) + csize
        start = offset
        for fields, fname, at in members:
            fh.write(struct.pack("<IH", 0x02014B50, 20) + struct.pack("<HHHHHIIIH", *fields)
                     + struct.pack("<HHHHII", 0, 0, 0, 0, 0, at) + fname)
            offset += 46 + len(fname)
        fh.write(struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), offset - start,
                             start, 0))


def _write_npz(path, **arrays):
    w = _good().weights
    base = dict(format_version=np.int64(1), n=np.int64(100), indptr=w.indptr.copy(),
                indices=w.indices.copy(), data=w.data.copy())
    base.update(arrays)
    base = {k: v for k, v in base.items() if v is not None}
    if any(isinstance(v, Zeros) for v in base.values()):
        _savez_zeros(path, base)
    else:
        np.savez_compressed(path, **base)
    return path


def test_arrays_written_without_being_built_read_back_as_zeros(tmp_path):
    # The writer of the memory bombs below, checked where its arrays are small: numpy reads
    # the archive back (checking each member's CRC) as the same arrays.
    import zlib

    for crc, n in ((0, 0), (0, 1), (12345, 1000), (zlib.crc32(b"leaderlab"), (1 << 24) + 7)):
        assert _crc32_zeros(crc, n) == zlib.crc32(bytes(n), crc)
    shapes = {"a": ((1 << 21) + 3,), "b": (5, 2), "c": (0,)}
    path = _write_npz(tmp_path / "z.npz", **{k: Zeros(s, np.int32 if k == "a" else np.float64)
                                             for k, s in shapes.items()})
    with np.load(path) as z:
        for k, s in shapes.items():
            assert z[k].shape == s and not z[k].any()
        assert np.array_equal(z["data"], _good().weights.data) and int(z["n"]) == 100


def _bad_indices():
    w = _good().weights
    indices = w.indices.copy()
    indices[0] = 10**6
    return indices


def _bad_indptr():
    w = _good().weights
    indptr = w.indptr.copy()
    indptr[50] = indptr[52] + 5  # not monotone
    return indptr


NPZ_CASES = {
    "index out of range": (dict(indices=_bad_indices()), "indices holds 1000000"),
    "indptr not monotone": (dict(indptr=_bad_indptr()), "indptr is not non-decreasing"),
    "indptr too short": (dict(indptr=_good().weights.indptr[:50].copy()), "indptr has shape"),
    "indptr[0] not 0": (dict(indptr=_good().weights.indptr + 1), "indptr"),
    "data shorter than indices": (dict(data=_good().weights.data[:-3].copy()), "indices has shape"),
    "n not an integer": (dict(n=np.float64(100.7)), "n must be one integer"),
    "n a float that looks whole": (dict(n=np.float64(100.0)), "n must be one integer"),
    "n is an array": (dict(n=np.arange(3)), "n must be one integer"),
    "n = 0": (dict(n=np.int64(0), indptr=np.zeros(1, np.int64), indices=np.zeros(0, np.int32),
                   data=np.zeros(0)), "empty"),
    "n negative": (dict(n=np.int64(-5)), "empty"),
    "complex weights": (dict(data=_good().weights.data.astype(complex) * 1j), "complex"),
    "text weights": (dict(data=np.array(["a"] * _good().weights.nnz)), "real numbers"),
    "NaN weight": (dict(data=np.where(np.arange(_good().weights.nnz) == 3, np.nan, _good().weights.data)),
                   "NaN"),
    "float indices": (dict(indices=_good().weights.indices.astype(float)), "integer"),
    "positions of another shape": (dict(positions=Zeros((200_000_000, 2))), "positions has shape"),
    "missing indptr": (dict(indptr=None), "missing"),
    "a newer format": (dict(format_version=np.int64(99)), "format_version"),
    # 10^9 nodes declared by a few compressed kilobytes of zeros: refused by size, not loaded.
    "memory bomb": (dict(n=np.int64(300_000_000), indptr=Zeros((300_000_001,), np.int32),
                         indices=np.zeros(0, np.int32), data=np.zeros(0)), "would need about"),
}


# The subprocess's address space is capped so that a regression of a memory bomb fails with a
# MemoryError there instead of swapping this machine to death (numpy, scipy and leaderlab take
# about 1.5 GB of address space).
ADDRESS_SPACE_CAP = 4 * 2**30


def _limit_address_space():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_CAP, ADDRESS_SPACE_CAP))


def load_each_in_a_subprocess(paths):
    """One line per path: 'REFUSED <message>' or 'ACCEPTED'; a crash fails the caller's assert.

    One subprocess for them all: on the code before the fix some of these files segfault the
    interpreter or eat gigabytes, which must fail a test rather than kill the test run.
    """
    code = textwrap.dedent(f"""
        import leaderlab as ll
        for path in {[str(p) for p in paths]!r}:
            try:
                ll.load_network(path)
            except ll.LeaderlabError as exc:
                print("REFUSED", str(exc).replace(chr(10), "<newline>"), flush=True)
            else:
                print("ACCEPTED", flush=True)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         preexec_fn=_limit_address_space)
    lines = out.stdout.splitlines()
    assert out.returncode == 0, (out.returncode, lines, out.stderr[-2000:])
    assert len(lines) == len(paths)
    return lines


def test_hostile_npz_files_are_refused_in_one_line(tmp_path):
    names = sorted(NPZ_CASES)
    paths = [_write_npz(tmp_path / f"bad{i}.npz", **NPZ_CASES[name][0]) for i, name in enumerate(names)]
    for name, path, line in zip(names, paths, load_each_in_a_subprocess(paths)):
        words = NPZ_CASES[name][1]
        assert line.startswith("REFUSED") and words in line and "<newline>" not in line, (name, line)
        assert path.name in line, (name, line)


EDGE_LIST_BOMBS = {
    "0 1000000000 1\n": "declare isolated nodes",   # 15 bytes that grew to 7.9 GB
    "0 99999999999999999999999999 1\n": "declare isolated nodes",
    "# nodes: 100000000000\n0 1\n": "would need about",
    "# nodes: 1000000000\n0 1 1.0\n": "would need about",
}


def test_edge_list_memory_bombs_are_refused_before_allocating(tmp_path):
    texts = sorted(EDGE_LIST_BOMBS)
    paths = []
    for i, text in enumerate(texts):
        paths.append(tmp_path / f"bomb{i}.txt")
        paths[-1].write_text(text)
    for text, line in zip(texts, load_each_in_a_subprocess(paths)):
        assert line.startswith("REFUSED") and EDGE_LIST_BOMBS[text] in line, (text, line)


def test_npz_declaring_more_bytes_than_it_holds(tmp_path):
    import zipfile

    path = _write_npz(tmp_path / "net.npz")
    # Rewrite the archive with 'data.npy' cut short: its header still declares every weight.
    src = zipfile.ZipFile(path)
    out = tmp_path / "short.npz"
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            body = src.read(info)
            if info.filename == "data.npy":
                body = body[:-80]
            dst.writestr(info.filename, body)
    with pytest.raises(LeaderlabError, match="declares shape"):
        ll.load_network(out)


def test_sparse_arrays_we_did_not_build_are_validated_before_scipy():
    w = _good().weights
    code = textwrap.dedent("""
        import numpy as np, scipy.sparse as sp, leaderlab as ll
        w = ll.random_geometric_network(100, seed=1).weights
        cases = []
        a = sp.csr_array((w.data.copy(), w.indices.copy(), w.indptr.copy()), shape=w.shape)
        a.indices[0] = 10**6
        cases.append(a)
        b = sp.csr_array((w.data.copy(), w.indices.copy(), w.indptr.copy()), shape=w.shape)
        b.indptr[10] = b.indptr[12] + 3
        cases.append(b)
        c = sp.csc_array((w.data.copy(), w.indices.copy(), w.indptr.copy()), shape=w.shape)
        c.indices[5] = -7
        cases.append(c)
        d = sp.coo_array(w)
        d.coords[0][0] = 500
        cases.append(d)
        for m in cases:
            try:
                ll.Network(m)
            except ll.LeaderlabError as exc:
                print("REFUSED", exc)
            else:
                print("ACCEPTED")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    lines = out.stdout.splitlines()
    assert len(lines) == 4 and all(line.startswith("REFUSED") for line in lines), lines
    assert "outside 0..99" in lines[0] and "non-decreasing" in lines[1] and "-7" in lines[2]
    assert "500" in lines[3]
    # The valid structure still loads, unchanged.
    assert ll.Network(sp.csr_array(w)) == _good().__class__(w)


@pytest.mark.parametrize("weights, words", [
    (np.array([[0, 1 + 1j], [1 - 1j, 0]]), "complex"),
    (np.array([[0, 2j], [2j, 0]]), "complex"),  # the real part is 0: no edge at all before
    (sp.csr_array(np.array([[0, 1j], [1j, 0]])), "complex"),
    (np.zeros((0, 0)), "empty"),
    (sp.csr_array((0, 0)), "empty"),
    (np.array([["a", "b"], ["c", "d"]]), "real numbers"),
    (np.zeros((2, 3)), "square"),
])
def test_network_refuses(weights, words):
    with pytest.raises(LeaderlabError, match=words):
        ll.Network(weights)


def test_complex_positions_are_refused():
    with pytest.raises(LeaderlabError, match="real numbers"):
        ll.Network(np.array([[0, 1.0], [1.0, 0]]), positions=np.array([[0, 1j], [1, 0]]))


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("# just a comment\n\n", "empty"),
    ("# nodes: 0\n", "empty"),
    ("# nodes: -3\n", "empty"),
    ("# nodes: many\n0 1\n", "integer"),
    ("# nodes: 5\n# nodes: 6\n0 1\n", "contradicts"),
    ("0 1 1e400\n", "infinite"),
    ("0 1 nan\n", "NaN"),
    ("0 1 (1+2j)\n", "expected 'u v"),
    ("0 1\n1 0\n", "listed twice"),
])
def test_hostile_edge_lists(tmp_path, text, words):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(LeaderlabError, match=words) as info:
        ll.load_network(path)
    assert "\n" not in str(info.value) and "bad.txt" in str(info.value)


def test_edge_list_with_a_few_unlisted_ids_still_loads(tmp_path):
    path = tmp_path / "gap.txt"
    path.write_text("0 5 2.0\n")
    net = ll.load_network(path)
    assert net.n == 6 and net.n_edges == 1 and not net.is_connected


def test_empty_csv_is_refused(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("")
    with pytest.raises(LeaderlabError, match="empty"):
        ll.load_network(path)


def test_graphml_directed_is_refused_not_symmetrised(tmp_path):
    g = nx.DiGraph()
    g.add_edge("0", "1", weight=1.0)
    g.add_edge("1", "0", weight=5.0)
    path = tmp_path / "d.graphml"
    nx.write_graphml(g, path)
    with pytest.raises(LeaderlabError, match="directed"):
        ll.load_network(path)
    g2 = nx.relabel_nodes(g, {"0": "a", "1": "b"})  # ids that are not 0..n-1: the same answer
    nx.write_graphml(g2, tmp_path / "d2.graphml")
    with pytest.raises(LeaderlabError, match="directed"):
        ll.load_network(tmp_path / "d2.graphml")


def test_graphml_parallel_edges_are_refused_not_merged(tmp_path):
    for labels in (("0", "1"), ("a", "b")):
        g = nx.MultiGraph()
        g.add_edge(*labels, weight=1.0)
        g.add_edge(*labels, weight=2.0)
        path = tmp_path / f"m{labels[0]}.graphml"
        nx.write_graphml(g, path)
        with pytest.raises(LeaderlabError, match="parallel edges.*2 times"):
            ll.load_network(path)


def test_graphml_without_nodes_is_refused(tmp_path):
    path = tmp_path / "e.graphml"
    nx.write_graphml(nx.Graph(), path)
    with pytest.raises(LeaderlabError, match="empty"):
        ll.load_network(path)


def test_good_files_still_round_trip(tmp_path):
    net = _good()
    for suffix in (".npz", ".txt", ".csv", ".graphml"):
        path = tmp_path / f"net{suffix}"
        ll.save_network(net, path)
        back = ll.load_network(path)
        assert back.n == net.n and back.n_edges == net.n_edges
        if suffix in (".npz", ".graphml"):
            assert back == net
