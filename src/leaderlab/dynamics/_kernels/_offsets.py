"""Formations in the robot loops that run on the true positions (``physical``, and ``epuck2``
with collision avoidance): the followers' protocol on ``x - d`` is the row sums of ``x`` less
the constant ``(L d)_F`` (:func:`offset_bias`), subtracted each step by :func:`unbias`, a step
compiled away when there are no offsets (the loops then run exactly as before), or, for the
planar step families, by wrapping the step (:func:`with_offsets`)."""

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from ._common import advance, record, register_family

__all__ = ["offset_bias", "unbias", "with_offsets", "OffsetStep"]


def offset_bias(net, followers, offsets):
    """``(L d)_F`` as two contiguous (nf,) arrays (x and y), or None when ``offsets`` is None."""
    if offsets is None:
        return None
    ld = net.laplacian[followers] @ np.asarray(offsets, dtype=np.float64)
    return (np.ascontiguousarray(ld[:, 0]), np.ascontiguousarray(ld[:, 1]))


def unbias(bias, sa, sb):
    """``sa -= bias[0]``, ``sb -= bias[1]`` (the follower rows' sums); nothing when ``bias`` is
    None."""


@overload(unbias, inline="always")
def _unbias(bias, sa, sb):
    if isinstance(bias, (types.NoneType, types.Omitted)):
        return lambda bias, sa, sb: None

    def impl(bias, sa, sb):
        b0, b1 = bias
        for r in range(sa.size):
            sa[r] -= b0[r]
            sb[r] -= b1[r]
    return impl


class OffsetStep(NamedTuple):
    """A planar step family's step ``base`` run on ``x - d``: the row sums less ``bias``
    (``(L d)_F``, two (nf,) arrays) before the base step reads them."""

    base: tuple
    bias: tuple


def _advance_offset(step, ws, cur, nxt, tgt):
    unbias(step.bias, ws.sa, ws.sb)
    return advance(step.base, ws, cur, nxt, tgt)


def _record_offset(step, recs, k, cur):
    record(step.base, recs, k, cur)


register_family(OffsetStep, _advance_offset, _record_offset)


def with_offsets(step, bias):
    """``step``, or the :class:`OffsetStep` of it with ``bias`` unless None."""


@overload(with_offsets, inline="always")
def _with_offsets(step, bias):
    if isinstance(bias, (types.NoneType, types.Omitted)):
        return lambda step, bias: step
    return lambda step, bias: OffsetStep(step, bias)
