"""The results database: one SQLite file per run, safe against crashes, written by one process.

Schema
------
``runs``: one row, the run. ``config`` is the resolved configuration as JSON (infinities as
``"inf"``, read back as inf), ``config_hash``
its :func:`leaderlab.experiments._config.config_hash`, ``versions`` the library versions as JSON, ``started``
and ``finished`` ISO-8601 UTC times (``finished`` NULL until every task is stored),
``wall_seconds`` the computing time summed over sessions.

Schema version 3 (a row's key columns are its primary key, so writing a row twice is harmless:
``INSERT OR IGNORE``):

- ``tasks``: one row per (repetition, k, method): ``network_seed, attempt, leaders`` (a JSON
  list), ``selection_seconds``.
- ``simulations``: one row per (task, model): ``rate, time`` (NULL when the run did not
  converge, read back as ``inf``), ``steps, converged, status`` (a code of
  :data:`leaderlab._declare.STATUSES`), ``reason, simulation_seconds, max_speed``.
- ``measurements``: one row per (task, model, name): ``value`` (REAL; bools 0/1; ``inf`` kept,
  e.g. a settle time never reached; a missing value is not stored): each model's declared
  observables, and the config's objectives once per task under ``model = ''``.
- ``declarations``: what the measurements are, as the models and objectives declared them when
  the run was opened (``model, name, role, unit, better, kind, time, description``), so that the
  file describes itself where a model's package is not installed.
- ``results``: a view with the core columns of schema 2's table, for SQL written against it.

Schemas 1 and 2 had one wide ``results`` table (schema 2 added the ``physical`` model's six
columns). Such a file is migrated in place, in one transaction, when it is opened for writing,
and when it is read where it can be written (see :func:`read_results`); a crash during the
migration leaves it as it was. :func:`read_results` returns the wide table of schema 2 from
every file, then the status and a column per other observable and objective.

The file is in WAL mode; rows are written in batches, each one transaction, so a process killed
at any moment (even by SIGKILL) leaves every committed batch intact and nothing half-written.

One writer at a time: :class:`ResultsDB` holds an exclusive lock on ``<db>.lock`` (``flock``,
released by the system when the process ends, however it ends), which names the holder's pid.
Readers take it only while they migrate an old file. A database in a directory this process cannot write is opened read-only
(``immutable`` when no write-ahead log is pending). Any SQLite error, a damaged file included,
becomes a one-line :class:`~leaderlab.LeaderlabError` naming the file.
"""

import contextlib
import datetime as _dt
import json
import math
import os
import sqlite3
from pathlib import Path

from .._declare import (CONVERGED, DIVERGED, INFEASIBLE, LEADERLESS, MAX_STEPS, OVERFLOW, SELECTION_FAILED,
                        SETTLED, json_safe)
from .._errors import LeaderlabError
from ._config import decode_config

__all__ = ["ResultsDB", "read_results", "read_run_info", "read_declarations", "RESULT_COLUMNS",
           "CORE_COLUMNS", "library_versions", "status_from_reason"]

SCHEMA_VERSION = 3

#: The wide table's columns before models declared their observables (schema 2): every one of
#: them is in every :func:`read_results` table, with its meaning then.
RESULT_COLUMNS = (
    "run_id", "repetition", "k", "method", "model", "network_seed", "attempt", "leaders", "rate",
    "time", "steps", "converged", "reason", "selection_seconds", "simulation_seconds", "max_speed",
    "feasible", "settle_time", "residual_error", "contacts", "min_distance", "leader_displacement",
)

#: Columns of every table :func:`read_results` returns: :data:`RESULT_COLUMNS` and the status.
CORE_COLUMNS = RESULT_COLUMNS + ("status",)

#: The ``physical`` model's observables, columns of their own in schema 2 (name, kind), in order.
SCHEMA2_OBSERVABLES = (
    ("feasible", "bool"), ("settle_time", "float"), ("residual_error", "float"), ("contacts", "int"),
    ("min_distance", "float"), ("leader_displacement", "float"),
)

