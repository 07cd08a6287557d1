"""The compiled step loops of the time-stepping models, one module per family (as
scikit-learn's ``_k_means_common`` / ``_k_means_lloyd`` / ``_k_means_elkan``):

- ``_common``: what the families share: the criterion, the followers' rows of the Laplacian and
  their planar sums, the step skeleton every planar family runs (:func:`planar_steps`, and
  :func:`planar_record` for recorded chunks), and the e-puck2's ``wheel_command`` and
  ``arc_step`` (``epuck2``'s loops and ``physical``'s);
- ``_linear``: the linear loops of ``euler`` and ``saturated``, one run and recorded;
- ``_unicycle``: the loops of ``epuck2``'s differential-drive robots, one run and recorded;
- ``_offsets``: formations in the loops that run on the true positions (the constant ``(L d)_F``
  subtracted from the row sums, compiled away without offsets);
- ``_linear_batch``: many runs of the linear loop on one network at once, :data:`LANES` per pass
  (an LLVM IR generator for the lanes' vector pass).

A new planar family goes in a module of its own: a ``NamedTuple`` for its step, its
``advance`` and ``record`` for that type (``_common.register_family``), and its entry points. A model whose
loop is not a planar family (``physical``, which steps an engine) keeps its loop beside itself.
Names are loaded on first use, so importing one family does not load the others.
"""

from ..._lazy import attach as _attach

__getattr__, __dir__, __all__ = _attach(__name__, {
    "_common": ["criterion_met", "criterion_met2", "initial_met", "PlanarRows", "planar_workspace",
                "planar_sums", "planar_steps", "planar_record", "wheel_command", "arc_step"],
    "_linear": ["linear_loop", "linear_record", "CAP_NONE", "CAP_NORM", "CAP_PER_AXIS"],
    "_unicycle": ["unicycle_loop", "unicycle_record"],
    "_linear_batch": ["linear_batch", "LANES"],
})
