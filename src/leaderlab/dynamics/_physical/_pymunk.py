"""The pymunk adapter of ``physical``: the only module that touches pymunk's private internals.

The compiled loop steps the engine with no Python per step: it reads and writes every body's
record in Chipmunk's own ``cpBody`` structs, through their addresses, and calls ``cpSpaceStep``
through its address. What that relies on, beyond pymunk's public interface:

- ``pymunk._chipmunk_cffi``: ``ffi`` and ``lib``, with ``cpSpaceStep(cpSpace *, double)``;
  ``Body._body`` (the ``cpBody *``) and ``Space._space`` (the ``cpSpace *``);
- the layout of Chipmunk's ``struct cpBody`` (``chipmunk_structs.h`` of pymunk's Chipmunk, Munk2D;
  pymunk's cffi declares it opaque): the doubles ``p`` at byte :data:`P_OFFSET`, ``v`` at
  :data:`V_OFFSET`, the angle ``a`` at :data:`A_OFFSET`, ``w`` at :data:`W_OFFSET`, and the
  transform's rotation ``(cos a, sin a)`` at :data:`ROT_OFFSET`;
- that writing ``v`` and ``w`` directly is what ``cpBodySetVelocity`` and
  ``cpBodySetAngularVelocity`` do, but for their ``cpBodyActivate``: that resets the bodies'
  idle timers, which Chipmunk reads only when sleeping is enabled (``cpSpaceProcessComponents``),
  and :class:`Engine` keeps sleeping off (``sleep_time_threshold = inf``, checked).

Before this the loop went through pymunk's batch interface (``pymunk.batch``: ``cpSpaceEachBody``
with pymunk's batch iterators, a push or pop per field and a ``cpBodyActivate`` per write): the
same numbers, at about a fifth of a 100-robot step (BENCHMARKS.md).

:func:`check_version` refuses a pymunk outside the versions this was tested with, and
:func:`check_layout` checks the layout on a small space once per process (both raise a
:class:`~leaderlab.LeaderlabError`); ``tests/dynamics/test_physical_pymunk.py`` checks every
item above on the installed pymunk, so that a pymunk release that changes one fails there loudly.
"""

import functools
from typing import NamedTuple

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ..._jit import njit
from ..._errors import LeaderlabError

__all__ = ["Engine", "EngineRefs", "read_bodies", "write_velocities", "step_engine",
           "engine_read", "engine_write", "bare_steps", "check_version", "check_layout",
           "TESTED_VERSIONS", "P_OFFSET", "V_OFFSET", "A_OFFSET", "W_OFFSET", "ROT_OFFSET"]

#: The pymunk versions (major, minor), first and last, the adapter is tested with.
TESTED_VERSIONS = ((7, 4), (7, 4))
#: Floats per body record, read (angle, x, y, vx, vy, w, cos a, sin a) and written (vx, vy, w).
READ_FIELDS = 8
WRITE_FIELDS = 3
#: Byte offsets in ``struct cpBody`` (two function pointers, then the doubles m, m_inv, i, i_inv,
#: cog, p, v, f, a, w, t, transform): position, velocity, angle, angular velocity, and the
#: transform's first two entries, the rotation ``(cos a, sin a)``.
P_OFFSET, V_OFFSET, A_OFFSET, W_OFFSET, ROT_OFFSET = 64, 80, 112, 120, 136


def check_version(version=None):
    """Refuse a pymunk outside :data:`TESTED_VERSIONS` (``version``: a version string, by
    default the installed pymunk's), with a :class:`~leaderlab.LeaderlabError`."""
    if version is None:
        # The distribution's version: pymunk 7.0.0's own ``pymunk.version`` says "2.0.0".
        from importlib.metadata import PackageNotFoundError
        from importlib.metadata import version as dist_version

        try:
            version = dist_version("pymunk")
        except PackageNotFoundError:
            import pymunk

            version = pymunk.version
    lo, hi = TESTED_VERSIONS
    try:
        found = tuple(int(part) for part in str(version).split(".")[:2])
    except ValueError:
        found = None
    if found is None or len(found) < 2 or not lo <= found <= hi:
        raise LeaderlabError(
            f"the physical model needs pymunk {_tested()} (it steps the engine through pymunk's "
            f"private internals, tested there), found pymunk {version!r}")


def _tested():
    (a, b), (c, d) = TESTED_VERSIONS
    return f"{a}.{b}" if (a, b) == (c, d) else f"{a}.{b} to {c}.{d}"


