"""Reading and writing networks: our lossless .npz, edge lists, and GraphML."""

import os
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .._errors import LeaderlabError
from ._network import Network
from ._validation import check_memory

__all__ = ["load_network", "save_network", "FORMATS"]

_FORMAT_VERSION = 1
FORMATS = {
    ".npz": "npz",
    ".txt": "edgelist",
    ".edges": "edgelist",
    ".edgelist": "edgelist",
    ".csv": "csv",
    ".graphml": "graphml",
}


def _format_of(path, fmt):
    if fmt is not None:
        if fmt not in set(FORMATS.values()):
            raise LeaderlabError(f"format == {fmt!r}, must be one of {', '.join(sorted(set(FORMATS.values())))}")
        return fmt
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise LeaderlabError(
            f"cannot tell the format of {str(path)!r} from its suffix; use one of {', '.join(FORMATS)}"
        )
    return FORMATS[suffix]


def save_network(net, path, *, format=None):
    """Write ``net`` to ``path``; the format follows the suffix unless ``format`` is given.

    Formats
    -------
    ``.npz`` (``npz``)
        Lossless: the CSR arrays, the number of nodes and the positions.
    ``.txt``, ``.edges``, ``.edgelist`` (``edgelist``) and ``.csv`` (``csv``)
        One edge ``u v w`` per line (comma-separated for CSV), ``u < v``, weights written with
        17 significant digits so they read back exactly; a ``# nodes: n`` header keeps isolated
        nodes. Positions are not kept.
    ``.graphml`` (``graphml``)
        Through networkx; edge attribute ``weight``, node attributes ``x`` and ``y`` (metres).

    The file is written to a temporary name and renamed, so an existing file is never left
    half-written.
    """
    if not isinstance(net, Network):
        raise LeaderlabError(f"expected a leaderlab Network, got {type(net).__name__}")
    from .._files import copy_into, replace_target, temp_beside

    path = Path(path)
    fmt = _format_of(path, format)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise LeaderlabError(f"cannot write {str(path)!r}: directory {str(directory)!r} does not exist")
    given = path
    path, through = replace_target(path, what="network file")
    directory = Path(tempfile.gettempdir()) if through else (path.parent if str(path.parent) else Path("."))
    fd, tmp = temp_beside(path, directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            if fmt == "npz":
                w = net.weights
                arrays = dict(
                    format_version=np.int64(_FORMAT_VERSION),
                    n=np.int64(net.n),
                    indptr=w.indptr,
                    indices=w.indices,
                    data=w.data,
                )
                if net.positions is not None:
                    arrays["positions"] = net.positions
                np.savez_compressed(fh, **arrays)
            elif fmt in ("edgelist", "csv"):
                sep = "," if fmt == "csv" else " "
                u, v, wts = net.edges()
                fh.write(f"# nodes: {net.n}\n".encode())
                lines = [f"{a}{sep}{b}{sep}{c!r}\n" for a, b, c in zip(u.tolist(), v.tolist(), wts.tolist())]
                fh.write("".join(lines).encode())
            else:
                import networkx as nx

                g = net.to_networkx()
                for i in g.nodes:
                    pos = g.nodes[i].pop("pos", None)
                    if pos is not None:
                        g.nodes[i]["x"], g.nodes[i]["y"] = pos
                nx.write_graphml(g, fh)
        # mkstemp creates the file with mode 0600; a saved network gets the mode the umask
        # gives any new file, as open() would.
        if through:  # a FIFO or a device: written into, never replaced
            copy_into(tmp, path)
            os.unlink(tmp)
            return given
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return given


def load_network(path, *, format=None):
    """Read a network written by :func:`save_network` (or any file in the same formats).

    Edge-list lines are ``u v [w]`` with integer node ids from 0 (weight 1 when missing); lines
    starting with ``#`` are comments. GraphML nodes are numbered 0..n-1 in file order.
    """
    from .._files import kind_of

    path = Path(path)
    fmt = _format_of(path, format)
    if not path.is_file():
        try:
            kind = kind_of(os.stat(path).st_mode)
        except OSError:
            raise LeaderlabError(f"no such network file: {str(path)!r}") from None
        raise LeaderlabError(f"network file {str(path)!r} is {kind}, not a regular file")
    try:
        if fmt == "npz":
            return _load_npz(path)
        if fmt in ("edgelist", "csv"):
            return _load_edgelist(path, "," if fmt == "csv" else None)
        return _load_graphml(path)
    except LeaderlabError as exc:
        if str(path) in str(exc):
            raise
        raise LeaderlabError(f"{str(path)!r}: {exc}") from None
    except MemoryError:
        raise LeaderlabError(f"cannot read {str(path)!r}: out of memory") from None
    except Exception as exc:  # a corrupt file: name the file and what went wrong
        raise LeaderlabError(f"cannot read {str(path)!r} as {fmt}: {exc}") from None


_NPZ_REQUIRED = ("n", "indptr", "indices", "data")


def _npz_headers(path):
    """``{name: (shape, dtype, nbytes)}`` from the .npy headers inside the archive, read
    without loading any array (a few compressed bytes can declare gigabytes of zeros)."""
    import zipfile

    out = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            with zf.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                else:
                    raise LeaderlabError(f"{str(path)!r}: array {info.filename!r} has .npy format "
                                         f"version {version}, expected 1.0 or 2.0")
                header = fh.tell()
            nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if dtype.hasobject:
                raise LeaderlabError(f"{str(path)!r}: array {info.filename!r} holds Python objects")
            if info.file_size - header != nbytes:
                raise LeaderlabError(f"{str(path)!r}: array {info.filename!r} declares shape {shape} "
                                     f"({nbytes} bytes) but holds {info.file_size - header} bytes")
            out[info.filename[:-4]] = (tuple(shape), dtype, nbytes)
    return out


def _load_npz(path):
    from ._network import check_compressed, network_bytes

    where = str(path)
    heads = _npz_headers(path)
    missing = set(_NPZ_REQUIRED) - set(heads)
    if missing:
        raise LeaderlabError(f"{where!r} is not a leaderlab network file (missing {sorted(missing)})")
    shape, dtype, _ = heads["n"]
    if int(np.prod(shape, dtype=object)) != 1 or dtype.kind not in "iu":
        raise LeaderlabError(f"{where!r}: n must be one integer, got {dtype} with shape {shape}")
    for name in ("indptr", "indices"):
        if heads[name][1].kind not in "iu" or len(heads[name][0]) != 1:
            raise LeaderlabError(f"{where!r}: {name} must be a 1-D integer array, got "
                                 f"{heads[name][1]} with shape {heads[name][0]}")
    if len(heads["data"][0]) != 1:
        raise LeaderlabError(f"{where!r}: data must be 1-D, got shape {heads['data'][0]}")
    if heads["data"][1].kind == "c":
        raise LeaderlabError(f"{where!r}: the weights are complex ({heads['data'][1]}): they must be real")
    if heads["data"][1].kind not in "biuf":
        raise LeaderlabError(f"{where!r}: data must be real numbers, got {heads['data'][1]}")
    with np.load(path, allow_pickle=False) as z:
        if "format_version" in z.files:
            version = z["format_version"]
            if version.size != 1 or version.dtype.kind not in "iu" or int(version.ravel()[0]) > _FORMAT_VERSION:
                raise LeaderlabError(f"{where!r}: format_version {version.tolist()!r} is not one this "
                                     f"leaderlab reads (<= {_FORMAT_VERSION}); upgrade leaderlab")
        n = int(z["n"].ravel()[0])
        if n < 1:
            raise LeaderlabError(f"{where!r}: n == {n}: the network is empty (a network needs at least one node)")
        nnz = heads["data"][0][0]
        if heads["indptr"][0] != (n + 1,):
            raise LeaderlabError(f"{where!r}: indptr has shape {heads['indptr'][0]}, must be ({n + 1},) for n == {n}")
        if heads["indices"][0] != (nnz,):
            raise LeaderlabError(f"{where!r}: indices has shape {heads['indices'][0]} but data ({nnz},)")
        if "positions" in heads and heads["positions"][0] != (n, 2):
            raise LeaderlabError(f"{where!r}: positions has shape {heads['positions'][0]}, must be ({n}, 2)")
        arrays = sum(heads[k][2] for k in ("indptr", "indices", "data", "positions") if k in heads)
        check_memory(arrays + network_bytes(n, nnz), f"the network in {where!r} (n == {n}, {nnz} weights)")
        indptr, indices, data = z["indptr"], z["indices"], z["data"]
        check_compressed(indptr, indices, data, n, n, f"{where!r}")
        w = sp.csr_array((data, indices, indptr), shape=(n, n))
        positions = z["positions"] if "positions" in z.files else None
        return Network(w, positions)


def _load_edgelist(path, sep):
    from ._network import network_bytes

    where = str(path)
    n = None
    us, vs, ws = [], [], []
    top = -1
    with open(path) as fh:
        for lineno, line in enumerate(fh, 1):
            line = line.strip()
            if not line:
                continue
            if line.startswith("#"):
                body = line[1:].strip()
                if body.startswith("nodes:"):
                    text = body.split(":", 1)[1].strip()
                    try:
                        declared = int(text)
                    except ValueError:
                        raise LeaderlabError(f"{where!r} line {lineno}: '# nodes:' must be followed by an "
                                             f"integer, got {text!r}") from None
                    if declared < 1:
                        raise LeaderlabError(f"{where!r} line {lineno}: '# nodes: {declared}': the network "
                                             "would be empty (a network needs at least one node)")
                    if n is not None and declared != n:
                        raise LeaderlabError(f"{where!r} line {lineno}: '# nodes: {declared}' contradicts "
                                             f"'# nodes: {n}' above")
                    n = declared
                continue
            parts = line.split(sep) if sep else line.split()
            if len(parts) not in (2, 3):
                raise LeaderlabError(f"{where!r} line {lineno}: expected 'u v [w]', got {line!r}")
            try:
                u, v = int(parts[0]), int(parts[1])
                w = float(parts[2]) if len(parts) == 3 else 1.0
            except ValueError:
                raise LeaderlabError(f"{where!r} line {lineno}: expected 'u v [w]', got {line!r}") from None
            if u < 0 or v < 0:
                raise LeaderlabError(f"{where!r} line {lineno}: negative node id in {line!r}")
            if u == v:
                raise LeaderlabError(f"{where!r} line {lineno}: self-loop {u} - {v}")
            top = max(top, u, v)
            us.append(u)
            vs.append(v)
            ws.append(w)
    m = len(us)
    if n is None:
        if m == 0:
            raise LeaderlabError(f"{where!r} holds no edge and no '# nodes: n' header: the network is empty")
        n = top + 1
        # Every node of a headerless list is in some edge, so n <= 2 m; a little slack keeps
        # small files with a few unlisted (isolated) ids readable.
        limit = 2 * m + 1000
        if n > limit:
            raise LeaderlabError(
                f"{where!r}: node id {top} in a list of {m} edge{'s' if m != 1 else ''}: without a "
                f"'# nodes: n' header ids must stay below 2 x edges + 1000 == {limit}; declare "
                "isolated nodes with a '# nodes: n' line"
            )
    elif top >= n:
        raise LeaderlabError(f"{where!r}: node id {top} is out of range for '# nodes: {n}'")
    check_memory(network_bytes(n, 2 * m), f"the network in {where!r} (n == {n}, {m} edges)")
    u = np.array(us, dtype=np.int64)
    v = np.array(vs, dtype=np.int64)
    w = np.array(ws, dtype=np.float64)
    key = np.minimum(u, v) * n + np.maximum(u, v)
    if np.unique(key).size != key.size:
        raise LeaderlabError(f"{where!r}: an edge is listed twice")
    m = sp.coo_array((np.concatenate([w, w]), (np.concatenate([u, v]), np.concatenate([v, u]))), shape=(n, n))
    return Network(sp.csr_array(m))


def _load_graphml(path):
    import networkx as nx

    where = str(path)
    g = nx.read_graphml(path)
    # networkx reads a directed file as a DiGraph and parallel edges as a MultiGraph; both would
    # be merged silently below, so they are refused here, saying what was found.
    if g.is_directed():
        u, v = next(iter(g.edges()), (None, None))
        example = f", e.g. {u} -> {v}" if u is not None else ""
        raise LeaderlabError(f"{where!r} is a directed graph ({g.number_of_edges()} directed edges{example}): "
                             "leaderlab networks are undirected; write it with edgedefault=\"undirected\"")
    if g.is_multigraph():
        for u, v in g.edges():
            count = g.number_of_edges(u, v)
            if count > 1:
                wts = [d.get("weight", 1.0) for d in g.get_edge_data(u, v).values()]
                raise LeaderlabError(f"{where!r} has parallel edges: {u} - {v} appears {count} times "
                                     f"(weights {', '.join(map(str, wts))}); merge them into one edge")
    if g.number_of_nodes() == 0:
        raise LeaderlabError(f"{where!r} holds no node: the network is empty")
    nodes = list(g.nodes)
    has_xy = nodes and all("x" in g.nodes[v] and "y" in g.nodes[v] for v in nodes)
    if has_xy:
        for v in nodes:
            g.nodes[v]["pos"] = (float(g.nodes[v]["x"]), float(g.nodes[v]["y"]))
    # GraphML keys are strings; number nodes by their integer value when they are 0..n-1.
    try:
        ints = [int(v) for v in nodes]
        if sorted(ints) == list(range(len(nodes))):
            g = nx.relabel_nodes(g, dict(zip(nodes, ints)))
            g = g.subgraph(sorted(g.nodes)).copy()
            h = nx.Graph()
            h.add_nodes_from(sorted(g.nodes(data=True)))
            h.add_edges_from(g.edges(data=True))
            g = h
    except ValueError:
        pass
    return Network.from_networkx(g, weight="weight", pos="pos" if has_xy else None)
