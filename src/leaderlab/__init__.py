"""leaderlab: leader selection and convergence in leader-follower consensus networks.

The public API is what this module exports. It is organised in stages, each a subpackage that
imports only from the stages before it (see ``docs/ARCHITECTURE.md``)::

    network -> spectral -> selection, dynamics -> experiments, webots -> report -> cli

Names are loaded on first use, so ``import leaderlab`` is quick and loads no numerical library
until one is needed. Everything in a module whose name starts with ``_`` is private.
"""

from ._errors import LeaderlabError
from ._lazy import attach as _attach

__getattr__, __dir__, __all__ = _attach(
    __name__,
    {
        "network": [
            "Network",
            "random_geometric_network",
            "erdos_renyi_network",
            "path_network",
            "ring_network",
            "star_network",
            "complete_network",
            "grid_network",
            "load_network",
            "save_network",
        ],
        "spectral": [
            "laplacian",
            "grounded_laplacian",
            "leaderless_followers",
            "limit_state",
            "convergence_rate",
            "certified_rate",
        ],
        "selection": ["select_leaders", "METHODS", "METHOD_INFO", "fast_greedy"],
        "dynamics": ["simulate", "convergence_time", "SimulationResult", "MODELS"],
        "experiments": ["load_config", "preset", "run_sweep", "read_results", "read_run_info"],
        "webots": ["export_webots"],
        "_version": ["__version__"],
    },
    modules={"network": "network", "spectral": "spectral", "selection": "selection",
             "dynamics": "dynamics", "experiments": "experiments", "webots": "webots",
             "report": "report",
             "cli": "cli", "plot": "report.plot"},
)
__all__ = ["LeaderlabError"] + [name for name in __all__ if name != "__version__"]