# The core columns as schema 3 stores them (the schema-2 body columns are measurements).
_STORED_COLUMNS = tuple(c for c in CORE_COLUMNS if c not in dict(SCHEMA2_OBSERVABLES))
_TASK_KEY = ("run_id", "repetition", "k", "method")
_ROW_ORDER = "run_id, repetition, k, method, model"
_TASK_COLUMNS = _TASK_KEY + ("network_seed", "attempt", "leaders", "selection_seconds")
_SIMULATION_COLUMNS = _TASK_KEY + ("model", "rate", "time", "steps", "converged", "status", "reason",
                                   "simulation_seconds", "max_speed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    config TEXT NOT NULL,
    config_hash TEXT NOT NULL UNIQUE,
    versions TEXT NOT NULL,
    started TEXT NOT NULL,
    finished TEXT,
    wall_seconds REAL NOT NULL DEFAULT 0,
    n_tasks INTEGER NOT NULL,
    n_rows INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS tasks (
    run_id INTEGER NOT NULL REFERENCES runs(run_id),
    repetition INTEGER NOT NULL,
    k INTEGER NOT NULL,
    method TEXT NOT NULL,
    network_seed INTEGER NOT NULL,
    attempt INTEGER NOT NULL,
    leaders TEXT NOT NULL,
    selection_seconds REAL,
    PRIMARY KEY (run_id, repetition, k, method)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS simulations (
    run_id INTEGER NOT NULL,
    repetition INTEGER NOT NULL,
    k INTEGER NOT NULL,
    method TEXT NOT NULL,
    model TEXT NOT NULL,
    rate REAL,
    time REAL,
    steps INTEGER,
    converged INTEGER NOT NULL,
    status TEXT,
    reason TEXT,
    simulation_seconds REAL,
    max_speed REAL,
    PRIMARY KEY (run_id, repetition, k, method, model),
    FOREIGN KEY (run_id, repetition, k, method) REFERENCES tasks (run_id, repetition, k, method)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS measurements (
    run_id INTEGER NOT NULL,
    repetition INTEGER NOT NULL,
    k INTEGER NOT NULL,
    method TEXT NOT NULL,
    model TEXT NOT NULL,
    name TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (run_id, repetition, k, method, model, name)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS declarations (
    run_id INTEGER NOT NULL,
    model TEXT NOT NULL,
    name TEXT NOT NULL,
    role TEXT NOT NULL,
    unit TEXT NOT NULL,
    better TEXT NOT NULL,
    kind TEXT NOT NULL,
    time INTEGER NOT NULL,
    description TEXT NOT NULL,
    PRIMARY KEY (run_id, model, name)
);
CREATE VIEW IF NOT EXISTS results AS
    SELECT s.run_id, s.repetition, s.k, s.method, s.model, t.network_seed, t.attempt, t.leaders,
           s.rate, s.time, s.steps, s.converged, s.reason, t.selection_seconds,
           s.simulation_seconds, s.max_speed, s.status
    FROM simulations AS s JOIN tasks AS t
         ON t.run_id = s.run_id AND t.repetition = s.repetition AND t.k = s.k AND t.method = s.method;
"""


def _now():
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def library_versions():
    """Versions of Python and of every library that can change a result."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for dist in ("leaderlab", "numpy", "scipy", "scikit-learn", "numba", "llvmlite", "pyamg", "networkx",
                 "threadpoolctl", "pymunk", "pandas", "matplotlib"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out


def _finite_or_none(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _describe(path, exc, doing):
    text = str(exc)
    low = text.lower()
    if "full" in low:
        return (f"cannot write results database {str(path)!r}: the disk is full ({text}); the rows "
                "already committed are intact")
    if "not a database" in low:
        return (f"cannot use results database {str(path)!r}: it is not an SQLite database, or it is "
                f"damaged ({text})")
    if "malformed" in low or "corrupt" in low:
        return (f"cannot use results database {str(path)!r}: it is damaged ({text}); restore it from a "
                "copy, or start again with another --db")
    if "readonly" in low or "read-only" in low:
        return f"cannot write results database {str(path)!r}: it is read-only ({text})"
    if "locked" in low or "busy" in low:
        return f"results database {str(path)!r} is locked by another process ({text})"
    return f"cannot {doing} results database {str(path)!r}: {text}"


@contextlib.contextmanager
def _sqlite_errors(path, doing="read"):
    """Turn SQLite's errors (and malformed stored values) into one-line LeaderlabErrors."""
    try:
        yield
    except sqlite3.DatabaseError as exc:
        raise LeaderlabError(_describe(path, exc, doing)) from None
    except (json.JSONDecodeError, TypeError, KeyError, IndexError) as exc:
        raise LeaderlabError(f"results database {str(path)!r} holds malformed run information "
                             f"({type(exc).__name__}: {exc})") from None


def _loads(text, path, what):
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, TypeError) as exc:
        raise LeaderlabError(f"results database {str(path)!r}: the stored {what} is not valid JSON ({exc})") from None
    if what == "config" and not isinstance(value, dict):
        raise LeaderlabError(f"results database {str(path)!r}: the stored config is not a table")
    return value


def _writable_dir(directory):
    """Whether this process can create files in ``directory`` (asked of the file system, not of
    permission bits: root may write anywhere but a read-only mount)."""
    import tempfile

    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".leaderlab-probe-")
    except OSError:
        return False
    os.close(fd)
    os.unlink(tmp)
    return True


def _read_uri(path):
    """The URI to read ``path``: read-write where possible (the last connection to close then
    checkpoints the WAL and removes the -wal and -shm files, which a read-only one cannot do);
    read-only where the file or directory cannot be written, and ``immutable`` there when no
    write-ahead log is pending (a read-only connection to a WAL database must otherwise create
    the -shm file, which fails in a read-only directory)."""
    # as_uri percent-encodes the path ("?" or "#" in a name would end it otherwise).
    uri = path.resolve().as_uri()
    if os.access(path, os.W_OK) and _writable_dir(path.resolve().parent):
        return f"{uri}?mode=rw"
    wal = Path(str(path) + "-wal")
    if not wal.exists() or wal.stat().st_size == 0:
        return f"{uri}?mode=ro&immutable=1"
    return f"{uri}?mode=ro"


def _tables(conn):
    return {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}


def _connect(path, *, create):
    from .._files import kind_of

    path = Path(path)
    if path.exists() and not path.is_file():
        raise LeaderlabError(f"results database {str(path)!r} is {kind_of(path.stat().st_mode)}, "
                             "not a regular file")
    if not create and not path.is_file():
        raise LeaderlabError(f"results database {str(path)!r} does not exist")
    if create:
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise LeaderlabError(f"cannot write results database {str(path)!r}: "
                                 f"directory {str(parent)!r} does not exist")
        if path.is_dir():
            raise LeaderlabError(f"cannot use {str(path)!r} as results database: it is a directory")
    try:
        if create:
            conn = sqlite3.connect(str(path), timeout=30.0)
        else:
            conn = sqlite3.connect(_read_uri(path), uri=True, timeout=30.0)
        conn.execute("PRAGMA busy_timeout = 30000")
        # Structure damage (overwritten bytes) is found here, not halfway through a report.
        check = conn.execute("PRAGMA quick_check").fetchall()
        if check != [("ok",)]:
            conn.close()
            raise LeaderlabError(f"cannot use results database {str(path)!r}: it is damaged (SQLite quick_check: "
                                 f"{'; '.join(' '.join(str(r[0]).split()) for r in check[:3])}); restore it from a copy, "
                                 "or start again with another --db")
        if create:
            existing = _tables(conn)
            if existing and "runs" not in existing:
                conn.close()
                raise LeaderlabError(f"{str(path)!r} is an SQLite file but not a leaderlab results database")
            mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":  # pragma: no cover - e.g. some network file systems
                raise LeaderlabError(f"results database {str(path)!r}: cannot enable WAL mode")
            conn.execute("PRAGMA synchronous = NORMAL")
            if "results" in existing:
                _migrate(conn)
            else:
                with conn:
                    conn.executescript(_SCHEMA)
                    conn.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        tables = _tables(conn)
    except sqlite3.DatabaseError as exc:
        raise LeaderlabError(_describe(path, exc, "open")) from None
    if "runs" not in tables or not tables & {"results", "simulations"}:
        conn.close()
        raise LeaderlabError(f"{str(path)!r} is an SQLite file but not a leaderlab results database")
    return conn


def _is_old(conn):
    """Whether the file is of schema 1 or 2 (a ``results`` table of wide rows)."""
    return "results" in _tables(conn)


# How the previous releases' runs ended, told by their fixed reasons (schemas 1 and 2 stored no
# status): read once, when such a file is migrated or read as it is. Nothing else parses reasons.
_REASON_STATUS = (
    ("selection failed", SELECTION_FAILED),
    ("in components without a leader", LEADERLESS),
    ("explicit euler is unstable", DIVERGED),
    ("too large for float64", OVERFLOW),
    ("limit infeasible with bodies", INFEASIBLE),
    ("settled before reaching the limit", SETTLED),
    ("criterion not met within max_steps", MAX_STEPS),
    ("is beyond the horizon", MAX_STEPS),
)


def status_from_reason(converged, reason):
    """The status code of a row stored without one (schemas 1 and 2), from its reason; None
    when the reason is not one the previous releases wrote."""
    if converged:
        return CONVERGED
    low = str(reason or "").lower()
    for words, status in _REASON_STATUS:
        if words in low:
            return status
    return None


def _schema2_declarations(labels):
    """The declarations of schema 2's body columns for the model labels that filled them: the
    ``physical`` model's where it is installed, else the columns' kinds alone."""
    try:
        from ..dynamics._registry import model_observables

        known = {o.name: o.to_dict() for o in model_observables("physical")}
    except Exception:  # noqa: BLE001 - the file must migrate whatever this installation holds
        known = {}
    out = []
    for label in labels:
        for name, kind in SCHEMA2_OBSERVABLES:
            d = known.get(name) or {"name": name, "unit": "", "better": "none", "kind": kind, "time": False,
                                    "description": "a column of schema 2"}
            out.append(dict(d, model=label, role="observable"))
    return out


def _legacy_rows(conn, order="rowid"):
    """The rows of a schema 1 or 2 ``results`` table, as stored, every column of
    :data:`RESULT_COLUMNS` (a schema-1 file's body columns None), in the order given."""
    have = {r[1] for r in conn.execute("PRAGMA table_info(results)")}
    cols = [c if c in have else f"NULL AS {c}" for c in RESULT_COLUMNS]
    return conn.execute(f"SELECT {', '.join(cols)} FROM results ORDER BY {order}").fetchall()


def _migrate(conn):
    """Bring a schema 1 or 2 database to :data:`SCHEMA_VERSION`, in place and in one transaction
    (a crash leaves the old file as it was): the wide rows split into tasks, simulations (with
    the status their reason tells) and measurements (the body columns), the declarations of the
    body columns recorded, the old table replaced by a view of the new ones."""
    index = {c: i for i, c in enumerate(RESULT_COLUMNS)}
    statements = [st for st in _SCHEMA.split(";") if st.strip()]
    view = [st for st in statements if "CREATE VIEW" in st]
    conn.execute("BEGIN IMMEDIATE")
    try:
        for st in statements:
            if st not in view:
                conn.execute(st)
        rows = _legacy_rows(conn)
        tasks, sims, meas, bodies = [], [], [], {}
        for r in rows:
            key = tuple(r[index[c]] for c in _TASK_KEY)
            tasks.append(key + tuple(r[index[c]] for c in ("network_seed", "attempt", "leaders", "selection_seconds")))
            converged, reason, model = r[index["converged"]], r[index["reason"]], r[index["model"]]
            sims.append(key + (model, r[index["rate"]], r[index["time"]], r[index["steps"]], converged,
                               status_from_reason(converged, reason), reason, r[index["simulation_seconds"]],
                               r[index["max_speed"]]))
            if r[index["feasible"]] is None:
                continue  # not a body row
            bodies.setdefault(key[0], {}).setdefault(model, None)
            for name, _ in SCHEMA2_OBSERVABLES:
                v = r[index[name]]
                if v is None and name == "settle_time":
                    v = math.inf  # schema 2 stored "never settled" as NULL
                if v is not None:
                    meas.append(key + (model, name, v))
        conn.executemany(f"INSERT OR IGNORE INTO tasks ({', '.join(_TASK_COLUMNS)}) "
                         f"VALUES ({', '.join('?' * len(_TASK_COLUMNS))})", tasks)
        conn.executemany(f"INSERT OR IGNORE INTO simulations ({', '.join(_SIMULATION_COLUMNS)}) "
                         f"VALUES ({', '.join('?' * len(_SIMULATION_COLUMNS))})", sims)
        conn.executemany("INSERT OR IGNORE INTO measurements VALUES (?, ?, ?, ?, ?, ?, ?)", meas)
        for run_id, labels in bodies.items():
            _insert_declarations(conn, run_id, _schema2_declarations(labels))
        conn.execute("DROP TABLE results")
        for st in view:
            conn.execute(st)
        conn.execute("INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        conn.commit()
    except BaseException:
        conn.rollback()
        raise
    # The old table's pages are free now (half the file): give them back. Not needed for
    # anything else, so a failure (a disk too full for the copy VACUUM makes) is no error.
    try:
        conn.execute("VACUUM")
    except sqlite3.OperationalError:
        pass


def _insert_declarations(conn, run_id, declarations):
    conn.executemany(
        "INSERT OR IGNORE INTO declarations (run_id, model, name, role, unit, better, kind, time, description) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        [(run_id, d["model"], d["name"], d["role"], d["unit"], d["better"], d["kind"], int(bool(d["time"])),
          d["description"]) for d in declarations])


def _measured(value):
    """A measurement as stored (REAL; bools as 0/1), or None for a missing one (not stored)."""
    if value is None:
        return None
    value = float(value)
    return None if math.isnan(value) else value


class ResultsDB:
    """A results database opened for writing by the sweep's client process.

    Use :meth:`open_run` once, then :meth:`write` batches of rows; :meth:`close` at the end.
    """

    def __init__(self, path):
        self.path = Path(path)
        self._conn = None
        self._lock = WriterLock(self.path)
        try:
            self._conn = _connect(self.path, create=True)
        except BaseException:
            self._lock.release()
            raise
        self.run_id = None

    # -- the run --------------------------------------------------------------------------------
    def open_run(self, config, config_hash, *, n_tasks, n_rows, versions=None):
        """Create the run, or check that the stored one has the same config; return run_id."""
        from ._config import config_diff

        with _sqlite_errors(self.path):
            row = self._conn.execute("SELECT run_id, config_hash, config FROM runs ORDER BY run_id").fetchall()
        if row:
            run_id, stored_hash, stored = row[0]
            if stored_hash != config_hash:
                diff = config_diff(_loads(stored, self.path, "config"), config)
                what = ", ".join(diff[:6]) + (" ..." if len(diff) > 6 else "") if diff else "the config"
                raise LeaderlabError(
                    f"{str(self.path)!r} holds a run with a different config (differs in: {what}); "
                    "use another --db file, or the config it was started with "
                    "(see: leaderlab summary --config)"
                )
            self.run_id = run_id
            self._declare(config)
            return run_id
        try:
            with self._conn:
                cur = self._conn.execute(
                    "INSERT INTO runs (name, config, config_hash, versions, started, n_tasks, n_rows) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (config["name"], json.dumps(json_safe(config)), config_hash,
                     json.dumps(versions or library_versions(), sort_keys=True), _now(), n_tasks, n_rows),
                )
        except sqlite3.DatabaseError as exc:
            raise LeaderlabError(_describe(self.path, exc, "write")) from None
        self.run_id = cur.lastrowid
        self._declare(config)
        return self.run_id

    def _declare(self, config):
        """Record what the config's rows measure (its models' observables, its objectives), so
        that the file describes itself without the models' packages."""
        from ._tasks import declarations_of

        declared = declarations_of(config)
        if declared:
            with _sqlite_errors(self.path, "write"), self._conn:
                _insert_declarations(self._conn, self.run_id, declared)

    def stored_versions(self):
        with _sqlite_errors(self.path):
            (text,) = self._conn.execute("SELECT versions FROM runs WHERE run_id = ?", (self.run_id,)).fetchone()
        versions = _loads(text, self.path, "versions")
        if not isinstance(versions, dict):
            raise LeaderlabError(f"results database {str(self.path)!r}: the stored versions are not a table")
        return versions

    def done_keys(self):
        """``{(repetition, k, method, model), ...}`` already stored for this run."""
        with _sqlite_errors(self.path):
            cur = self._conn.execute(
                "SELECT repetition, k, method, model FROM simulations WHERE run_id = ?", (self.run_id,)
            )
            return set(cur.fetchall())

    def add_wall_seconds(self, seconds, *, finished):
        with _sqlite_errors(self.path, "write"), self._conn:
            self._conn.execute(
                "UPDATE runs SET wall_seconds = wall_seconds + ?, finished = CASE WHEN ? AND finished IS NULL "
                "THEN ? ELSE finished END WHERE run_id = ?",
                (float(seconds), bool(finished), _now(), self.run_id),
            )

    # -- rows -----------------------------------------------------------------------------------
    def write(self, rows):
        """Store rows in one transaction; rows already stored are left as they are.

        A row is one (task, model): the task's ``repetition, k, method, network_seed, attempt,
        leaders, selection_seconds``, the simulation's ``model, rate, time, steps, converged,
        status`` (optional: told from the reason when absent), ``reason, simulation_seconds,
        max_speed``, and the dicts ``observables`` (the model's) and ``objectives`` (the task's,
        the same in every row of it). Returns the number of (task, model) rows inserted.
        """
        if not rows:
            return 0
        tasks, sims, meas = [], [], []
        for r in rows:
            key = (self.run_id, int(r["repetition"]), int(r["k"]), str(r["method"]))
            model = str(r["model"])
            converged = bool(r["converged"])
            status = r.get("status") or status_from_reason(converged, r["reason"])
            tasks.append(key + (int(r["network_seed"]), int(r["attempt"]), r["leaders"],
                                _finite_or_none(r["selection_seconds"])))
            sims.append(key + (model, _finite_or_none(r["rate"]),
                               None if not converged else _finite_or_none(r["time"]),
                               None if r["steps"] is None else int(r["steps"]), int(converged), status,
                               r["reason"], _finite_or_none(r["simulation_seconds"]),
                               _finite_or_none(r.get("max_speed"))))
            for owner, values in ((model, r.get("observables")), ("", r.get("objectives"))):
                for name, value in (values or {}).items():
                    value = _measured(value)
                    if value is not None:
                        meas.append(key + (owner, str(name), value))
        with _sqlite_errors(self.path, "write"), self._conn:
            self._conn.executemany(f"INSERT OR IGNORE INTO tasks ({', '.join(_TASK_COLUMNS)}) "
                                   f"VALUES ({', '.join('?' * len(_TASK_COLUMNS))})", tasks)
            before = self._conn.total_changes
            self._conn.executemany(f"INSERT OR IGNORE INTO simulations ({', '.join(_SIMULATION_COLUMNS)}) "
                                   f"VALUES ({', '.join('?' * len(_SIMULATION_COLUMNS))})", sims)
            inserted = self._conn.total_changes - before
            self._conn.executemany("INSERT OR IGNORE INTO measurements VALUES (?, ?, ?, ?, ?, ?, ?)", meas)
        return inserted

    def close(self):
        if self._conn is not None:
            try:
                self._conn.close()
            except sqlite3.Error:  # pragma: no cover - closing a damaged file
                pass
            self._conn = None
        self._lock.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class WriterLock:
    """An exclusive ``flock`` on ``<db>.lock`` holding the writer's pid, for as long as the
    database is open for writing. The system releases it when the process ends, however it
    ends (no stale locks); the file is removed on a clean release."""

    def __init__(self, db_path):
        import fcntl

        self.path = Path(str(db_path) + ".lock")
        directory = self.path.parent if str(self.path.parent) else Path(".")
        if not directory.is_dir():
            raise LeaderlabError(f"cannot write results database {str(db_path)!r}: "
                                 f"directory {str(directory)!r} does not exist")
        if Path(db_path).is_dir():
            raise LeaderlabError(f"cannot use {str(db_path)!r} as results database: it is a directory")
        if not _writable_dir(directory):
            raise LeaderlabError(f"cannot write results database {str(db_path)!r}: directory "
                                 f"{str(directory)!r} is not writable")
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise LeaderlabError(f"cannot create the lock file {str(self.path)!r}: {exc.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise LeaderlabError(
                    f"results database {str(db_path)!r} is being written by another leaderlab process "
                    f"(pid {holder}, lock {str(self.path)!r}); wait for it to finish, stop it, or use "
                    "another --db") from None
            # The holder before us may have removed the file after we opened it: then this lock
            # is on a file nobody else can see; take the lock on the current one instead.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self):
        fd, self._fd = getattr(self, "_fd", None), None
        if fd is None:
            return
        try:
            os.unlink(self.path)  # while still holding it, so no one locks a file we remove
        except OSError:
            pass
        os.close(fd)


def read_run_info(path):
    """The run stored in a results database.

    Returns
    -------
    dict
        ``config`` (the resolved config), ``config_hash``, ``versions`` (dict), ``started``,
        ``finished`` (None while tasks are missing), ``wall_seconds``, and also ``run_id``,
        ``name``, ``n_tasks``, ``n_rows`` (expected) and ``rows`` (stored).
    """
    conn = _connect(path, create=False)
    try:
        with _sqlite_errors(path):
            row = conn.execute(
                "SELECT run_id, name, config, config_hash, versions, started, finished, wall_seconds, "
                "n_tasks, n_rows FROM runs ORDER BY run_id"
            ).fetchone()
            if row is None:
                raise LeaderlabError(f"results database {str(path)!r} holds no run")
            (stored,) = conn.execute("SELECT COUNT(*) FROM results WHERE run_id = ?", (row[0],)).fetchone()
    finally:
        conn.close()
    versions = _loads(row[4], path, "versions")
    try:
        wall = float(row[7])
    except (TypeError, ValueError):
        raise LeaderlabError(f"results database {str(path)!r}: wall_seconds {row[7]!r} is not a number") from None
    return {
        "run_id": row[0], "name": row[1], "config": decode_config(_loads(row[2], path, "config")),
        "config_hash": row[3],
        "versions": versions if isinstance(versions, dict) else {}, "started": row[5], "finished": row[6],
        "wall_seconds": wall, "n_tasks": row[8], "n_rows": row[9], "rows": int(stored),
    }


def _migrate_if_free(conn, path):
    """Migrate a schema 1 or 2 file in place when this process may write it and no writer holds
    it (a writer of an older release would find its table gone); True when it did. A file
    without write permission is read as it is even by root, who could write it: its owner made
    it read-only (a baseline, say)."""
    if not os.stat(path).st_mode & 0o222:
        return False
    try:
        lock = WriterLock(path)
    except LeaderlabError:
        return False  # held, or a directory we cannot write: read the file as it is
    try:
        _migrate(conn)
        return True
    except sqlite3.OperationalError:
        return False  # read-only file or mount, or busy: read it as it is
    finally:
        lock.release()


def read_results(path, *, migrate=True):
    """All result rows of a results database as a pandas DataFrame, one row per (task, model).

    Columns: ``run_id, repetition, k, method, model, network_seed, attempt, leaders`` (JSON list
    as text), ``rate, time`` (seconds; ``inf`` if not converged), ``steps, converged`` (bool),
    ``reason`` (text or None), ``selection_seconds, simulation_seconds, max_speed``, and for robots
    with bodies ``feasible`` (bool; None for the other models), ``settle_time`` (s; ``inf`` if
    the run did not settle, NaN for the other models), ``residual_error, min_distance,
    leader_displacement`` (m) and ``contacts`` (NaN for the other models): :data:`RESULT_COLUMNS`,
    as every release has returned them. Then ``status`` (a code of
    :data:`leaderlab._declare.STATUSES`; told from the reason for rows stored before there was
    one, None where it does not tell), and one column per other observable and objective the
    file holds (declaration order): observables of a model on its rows (missing values None for
    ``bool`` ones, NaN for numbers on the others), objectives on every row of their task.
    ``df.attrs["declarations"]`` lists the declarations the file holds (dicts with ``name,
    model, role, unit, better, kind, time, description``; objectives with ``model = ""``). Rows
    are sorted by repetition, k, method, model.

    A file of schema 1 or 2 is migrated to schema 3 in place when it can be written (and no
    writer holds it); otherwise, or with ``migrate=False`` (for tools that must leave a file as
    it is, such as ``benchmarks/compare_results.py`` on a baseline), it is read as it is, with
    the same columns.
    """
    import numpy as np
    import pandas as pd

    conn = _connect(path, create=False)
    try:
        with _sqlite_errors(path):
            if _is_old(conn) and not (migrate and _migrate_if_free(conn, path)):
                data, measurements, declared = _legacy_rows(conn, _ROW_ORDER), [], None
            else:
                data = conn.execute(
                    "SELECT s.run_id, s.repetition, s.k, s.method, s.model, t.network_seed, t.attempt, t.leaders, "
                    "s.rate, s.time, s.steps, s.converged, s.reason, t.selection_seconds, s.simulation_seconds, "
                    "s.max_speed, s.status FROM simulations AS s JOIN tasks AS t ON t.run_id = s.run_id AND "
                    "t.repetition = s.repetition AND t.k = s.k AND t.method = s.method "
                    f"ORDER BY {', '.join('s.' + c for c in _ROW_ORDER.split(', '))}").fetchall()
                measurements = conn.execute(
                    "SELECT run_id, repetition, k, method, model, name, value FROM measurements").fetchall()
                declared = _read_declarations(conn)
    finally:
        conn.close()
    try:
        if declared is None:  # schema 1 or 2, read as it is
            df = _results_frame(data, list(RESULT_COLUMNS), np, pd, legacy=True)
            labels = df.loc[df["feasible"].notna(), "model"].unique()
            declared = _schema2_declarations(labels)
        else:
            df = _results_frame(data, list(_STORED_COLUMNS), np, pd, measurements=measurements,
                                declared=declared)
    except (ValueError, TypeError, OverflowError) as exc:
        raise LeaderlabError(f"results database {str(path)!r} holds malformed result rows ({exc})") from None
    df.attrs["declarations"] = declared
    return df


def _read_declarations(conn):
    rows = conn.execute("SELECT model, name, role, unit, better, kind, time, description FROM declarations "
                        "ORDER BY rowid").fetchall()
    return [{"model": m, "name": n, "role": r, "unit": u, "better": b, "kind": k, "time": bool(t),
             "description": d} for m, n, r, u, b, k, t, d in rows]


def read_declarations(path):
    """What a results database measures beyond the core columns: the declarations it holds
    (see :func:`read_results`), also for a file whose models' packages are not installed."""
    conn = _connect(path, create=False)
    try:
        with _sqlite_errors(path):
            if _is_old(conn):
                labels = [r[0] for r in conn.execute("SELECT DISTINCT model FROM results WHERE "
                                                     "feasible IS NOT NULL")] if "feasible" in {
                    r[1] for r in conn.execute("PRAGMA table_info(results)")} else []
                return _schema2_declarations(labels)
            return _read_declarations(conn)
    finally:
        conn.close()


def _results_frame(data, cols, np, pd, *, legacy=False, measurements=(), declared=()):
    df = pd.DataFrame.from_records(data, columns=cols)
    for col in ("run_id", "repetition", "k", "network_seed", "attempt", "steps"):
        df[col] = df[col].astype(np.int64) if len(df) and df[col].notna().all() else df[col].astype("Int64")
    for col in ("rate", "time", "selection_seconds", "simulation_seconds", "max_speed"):
        df[col] = pd.to_numeric(df[col], errors="coerce").astype(np.float64)
    df["converged"] = df["converged"].astype(bool)
    df.loc[~df["converged"], "time"] = np.inf
    df["reason"] = df["reason"].astype(object).where(df["reason"].notna(), None)
    for col in ("method", "model", "leaders"):
        df[col] = df[col].astype(object)
    kinds = dict(SCHEMA2_OBSERVABLES)
    if legacy:
        for col in kinds:
            if kinds[col] != "bool":
                df[col] = pd.to_numeric(df[col], errors="coerce").astype(np.float64)
        bodies = df["feasible"].notna()
        df.loc[bodies & df["settle_time"].isna(), "settle_time"] = np.inf
        df["feasible"] = _bools(df["feasible"], np)
        df["status"] = pd.Series([status_from_reason(c, r) for c, r in zip(df["converged"], df["reason"])],
                                 index=df.index, dtype=object)
        extra = []
    else:
        # Observables and objectives, one column each: the schema-2 ones where they always were.
        seen = {}
        for d in declared:
            seen.setdefault(d["name"], set()).add(d["kind"])
        extra = [n for n in seen if n not in kinds]
        extra += sorted({m[5] for m in measurements} - set(seen) - set(kinds))
        for name in extra:
            ks = seen.get(name, {"float"})
            kinds[name] = ks.pop() if len(ks) == 1 else "float"
        df = _with_measurements(df, measurements, list(kinds), np, pd)
        for name, kind in kinds.items():
            df[name] = _bools(df[name], np) if kind == "bool" else pd.to_numeric(df[name], errors="coerce").astype(np.float64)
        df["status"] = df["status"].astype(object).where(df["status"].notna(), None)
    return df[list(CORE_COLUMNS) + extra]


def _bools(col, np):
    """A column of 0/1 (or bools) with missing values: Python bools, None where missing."""
    present = col.notna()
    out = col.astype(object).where(present, None)
    out[present] = [bool(int(v)) for v in col[present]]
    return out


def _with_measurements(df, measurements, names, np, pd):
    """``df`` with one column per name: each row's measurement of its own model, and the
    task-level ones (``model = ""``, the objectives) on every row of the task."""
    keys = ["run_id", "repetition", "k", "method"]
    m = pd.DataFrame.from_records(measurements, columns=keys + ["model", "name", "value"])
    for name in names:
        df[name] = np.nan
    if not len(m):
        return df
    for col in ("run_id", "repetition", "k"):
        m[col] = m[col].astype(np.int64)
    m["method"] = m["method"].astype(object)
    m["model"] = m["model"].astype(object)
    per_model = m[m["model"] != ""].pivot(index=keys + ["model"], columns="name", values="value")
    per_task = m[m["model"] == ""].pivot(index=keys, columns="name", values="value")
    at = pd.MultiIndex.from_frame(df[keys + ["model"]])
    at_task = pd.MultiIndex.from_frame(df[keys])
    for name in names:
        if name in per_model.columns:
            df[name] = per_model[name].reindex(at).to_numpy()
        if name in per_task.columns:
            got = per_task[name].reindex(at_task).to_numpy()
            df[name] = np.where(np.isnan(got), df[name].to_numpy(dtype=float), got)
    return df