# -- calling the engine's C functions from compiled code ------------------------------------------
@intrinsic
def _call_step(typingctx, fn, space, dt):
    """``fn(space, dt)`` for ``void fn(void*, double)`` at address ``fn``."""
    sig = types.void(fn, space, dt)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, ir.DoubleType()])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _load(typingctx, addr):
    """The double at address ``addr``."""
    sig = types.float64(addr)

    def codegen(context, builder, signature, args):
        return builder.load(builder.inttoptr(args[0], ir.DoubleType().as_pointer()))

    return sig, codegen


@intrinsic
def _store(typingctx, addr, value):
    """Write the double ``value`` at address ``addr``."""
    sig = types.void(addr, value)

    def codegen(context, builder, signature, args):
        builder.store(args[1], builder.inttoptr(args[0], ir.DoubleType().as_pointer()))
        return context.get_dummy_value()

    return sig, codegen


class EngineRefs(NamedTuple):
    """What compiled code needs of an :class:`Engine`: ``h`` the addresses (the space,
    cpSpaceStep), ``bodies`` the robots' ``cpBody *`` in order, ``state`` their records as read
    (:data:`READ_FIELDS` floats each: angle, x, y, vx, vy, w, cos and sin of the angle) and
    ``out`` the velocities to write (:data:`WRITE_FIELDS` each: vx, vy, w)."""

    h: np.ndarray
    bodies: np.ndarray
    state: np.ndarray
    out: np.ndarray


@njit(nogil=True, inline="always")
def read_bodies(eng):
    """Read every robot's record into ``eng.state``."""
    st = eng.state
    bodies = eng.bodies
    for i in range(bodies.size):
        b = bodies[i]
        k = READ_FIELDS * i
        st[k] = _load(b + A_OFFSET)
        st[k + 1] = _load(b + P_OFFSET)
        st[k + 2] = _load(b + P_OFFSET + 8)
        st[k + 3] = _load(b + V_OFFSET)
        st[k + 4] = _load(b + V_OFFSET + 8)
        st[k + 5] = _load(b + W_OFFSET)
        st[k + 6] = _load(b + ROT_OFFSET)
        st[k + 7] = _load(b + ROT_OFFSET + 8)


@njit(nogil=True, inline="always")
def write_velocities(eng):
    """Write every robot's velocity and angular velocity from ``eng.out``."""
    out = eng.out
    bodies = eng.bodies
    for i in range(bodies.size):
        b = bodies[i]
        k = WRITE_FIELDS * i
        _store(b + V_OFFSET, out[k])
        _store(b + V_OFFSET + 8, out[k + 1])
        _store(b + W_OFFSET, out[k + 2])


@njit(nogil=True, inline="always")
def step_engine(eng, dt):
    """One ``cpSpaceStep`` of ``dt`` seconds."""
    _call_step(eng.h[1], eng.h[0], dt)


@njit(nogil=True)
def engine_read(eng):
    """:func:`read_bodies`, for Python callers."""
    read_bodies(eng)


@njit(nogil=True)
def engine_write(eng):
    """:func:`write_velocities`, for Python callers."""
    write_velocities(eng)


@njit(nogil=True)
def bare_steps(eng, n_steps, dt):
    """Step the engine ``n_steps`` times and nothing else (the engine's own cost)."""
    for _ in range(n_steps):
        step_engine(eng, dt)


class Engine:
    """A pymunk space of disc robots, and the raw handles compiled code steps it with
    (:attr:`refs`, an :class:`EngineRefs`).

    ``centres`` (n, 2) and ``headings`` (n,) place the bodies, of masses and moments ``masses``
    and ``moments`` (n,); ``collision_bias``, ``slop`` and ``iterations`` set the space; ``arena``
    ``(xmin, ymin, xmax, ymax)`` adds walls (None: none), segments of the space's static body."""

    def __init__(self, centres, headings, *, radius, masses, moments, friction, arena,
                 collision_bias, iterations, slop):
        check_version()
        check_layout()
        import pymunk

        n = centres.shape[0]
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.iterations = int(iterations)
        space.collision_slop = float(slop)
        space.collision_bias = float(collision_bias)
        # Sleeping stays off: the raw velocity writes skip cpBodyActivate (module docstring).
        if space.sleep_time_threshold != float("inf"):  # pragma: no cover - a pymunk change
            raise LeaderlabError("pymunk spaces now sleep by default; the physical model needs "
                                 f"the pymunk versions it was tested with ({_tested()})")
        self.bodies = []
        for i in range(n):
            b = pymunk.Body(float(masses[i]), float(moments[i]))
            b.position = (float(centres[i, 0]), float(centres[i, 1]))
            b.angle = float(headings[i])
            s = pymunk.Circle(b, float(radius))
            s.friction = float(friction)
            s.elasticity = 0.0
            space.add(b, s)
            self.bodies.append(b)
        if arena is not None:
            x0, y0, x1, y1 = arena
            corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            for a, c in zip(corners, corners[1:] + corners[:1]):
                seg = pymunk.Segment(space.static_body, a, c, 0.0)
                seg.friction = float(friction)
                seg.elasticity = 0.0
                space.add(seg)
        self.space = space
        self.refs = _raw_handles(space, self.bodies)


