"""Stage 3, consensus dynamics: ``simulate`` and its models.

``simulate`` (``_simulate``) validates a run, builds its ``Problem`` (``_problem``: followers,
limit state, the Laplacian's CSR rows) and hands it to a model; the result is a frozen
:class:`SimulationResult` (``_result``). Models are listed by import path in ``_registry``:
``_continuous`` (closed form), ``_euler`` (the paper's loop without limits), ``_saturated`` (its
speed-limited Webots experiment), ``_epuck2`` (differential-drive robots). ``_formation`` holds
formations (offsets the followers keep; ``simulate(..., formation=, shift=)``). ``_kernels`` holds the
compiled step loops, ``_stepping`` the drivers that run them in chunks. A model declares what it
measures in ``OBSERVABLES`` (:class:`Observable`); every result has a ``status`` of
:data:`STATUSES`. Other packages add models through the entry point group ``leaderlab.models``.
"""

from .._lazy import attach as _attach

__getattr__, __dir__, __all__ = _attach(__name__, {
    "_simulate": ["simulate", "convergence_time"],
    "_result": ["SimulationResult", "STATUSES"],
    "_registry": ["MODELS", "model_observables", "Observable"],
    "_problem": ["CRITERIA"],
    "_formation": ["formation_offsets", "formation_task", "formation_limit", "FormationTask"],
})
