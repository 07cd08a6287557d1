"""The facts of the paper leaderlab re-runs, each written once.

Basimova & Chebotarev, "Clustering as a means of leader selection in consensus networks"
(README, "The paper"): its network and experiments' settings (section Simulation and its
Appendix), the method groups of its figures, its claims, and the roles its two experiments give
the dynamics models. Library defaults that are the paper's (``simulate``'s error, step and
budget, the generator's network, ``saturated``'s speed limit, huge random's draws), the
command line's defaults and the report's figures and claims read them from here; the presets
(TOML files) state the same settings in the configuration's own terms.

Plain constants below every stage (like ``_errors``): this module imports nothing.
"""

__all__ = [
    "N_AGENTS", "SIDE", "RADIUS", "WEIGHTS", "ERROR", "DT", "MAX_STEPS", "SPEED_LIMIT",
    "HUGE_RANDOM_SAMPLES", "FIGURE_KS", "CHOOSE_K_LEADER", "READINGS", "CHOOSE_K_LEADER_TEXT", "FAST", "FIG2",
    "ALGORITHMS", "CLAIMS", "LIMIT_CLAIMS", "READING_CLAIMS", "ROLES", "ROLE_TEXT",
]

# -- the network (section Simulation) -----------------------------------------------------
#: "100 agents uniformly distributed in a 10 x 10 m^2 square".
N_AGENTS = 100
#: The square's side, m.
SIDE = 10.0
#: Two agents are connected "if and only if the initial distance between them is no more than 3 m".
RADIUS = 3.0
#: Edge weights "chosen uniformly from the interval (0, 50]" (gains, 1/s).
WEIGHTS = (0.0, 50.0)

# -- the experiments (Experiments' settings, Appendix) ------------------------------------
#: The convergence error of Definition 1, m: the paper's 5e-8 cm.
ERROR = 5e-10
#: The simulation step, s: 1 ms, "the minimum available time step in Webots".
DT = 1e-3
#: The step budget N = 2e6, after which the paper drew a new network.
MAX_STEPS = 2_000_000
#: The e-puck2's speed limit, m/s: "limited to 15.4 cm/s".
SPEED_LIMIT = 0.154
#: Huge random selection draws this many leader sets ("defined by constant number 10000").
HUGE_RANDOM_SAMPLES = 10_000
#: The numbers of leaders its figures show: "the charts show values only from 1 to 9, since the
#: results for larger numbers of leaders are similar" (k ran from 1 to 90).
FIGURE_KS = tuple(range(1, 10))

# -- its methods ----------------------------------------------------------------------------
#: The method that stands for its choose k-leader in the headline (the exact ascending greedy;
#: the paper defines the method only by its cost, see the report's readings).
CHOOSE_K_LEADER = "greedy"
#: Methods that can stand for choose k-leader: the headline first, then two cheaper readings
#: of the same words (the report checks the claims that involve it under each).
READINGS = (CHOOSE_K_LEADER, "eigenvector_greedy", "top_single")
#: All the paper says of choose k-leader (Algorithms, item 1).
CHOOSE_K_LEADER_TEXT = ("A pseudocode description of Choose k-leader algorithm is given in [main-paper]. Its "
                        "algorithmic complexity is between O(kn^3) and O(kn^4) due to the need to calculate the "
                        "eigenvalues of the Laplacian matrix and then choose the smallest eigenvalue k times.")
#: Its algorithms 1 to 5, "the fast methods" of Fig. 1.
FAST = ("random", "max_degree", "average_degree", "kmeans", CHOOSE_K_LEADER)
#: The methods of Fig. 2: k-means, choose k-leader and random against huge random selection.
FIG2 = ("kmeans", CHOOSE_K_LEADER, "random", "huge_random")
#: The six methods of its Algorithms section, in its order.
ALGORITHMS = (CHOOSE_K_LEADER, "random", "max_degree", "average_degree", "kmeans", "huge_random")

# -- its claims -----------------------------------------------------------------------------
#: The six claims about its Figs. 1-3 and its conclusion, as the report states them.
CLAIMS = {
    1: "k-means gives the best convergence time among the fast methods (1-5: random, max degree, "
       "average degree, k-means, choose-k-leader), with and without physical limits.",
    2: "Random selection, choose-k-leader (greedy) and average degree give similar convergence times.",
    3: "Max degree is the worst with physical limits, yet good for small k without them.",
    4: "Huge random selection gives the best convergence rate, with k-means close to it.",
    5: "k-means and huge random selection have a much smaller spread (max - min) of convergence "
       "time than choose-k-leader and random selection.",
    6: "Agglomerative clustering is similar to k-means; spectral clustering is worse than max degree.",
}
#: The claims about its experiments with physical limits.
LIMIT_CLAIMS = (1, 2, 3)
#: The claims that involve choose k-leader.
READING_CLAIMS = (1, 2, 4, 5)

# -- roles ----------------------------------------------------------------------------------
#: Which model plays each part of the study, and which of its observables is the convergence
#: time: the paper's experiment without limits (its Python loop, ``euler``), with the speed
#: limit (its Webots runs, ``saturated``), and, beyond the paper, robots with bodies
#: (``physical``, whose exact limit is usually unreachable: its time is the settle time).
ROLES = {
    "no_limits": ("euler", "time"),
    "limits": ("saturated", "time"),
    "bodies": ("physical", "settle_time"),
}
#: How the report names each role.
ROLE_TEXT = {
    "no_limits": "without physical limits",
    "limits": "with physical limits",
    "bodies": "with bodies",
}
