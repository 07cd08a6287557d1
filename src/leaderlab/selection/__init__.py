"""Stage 3, leader selection: ``select_leaders`` and the registry of methods.

Every method is a function ``f(net, k, *, rng, **options)`` returning k sorted int64 node ids,
registered under its name by :func:`register_method` in the module of its family:

- ``_degree``: random, max degree, average degree (the paper's node statistics);
- ``_clustering``: k-means (the paper's method), its max-degree variant, agglomerative, spectral;
- ``_greedy``: the ascending greedy ("choose k-leader"), plain and fast;
- ``_fast_greedy``: the same greedy for sparse networks of millions (filter, screen, LOBPCG race),
  every rate certified; ``fast_greedy`` returns a ``FastGreedyResult`` with the certificates;
- ``_exact_1d``: the exact optimum on paths and rings;
- ``_subset_search``: huge random selection and the exhaustive optimum;
- ``_local_search``: swaps from another method's leaders;
- ``_feasible``: the limit's spacing and the best rate among sets whose limit fits bodies.
- ``_lag``: the hitting-time objectives ``lag`` and ``mean_lag`` and their greedy (moving leaders).

``_scoring`` holds what the rate-based methods share: the exact rate, the tie rule, Cholesky and
Rayleigh-quotient tests; ``_objectives`` the registry of objectives a method can optimise by
name (today ``rate`` and ``spacing``). Importing this package registers every family, in this order.
"""

from ._registry import METHOD_INFO, METHODS, register_method, select_leaders

# Imported for their registrations (the order is the order of ``leaderlab methods``).
from . import _objectives  # noqa: E402,F401
from . import _degree, _clustering, _subset_search, _greedy, _readings, _fast_greedy, _exact_1d, _local_search, _feasible  # noqa: E402,F401
from . import _lag  # noqa: E402,F401
# What another package needs to add a method or an objective (entry points, leaderlab._plugins).
from ._objectives import OBJECTIVES, Objective, objective_score, register_objective  # noqa: E402
from ._fast_greedy import FastGreedyResult, fast_greedy  # noqa: E402

__all__ = ["select_leaders", "register_method", "METHODS", "METHOD_INFO", "OBJECTIVES", "Objective",
           "register_objective", "objective_score", "fast_greedy", "FastGreedyResult"]