def _raw_handles(space, bodies):
    """The :class:`EngineRefs` of ``space`` and its robots ``bodies`` (pymunk Bodies, which the
    space keeps alive with their cpBody structs)."""
    from pymunk._chipmunk_cffi import ffi, lib

    def addr(p):
        return int(ffi.cast("uintptr_t", p))

    h = np.array([addr(space._space), addr(ffi.addressof(lib, "cpSpaceStep"))], dtype=np.int64)
    ptrs = np.array([addr(b._body) for b in bodies], dtype=np.int64)
    m = len(bodies)
    return EngineRefs(h, ptrs, np.zeros(READ_FIELDS * m), np.zeros(WRITE_FIELDS * m))


@functools.cache
def check_layout():
    """Check, once per process, on a space of two bodies, that the raw handles read and write
    the fields described in the module docstring: raises a :class:`~leaderlab.LeaderlabError`
    naming what differs."""
    import math

    import pymunk
    from pymunk._chipmunk_cffi import ffi

    def refuse(what):
        raise LeaderlabError(f"pymunk {pymunk.version}'s internals differ from what the physical "
                             f"model relies on ({what}); it was tested with pymunk {_tested()}")

    if ffi.sizeof("double") != 8 or ffi.sizeof("void *") != 8:
        refuse("doubles or pointers are not 8 bytes")
    if ffi.typeof(pymunk.Body()._body).cname != "struct cpBody *":
        refuse("Body._body is not a cpBody *")
    space = pymunk.Space()
    bodies = []
    for i in range(2):
        b = pymunk.Body(1.0 + i, 2.0 + i)
        b.position = (0.25 + i, -0.5 - i)
        b.angle = 0.125 * (i + 1)
        b.velocity = (1.5 + i, -2.5 - i)
        b.angular_velocity = 0.75 + i
        space.add(b, pymunk.Circle(b, 0.1))
        bodies.append(b)
    eng = _raw_handles(space, bodies)
    engine_read(eng)
    want = [[b.angle, b.position.x, b.position.y, b.velocity.x, b.velocity.y, b.angular_velocity,
             b.rotation_vector.x, b.rotation_vector.y] for b in bodies]
    got = eng.state.reshape(2, READ_FIELDS).tolist()
    if got != want:
        refuse(f"a body read as {got}, expected {want}")
    if [r[6:] for r in want] != [[math.cos(b.angle), math.sin(b.angle)] for b in bodies]:
        refuse("a body's rotation is not the cosine and sine of its angle")
    eng.out[:] = [3.0, 4.0, 5.0, -3.0, -4.0, -5.0]
    engine_write(eng)
    written = [[b.velocity.x, b.velocity.y, b.angular_velocity] for b in bodies]
    if written != [[3.0, 4.0, 5.0], [-3.0, -4.0, -5.0]]:
        refuse(f"velocities written as {written}")
    # A raw step moves the bodies as pymunk's own step does, and leaves the rotation read of
    # the new angle.
    twin = space.copy()
    bare_steps(eng, 1, 0.01)
    twin.step(0.01)
    moved = [(b.angle, *b.position) for b in bodies]
    expected = [(b.angle, *b.position) for b in twin.bodies]
    if moved != expected:
        refuse(f"a raw step moved the bodies to {moved}, pymunk's step to {expected}")
    engine_read(eng)
    if eng.state.reshape(2, READ_FIELDS)[:, 6:].tolist() != [list(b.rotation_vector) for b in bodies]:
        refuse("the rotation read after a step is not the body's")
    return True
