"""Built-in sweep configurations, stored as TOML files in ``leaderlab/experiments/presets/``.

- ``paper``: the paper's grid (its network, k = 1..90, 100 repetitions, the six methods of its
  Algorithms section, models ``euler`` and ``saturated``, error 5e-10 m, dt 1 ms).
- ``paper-quick``: the same with k = 1..9 and 10 repetitions. It shares the root seed of
  ``paper``, so its rows are exactly the corresponding rows of a ``paper`` run.
- ``paper-extended``: k = 1..9, 30 repetitions, the six methods plus ``kmeans_max_degree``,
  ``agglomerative``, ``spectral`` and ``local_search``.
- ``paper-bodies``: the paper's networks for k = 3, 6, 9, its six methods and ``feasible_rate``,
  30 repetitions, ``saturated``, ``physical`` (e-puck2 robots with bodies) and
  ``physical_avoid`` (the same with collision avoidance) on the same networks and leaders.
- ``paper-bodies-quick``: ``paper-bodies`` with k = 9 and 10 repetitions (for
  ``reproduce --quick``); its rows are those of ``paper-bodies``.
- ``paper-formations``: the formation task (the initial shape, spread for bodies, moved 5 m) on
  the paper's networks for k = 1..9, 30 repetitions, the six methods and both other readings,
  ``saturated``, ``epuck2``, ``physical`` and ``physical`` with avoidance on the same networks.
- ``paper-formations-quick``: k = 1, 3, 5, 7, 9, 3 repetitions, without the pushing ``physical``
  (for ``reproduce --quick``); its rows are those of ``paper-formations``.
- ``beyond-paper-motion``: leaders that move (5 cm/s, one direction) and followers with
  inertia (the double integrator at ``k_d = 8``, an acceleration bound), k = 1..9, 30
  repetitions, the six methods, both readings and ``lag_greedy``.
- ``beyond-paper-motion-quick``: the same with k = 1, 3, 5, 7, 9 and 2 repetitions.
- ``tiny``: a smoke test that runs in seconds.
"""

import tomllib
from importlib import resources

from .._errors import LeaderlabError
from ._config import load_config

__all__ = ["PRESETS", "preset", "preset_names", "preset_text", "preset_descriptions"]

# In the order ``leaderlab presets`` lists them.
PRESETS = ("paper", "paper-quick", "paper-extended", "paper-bodies", "paper-bodies-quick", "paper-formations",
           "paper-formations-quick", "beyond-paper-motion", "beyond-paper-motion-quick", "links", "links-quick",
           "tiny")


def preset_names():
    return PRESETS


def _file(name):
    if name not in PRESETS:
        raise LeaderlabError(f"unknown preset {name!r}; valid: {', '.join(PRESETS)}")
    return resources.files(__package__).joinpath("presets", f"{name}.toml")


def preset_text(name):
    """The preset's TOML file, comments included (a starting point for your own config)."""
    return _file(name).read_text(encoding="utf-8")


def preset(name):
    """The resolved, validated configuration of a built-in preset (see ``leaderlab presets``)."""
    return load_config(tomllib.loads(preset_text(name)))


def preset_descriptions():
    """``[(name, description), ...]`` for every preset, without validating them."""
    return [(name, tomllib.loads(preset_text(name)).get("description", "")) for name in PRESETS]
