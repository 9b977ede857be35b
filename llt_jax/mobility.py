"""Smooth-turn (ST) mobility with a buffer boundary: piecewise constant-curvature plans.

Every UAV flies a sequence of segments. At each *trajectory change* it keeps its
position and heading and picks its next motion: a turn about a centre on the
line perpendicular to its heading (CW or CCW, radius R), or a straight line,
for a *wait time*. Each segment is the engine's constant-curvature motion
(:mod:`llt_jax.motion`), so a :class:`Plan` is S padded segments per UAV and the
lifetimes engine applies segment by segment (:mod:`llt_jax.ground_truth`).

**Model** (:class:`SmoothTurn`): wait uniform in [min_wait, max_wait] (the
report) or exponential with mean ``mean_wait`` (the original ST model); radius
uniform in [min_radius, max_radius], or curvature kappa ~ N(0, curvature_std)
with R = max(1/|kappa|, min_radius) and the turn direction the sign of kappa;
straight with probability ``straight_prob``. CW and CCW never follow each
other directly: a straight stretch of at least ``min_straight`` seconds lies
between. Speed constant per UAV or drawn per segment; one altitude per UAV,
or climb segments with probability ``climb_prob``, kept inside ``altitude``.

**Buffer boundary.** Invariant at every change: one of the two circles of
radius rho = ``min_radius`` tangent to the heading at the UAV lies inside the
area (shrunk by a margin of 1e-6 of its size, 1e-4 in float32). A turn of
direction s and radius R is allowed only if its whole circle lies inside; its
centre c = p + s R n (n the left normal) gives one linear bound per wall,

    R (1 - s n_x) <= p_x - x_min,   R (1 + s n_x) <= x_max - p_x   (same in y),

so R <= R_max(s) in closed form, and R is clipped to it. A straight segment
may last only while one radius-rho circle alongside it stays inside (its
centre moves linearly, so the longest duration W is closed form too). Both
keep the invariant. When a straight is drawn but the border leaves it less
than ``min_straight`` seconds, the UAV turns instead, in the direction (of
those allowed) that points it at the area's centre soonest, for exactly the
time that takes (at least ``min_straight``). No reflection, no wrap-around;
the circle containment makes "never leaves the area" exact, not sampled.
(In float32, rounding on long arcs can leave a UAV a hair short of every
option; it then goes on turning at radius rho, which stays inside the margin.)
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .engine.options import positive_int
from .keys import as_key
from .limits import check_bounds, check_magnitude, check_number
from .motion import advance_swarm
from .numerics import TWO_PI
from .plans import Plan
from .swarm import Swarm

__all__ = ["SmoothTurn", "smooth_turn_plan"]


class SmoothTurn(NamedTuple):
    """Parameters of the smooth-turn model (hashable: it is a static argument).

    Attributes:
      area: (x_min, y_min, x_max, y_max), m; wider and taller than 4 min_radius.
      altitude: (z_min, z_max), m; each UAV's altitude is uniform in it.
      speed: (v_min, v_max), m/s, v_min > 0; uniform per UAV, or per segment
        with ``speed_per_segment``.
      speed_per_segment: draw a new speed at every change.
      wait: "uniform" (in [min_wait, max_wait]) or "exponential" (mean ``mean_wait``).
      min_wait, max_wait, mean_wait: s.
      radius: "uniform" (R in [min_radius, max_radius]) or "gaussian"
        (kappa ~ N(0, curvature_std), R = max(1/|kappa|, min_radius)).
      min_radius: m; the tightest turn, and the buffer circle rho.
      max_radius: m ("uniform").
      curvature_std: 1/m ("gaussian").
      straight_prob: probability that a change picks a straight segment.
      min_straight: s, > 0; the straight stretch between a CW and a CCW turn,
        and the shortest straight segment.
      climb_prob: probability that a segment climbs or descends.
      max_climb_rate: m/s; climb rates uniform in [-max, max], clipped so the
        altitude stays in ``altitude``.
    """

    area: tuple = (0.0, 0.0, 10_000.0, 10_000.0)
    altitude: tuple = (100.0, 300.0)
    speed: tuple = (10.0, 40.0)
    speed_per_segment: bool = False
    wait: str = "uniform"
    min_wait: float = 30.0
    max_wait: float = 90.0
    mean_wait: float = 60.0
    radius: str = "uniform"
    min_radius: float = 50.0
    max_radius: float = 600.0
    curvature_std: float = 1.0 / 200.0
    straight_prob: float = 1.0 / 3.0
    min_straight: float = 5.0
    climb_prob: float = 0.0
    max_climb_rate: float = 0.0



# --------------------------------------------------------------------------- the model

def _check_model(model: SmoothTurn) -> None:
    try:
        x0, y0, x1, y1 = (float(v) for v in model.area)
    except (TypeError, ValueError):
        raise ValueError(f"area: expected (x_min, y_min, x_max, y_max), got {model.area!r}") \
            from None
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        raise ValueError(f"area: expected finite numbers, got {model.area!r}")
    check_magnitude("area", (x0, y0, x1, y1), row="entry")
    check_bounds("altitude", model.altitude, unit="m")
    check_bounds("speed", model.speed, low=0, low_open=True, unit="m/s")
    for name in ("min_radius", "min_straight"):
        check_number(name, getattr(model, name), low=0, low_open=True, unit="m")
    rho = float(model.min_radius)
    if x1 - x0 <= 4 * rho or y1 - y0 <= 4 * rho:
        raise ValueError(f"area: {model.area!r} must be wider and taller than "
                         f"4 * min_radius = {4 * rho} m")
    if model.wait == "uniform":
        for name in ("min_wait", "max_wait"):
            check_number(name, getattr(model, name), low=0, low_open=True, unit="s")
        if not model.min_wait <= model.max_wait:
            raise ValueError(f"min_wait, max_wait: expected 0 < min_wait <= max_wait, got "
                             f"{model.min_wait}, {model.max_wait}")
    elif model.wait == "exponential":
        check_number("mean_wait", model.mean_wait, low=0, low_open=True, unit="s")
    else:
        raise ValueError(f"wait: expected 'uniform' or 'exponential', got {model.wait!r}")
    if model.radius == "uniform":
        check_number("max_radius", model.max_radius, low=0, low_open=True, unit="m")
        if not rho <= model.max_radius:
            raise ValueError(f"max_radius: expected min_radius <= max_radius < inf, got "
                             f"{model.max_radius}")
    elif model.radius == "gaussian":
        check_number("curvature_std", model.curvature_std, low=0, low_open=True, unit="1/m")
    else:
        raise ValueError(f"radius: expected 'uniform' or 'gaussian', got {model.radius!r}")
    for name in ("straight_prob", "climb_prob"):
        check_number(name, getattr(model, name), low=0, high=1)
    check_number("max_climb_rate", model.max_climb_rate, low=0, unit="m/s")


def _margin(model: SmoothTurn, dtype) -> float:
    x0, y0, x1, y1 = model.area
    rel = 1e-6 if jnp.finfo(dtype).bits == 64 else 1e-4
    return rel * max(x1 - x0, y1 - y0, 1.0)


class _Geometry(NamedTuple):
    lo: jnp.ndarray      # (2,) lower corner of the area shrunk by the margin
    hi: jnp.ndarray      # (2,)
    rho: float
    tol: float           # rounding slack of the invariant checks, m
    centre: jnp.ndarray  # (2,) centre of the area


def _geometry(model: SmoothTurn, dtype) -> _Geometry:
    x0, y0, x1, y1 = (float(v) for v in model.area)
    m = _margin(model, dtype)
    return _Geometry(jnp.array([x0 + m, y0 + m], dtype), jnp.array([x1 - m, y1 - m], dtype),
                     float(model.min_radius), m / 4,
                     jnp.array([(x0 + x1) / 2, (y0 + y1) / 2], dtype))


def _normal(psi):
    return jnp.stack([-jnp.sin(psi), jnp.cos(psi)], -1)


def _max_radius(g: _Geometry, xy, psi, s):
    """Largest R whose circle (centre xy + s R n) lies inside the shrunk area (closed form)."""
    sn = s[..., None] * _normal(psi)
    below = 1.0 - sn                                   # R (1 - s n) <= p - lo
    above = 1.0 + sn                                   # R (1 + s n) <= hi - p
    b1 = jnp.where(below > 0, (xy - g.lo) / jnp.where(below > 0, below, 1.0), jnp.inf)
    b2 = jnp.where(above > 0, (g.hi - xy) / jnp.where(above > 0, above, 1.0), jnp.inf)
    return jnp.minimum(jnp.min(b1, -1), jnp.min(b2, -1))


def _straight_room(g: _Geometry, xy, psi, v):
    """Longest straight duration keeping one radius-rho circle alongside inside (closed form)."""
    vel = v[..., None] * jnp.stack([jnp.cos(psi), jnp.sin(psi)], -1)
    lo, hi = g.lo + g.rho, g.hi - g.rho
    best = jnp.full(psi.shape, -jnp.inf, xy.dtype)
    for s in (-1.0, 1.0):
        c = xy + s * g.rho * _normal(psi)
        inside = jnp.all((c >= lo - g.tol) & (c <= hi + g.tol), -1)
        pos = vel > 0
        neg = vel < 0
        safe = jnp.where(pos | neg, vel, 1.0)
        room = jnp.where(pos, (hi - c) / safe, jnp.where(neg, (lo - c) / safe, jnp.inf))
        w = jnp.maximum(jnp.min(room, -1), 0.0)
        best = jnp.maximum(best, jnp.where(inside, w, -jnp.inf))
    return best


class _Carry(NamedTuple):
    t: jnp.ndarray          # (N,) time of this change, s
    position: jnp.ndarray   # (N, 3)
    heading: jnp.ndarray    # (N,)
    speed: jnp.ndarray      # (N,) the UAV's own speed (used unless per segment)
    last_turn: jnp.ndarray  # (N,) -1 / +1: direction of the latest turn; 0: none yet
    straight: jnp.ndarray   # (N,) s flown straight since the latest turn


def _draw_wait(model: SmoothTurn, u):
    """Wait times from uniforms u in [0, 1)."""
    if model.wait == "uniform":
        return model.min_wait + (model.max_wait - model.min_wait) * u
    return -model.mean_wait * jnp.log1p(-u)


def _draw_turn(model: SmoothTurn, u_dir, u_size):
    """(direction +-1, radius) of a drawn turn, from uniforms in [0, 1)."""
    if model.radius == "uniform":
        s = jnp.where(u_dir < 0.5, 1.0, -1.0).astype(u_dir.dtype)
        return s, model.min_radius + (model.max_radius - model.min_radius) * u_size
    # kappa ~ N(0, std) by the inverse CDF; the direction is its sign
    tiny = jnp.finfo(u_dir.dtype).tiny
    kappa = model.curvature_std * math.sqrt(2.0) * jax.scipy.special.erfinv(
        jnp.clip(2.0 * u_size - 1.0, -1.0 + tiny, 1.0 - tiny))
    s = jnp.where(kappa >= 0, 1.0, -1.0).astype(u_dir.dtype)
    radius = jnp.where(kappa != 0, 1.0 / jnp.where(kappa != 0, jnp.abs(kappa), 1.0), jnp.inf)
    return s, jnp.maximum(radius, model.min_radius)


def _change(model: SmoothTurn, g: _Geometry, key, c: _Carry):
    """One trajectory change of every UAV: the new segment and the carry at its end."""
    n = c.t.shape[0]
    dtype = c.position.dtype
    u = jax.random.uniform(key, (7, n), dtype)     # one draw per step: cheap to compile
    xy, psi = c.position[:, :2], c.heading
    if model.speed_per_segment:
        v = model.speed[0] + (model.speed[1] - model.speed[0]) * u[3]
    else:
        v = c.speed
    want_straight = u[0] < model.straight_prob
    s_draw, r_draw = _draw_turn(model, u[1], u[2])
    w_draw = _draw_wait(model, u[4])

    # what the rules and the border allow
    options = []
    for s in (s_draw, -s_draw):
        r_max = _max_radius(g, xy, psi, s)
        allowed = (c.last_turn == 0) | (c.last_turn == s) | (c.straight >= model.min_straight)
        options.append((s, r_max, allowed, allowed & (r_max >= g.rho - g.tol)))
    room = _straight_room(g, xy, psi, v)
    straight_ok = room >= model.min_straight

    # turn toward the interior: angle to sweep before heading at the centre
    to_centre = g.centre - xy
    bearing = jnp.arctan2(to_centre[:, 1], to_centre[:, 0])
    sweep = [jnp.remainder(o[0] * (bearing - psi), TWO_PI) for o in options]

    (s1, rmax1, allowed1, ok1), (s2, rmax2, allowed2, ok2) = options
    forced = want_straight & ~straight_ok
    prefer2 = forced & ok2 & (~ok1 | (sweep[1] < sweep[0]))
    use2 = prefer2 | (~forced & ~ok1 & ok2)
    turn_ok = ok1 | ok2
    is_straight = (want_straight & straight_ok) | (~want_straight & ~turn_ok & straight_ok)
    # no option within the rounding slack: only float32 drift on long arcs gets here; the
    # allowed turn with the most room goes on at radius rho, inside the margin's slack
    fallback = ~is_straight & ~turn_ok
    use2 = jnp.where(fallback, ~allowed1 | (allowed2 & (rmax2 > rmax1)), use2)
    s = jnp.where(use2, s2, s1)
    r_max = jnp.where(use2, rmax2, rmax1)
    radius = jnp.maximum(jnp.minimum(r_draw, r_max), g.rho)
    kappa = jnp.where(is_straight, 0.0, s / radius)

    omega = v / radius
    forced_wait = jnp.maximum(jnp.where(use2, sweep[1], sweep[0]) / omega, model.min_straight)
    wait = jnp.where(is_straight,
                     jnp.minimum(jnp.maximum(w_draw, model.min_straight), room),
                     jnp.where(forced & turn_ok, forced_wait, w_draw))

    z = c.position[:, 2]
    if model.climb_prob > 0 and model.max_climb_rate > 0:
        climbs = u[5] < model.climb_prob
        rate = model.max_climb_rate * (2.0 * u[6] - 1.0)
        z_lo, z_hi = model.altitude
        rate = jnp.clip(rate, (z_lo - z) / wait, (z_hi - z) / wait)
        climb = jnp.where(climbs, rate, 0.0)
    else:
        climb = jnp.zeros((n,), dtype)

    seg = Swarm(c.position, psi, v, kappa, climb)
    after = advance_swarm(seg, wait)
    turned = kappa != 0
    new = _Carry(c.t + wait, after.position, after.heading, c.speed,
                 jnp.where(turned, jnp.sign(kappa).astype(c.last_turn.dtype), c.last_turn),
                 jnp.where(turned, 0.0, c.straight + wait))
    return (c.t, seg), new, jnp.sum(fallback)


def _initial(model: SmoothTurn, g: _Geometry, key, n, dtype, initial):
    u = jax.random.uniform(key, (5, n), dtype)
    speed = model.speed[0] + (model.speed[1] - model.speed[0]) * u[0]
    if initial is None:
        lo, hi = g.lo + 2 * g.rho, g.hi - 2 * g.rho
        xy = lo + (hi - lo) * u[1:3].T
        z = model.altitude[0] + (model.altitude[1] - model.altitude[0]) * u[3]
        position = jnp.concatenate([xy, z[:, None]], -1)
        heading = math.pi * (2.0 * u[4] - 1.0)
    else:
        position, heading = initial.position.astype(dtype), initial.heading.astype(dtype)
        speed = initial.speed.astype(dtype)
    zero = jnp.zeros((n,), dtype)
    return _Carry(zero, position, heading, speed, jnp.zeros((n,), jnp.int32),
                  jnp.full((n,), jnp.inf, dtype))


@functools.partial(jax.jit, static_argnames=("n", "steps", "model"))
def _generate(key, n, steps, model, initial):
    dtype = jnp.zeros(()).dtype if initial is None else initial.position.dtype
    dtype = jnp.result_type(dtype, float)
    g = _geometry(model, dtype)
    k_init, k_steps = jax.random.split(key)
    carry = _initial(model, g, k_init, n, dtype, initial)

    def body(c, k):
        out, new, bad = _change(model, g, jax.random.fold_in(k_steps, k), c)
        return new, (out, bad)

    last, ((start, segs), bad) = jax.lax.scan(body, carry, jnp.arange(steps))
    segs = jax.tree_util.tree_map(lambda a: jnp.swapaxes(a, 0, 1), segs)
    return start.T, segs, last.t, jnp.sum(bad)


def _check_initial(model: SmoothTurn, initial: Swarm, n: int) -> None:
    pos = np.asarray(initial.position, float)
    if pos.shape != (n, 3):
        raise ValueError(f"initial: expected a swarm of {n} UAVs, got position shape "
                         f"{pos.shape}")
    speed = np.asarray(initial.speed, float)
    lo, hi = model.speed
    bad = np.flatnonzero(~(speed > 0) | ~np.isfinite(speed))
    if bad.size:
        raise ValueError(f"initial: UAV {bad[0]}: expected a speed > 0, got {speed[bad[0]]}")
    x0, y0, x1, y1 = model.area
    rho = model.min_radius
    m = _margin(model, jnp.result_type(jnp.asarray(initial.position).dtype, float))
    head = np.asarray(initial.heading, float)
    normal = np.stack([-np.sin(head), np.cos(head)], -1)
    ok = np.zeros(n, bool)
    for s in (-1.0, 1.0):
        c = pos[:, :2] + s * rho * normal
        ok |= ((c[:, 0] >= x0 + m + rho) & (c[:, 0] <= x1 - m - rho)
               & (c[:, 1] >= y0 + m + rho) & (c[:, 1] <= y1 - m - rho))
    bad = np.flatnonzero(~ok)
    if bad.size:
        k = bad[0]
        raise ValueError(
            f"initial: UAV {k} at ({pos[k, 0]:g}, {pos[k, 1]:g}) heading {head[k]:g} rad: "
            f"neither turn of radius min_radius = {rho} m fits inside the area {model.area}")


def _pad_to(count: int) -> int:
    return max(8, -(-count // 8) * 8)


def smooth_turn_plan(key, n: int, duration: float, model: SmoothTurn = SmoothTurn(), *,
                     initial: Swarm | None = None, capacity: int | None = None) -> Plan:
    """Random smooth-turn trajectories of ``n`` UAVs over [0, duration].

    One ``lax.scan`` over trajectory changes, vectorised over UAVs; step k uses
    the key ``fold_in(key, k)``, so the same key gives the same plan.

    Args:
      key: a ``jax.random`` key (or an int seed).
      n: number of UAVs.
      duration: s, > 0.
      model: the :class:`SmoothTurn` parameters.
      initial: optional starting swarm (position, heading and speed are used;
        the first motion is drawn by the model). By default positions are
        uniform in the area less 2 min_radius from its border, headings uniform,
        altitudes uniform in ``model.altitude``.
      capacity: scan length (changes per UAV); by default estimated and doubled until every
        UAV's changes cover ``duration``.

    Returns:
      The :class:`Plan` (dtype float64 when x64 is on, else float32), padded to
      a multiple of 8 segments.

    Raises:
      ValueError: bad model parameters (naming the field), n < 1, duration <= 0,
        an initial UAV with no feasible turn, or ``capacity`` too small.
    """
    _check_model(model)
    key = as_key(key)
    positive_int("n", n)
    check_number("duration", duration, low=0, low_open=True, unit="s")
    if initial is not None:
        _check_initial(model, initial, int(n))
    if model.wait == "uniform":
        mean = 0.5 * (model.min_wait + model.max_wait)
    else:
        mean = model.mean_wait
    steps = capacity or int(math.ceil(1.5 * duration / mean)) + 16
    while True:
        start, segs, last_t, bad = _generate(key, int(n), int(steps), model, initial)
        if bool(jnp.all(last_t >= duration)):
            break
        if capacity is not None:
            raise ValueError(f"capacity: {capacity} changes do not cover duration "
                             f"{duration} s for every UAV")
        steps *= 2
    start = np.asarray(start)
    segs = jax.tree_util.tree_map(np.asarray, segs)
    used = start < duration
    count = int(np.max(np.sum(used, axis=1)))
    size = min(_pad_to(count), start.shape[1])
    start, used = start[:, :size], used[:, :size]
    last = np.maximum(np.sum(used, axis=1) - 1, 0)                   # last real segment
    rows = np.arange(start.shape[0])[:, None]
    fill = np.where(used, np.arange(size)[None, :], last[:, None])
    segs = jax.tree_util.tree_map(lambda f: jnp.asarray(f[:, :size][rows, fill]), segs)
    start = np.where(used, start, np.inf)
    return Plan(jnp.asarray(start), segs, jnp.asarray(duration, start.dtype))

