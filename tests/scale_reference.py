"""References for the tests of selection at scale (issue 26): the paper's density at any size
and the rate by dense LAPACK with its error bound."""

import math

import numpy as np
import scipy.linalg as la

import leaderlab as ll
from leaderlab._threads import one_blas_thread

EPS = np.finfo(float).eps


def paper_network(n, seed, **options):
    """The paper's density at n agents: side 10 sqrt(n / 100) m, radius 3 m."""
    return ll.random_geometric_network(n, side=10 * math.sqrt(n / 100), seed=seed, **options)


def dense_rate(net, leaders):
    """lambda_min(L_FF) by LAPACK on the whole follower block, and LAPACK's error bound."""
    f = np.setdiff1d(np.arange(net.n), leaders)
    a = net.laplacian.toarray()[np.ix_(f, f)]
    with one_blas_thread():  # two BLAS threads on a busy 2-core machine cost 10x (BENCHMARKS.md)
        lam = la.eigh(a, eigvals_only=True, subset_by_index=[0, 0], driver="evx")[0]
    return float(lam), 8 * f.size * EPS * float(np.abs(a).sum(axis=1).max())


def rows_on_one_and_two_workers(cfg, tmp_path):
    """The rows of ``cfg``'s sweep run serially and on 2 worker processes, asserted identical
    (every column but the timings), with a function giving each row's network."""
    from leaderlab.experiments._config import load_config, make_network
    from leaderlab.experiments._results_db import read_results
    from leaderlab.experiments._sweep import run_sweep

    run_sweep(cfg, tmp_path / "s.sqlite", executor="serial", quiet=True)
    run_sweep(cfg, tmp_path / "p.sqlite", executor="processes", workers=2, quiet=True)
    a, b = (read_results(tmp_path / f).drop(columns=["selection_seconds", "simulation_seconds"])
            for f in ("s.sqlite", "p.sqlite"))
    assert a.equals(b)
    network = load_config(cfg)["network"]
    return a, lambda row: make_network(network, seed=int(row["network_seed"]))
