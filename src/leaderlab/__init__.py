"""leaderlab: leader selection and convergence in leader-follower consensus networks.

The public API is what this module exports; everything in ``leaderlab._*`` is private.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from ._errors import LeaderlabError
from ._network import Network
from ._generators import (
    complete_network,
    erdos_renyi_network,
    grid_network,
    path_network,
    random_geometric_network,
    ring_network,
    star_network,
)
from ._io import load_network, save_network
from ._grounded_laplacian import grounded_laplacian, laplacian, leaderless_followers, limit_state
from ._convergence_rate import convergence_rate
from ._selection import METHOD_INFO, METHODS, select_leaders
from ._simulate import MODELS, SimulationResult, convergence_time, simulate
from ._config import load_config, preset
from ._sweep import run_sweep
from ._results_db import read_results, read_run_info

try:
    __version__ = _version("leaderlab")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = [
    "LeaderlabError",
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
    "laplacian",
    "grounded_laplacian",
    "leaderless_followers",
    "limit_state",
    "convergence_rate",
    "select_leaders",
    "METHODS",
    "METHOD_INFO",
    "simulate",
    "convergence_time",
    "SimulationResult",
    "MODELS",
    "load_config",
    "preset",
    "run_sweep",
    "read_results",
    "read_run_info",
]
