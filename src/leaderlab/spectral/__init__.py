"""Stage 2, spectral quantities: the Laplacian, the grounded Laplacian L_FF, the followers' limit
state and the convergence rate lambda_min(L_FF).

Modules: ``_grounded_laplacian`` (L, L_FF, leaderless followers, the cached dense Laplacian),
``_limit_state`` (x_F* = -L_FF^{-1} L_FL x_L), ``_convergence_rate`` (dense LAPACK, shift-invert
Lanczos, AMG-preconditioned LOBPCG, the AMG V-cycle), ``_certified_rate`` (the rate with a rigorous
bracket at any size: Rayleigh and Collatz-Wielandt bounds, a steppable warm-started LOBPCG).
"""

from .._lazy import attach as _attach

__getattr__, __dir__, __all__ = _attach(__name__, {
    "_grounded_laplacian": ["laplacian", "grounded_laplacian", "leaderless_followers"],
    "_limit_state": ["limit_state"],
    "_convergence_rate": ["convergence_rate", "RATE_METHODS"],
    "_certified_rate": ["certified_rate", "CertifiedRate"],
})
