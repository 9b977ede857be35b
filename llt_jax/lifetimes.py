"""Link lifetimes: the certified first range crossing of every linked pair.

LLT_ij = inf{t >= 0 : |p_i(t) - p_j(t)| >= r_ij}, r_ij = min(r_i, r_j): 0 when
the pair is not linked now, +inf when it does not break within the horizon
(and on the diagonal).

**Bracket (certified).** From a time t with d(t) < r the solver jumps to
t + h, where h is the largest step over which a rigorous upper bound on the
distance stays below L = r + tol/2. Three bounds, all closed form, the largest
certified step wins:

* second order: |D(t+h)| <= |D + W h| + A h^2/2 with A the bound on the
  relative acceleration (V_i^2 |k_i| + V_j^2 |k_j|, or |omega| |W| when both
  turn at the same rate omega); squared and with the h^4 term dropped this is
  the quadratic (|W|^2 + L A) h^2 + 2 D.W h <= L^2 - d^2, exact for two
  straight UAVs and Newton-fast near a transversal crossing;
* first order: d + (|v_i| + |v_j|) h <= L;
* circles: an arc keeps its UAV at distance R from its centre, so
  |D(t+h)| <= |a_i(t+h) - a_j(t+h)| + R_i + R_j with anchors a (the centre, or
  the UAV itself when straight) moving linearly: a quadratic in h, giving
  +inf at once for pairs circling within range of each other;
* arc/disc (small lane pools only, where the slow circling pairs end up):
  |D_xy| <= |p_i - c_j| + R_j with p_i followed exactly on its circle, whose
  first exit from the allowed arc is a closed-form angle.

No step can therefore jump over a time where d >= r + tol/2. The first step
that lands at d >= r closes the bracket [t_lo, t_hi], on which d < r + tol/2.

**Refine.** Safeguarded Newton on g(t) = d(t) - r inside the bracket (exact
derivative g' = D.W/|D|), bisection when Newton leaves the bracket.

**Guarantee.** The returned t* is a range crossing (Newton converged to 1e-10
relative in time, or |d(t*) - r| within a few ulps of r, or t* inside a
bracket narrower than a few ulps of t), and
d(t) < r + tol for every t in [0, t*]: no excursion beyond the range deeper
than ``tol`` (1 cm by default) is skipped, however short. In float32 the
bound also carries the rounding of t itself (about |v| t 2^-24).

**Batching.** Only linked pairs are solved. They are compacted into a queue
and a fixed pool of lanes runs the loop above; a lane that finishes takes the
next pair from the queue, so short and long solves do not wait for each other.
When the queue is empty, the pool shrinks by 8x at a time so the last slow
pairs do not drag the whole pool along.

**Gradients.** A custom JVP from the implicit function theorem:
dt*/dtheta = -(dg/dtheta)/(dg/dt) at g(t*) = 0. Pairs at 0 or +inf, the
diagonal and pairs whose crossing is tangential (dg/dt <= 0) get 0.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .motion import Kinematics, kinematics, mean_velocity_and_velocity
from .neighbours import candidates, count_candidates
from .swarm import Swarm, float_dtype

__all__ = ["lifetime_matrix", "lifetime_links", "lifetime_pairs", "pair_lifetime", "DEFAULT_TOL",
           "DEFAULT_HORIZON"]

DEFAULT_TOL = 0.01        # m: deepest excursion beyond the range that may be skipped
DEFAULT_HORIZON = 3600.0  # s
DEFAULT_LANES = 1024
DEFAULT_MAX_STEPS = 1 << 16  # distance evaluations per pair before giving up
_NEWTON_RTOL = 1e-10      # relative time step below which Newton has converged
_SHRINK = 8
_ARC_POOL = 128   # lane pools this small also use the arc/disc bound
_MIN_LANES = 16


# --------------------------------------------------------------------------- pair kernel

class _Lane(NamedTuple):
    """Per-pair solver state. D, vi, vj are the relative position and the two
    velocities at t_last, the latest evaluated time."""

    t_lo: jnp.ndarray     # d < r here, and d < r + tol/2 on [0, t_lo]
    t_hi: jnp.ndarray     # d >= r here (inf until bracketed)
    t_last: jnp.ndarray
    D: jnp.ndarray
    vi: jnp.ndarray
    vj: jnp.ndarray
    bracketed: jnp.ndarray
    steps: jnp.ndarray


def _relative_state(ki: Kinematics, kj: Kinematics, t):
    """Relative position D = p_i - p_j at t and both velocities (one sincos per UAV)."""
    mi, vi = mean_velocity_and_velocity(ki, t)
    mj, vj = mean_velocity_and_velocity(kj, t)
    return (ki.position - kj.position) + t * (mi - mj), vi, vj


def _initial_lane(ki: Kinematics, kj: Kinematics, dtype) -> _Lane:
    zero = jnp.zeros((), dtype)
    vi = jnp.concatenate([ki.speed * ki.direction, ki.climb_rate[None]])
    vj = jnp.concatenate([kj.speed * kj.direction, kj.climb_rate[None]])
    return _Lane(zero, jnp.full((), jnp.inf, dtype), zero, ki.position - kj.position,
                 vi, vj, jnp.zeros((), bool), jnp.zeros((), jnp.int32))


def _safe_div(num, den, fill):
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fill)


def _arc_step(e, o_me, w_me, m):
    """How long a UAV on its circle stays within m of a point e away from its centre.

    Args: e = c_me - c_other (xy), o_me the vector from the UAV to its centre, w_me its
    turn rate (rad/s), m > 0. With u the unit vector from the centre to the UAV,
    |e + R u|^2 <= m^2 iff cos(angle(e, u)) <= gamma = (m^2 - |e|^2 - R^2) / (2 R |e|);
    the UAV's angle moves at w_me, so the first exit is a closed-form angle over |w_me|.
    """
    r_me = jnp.sqrt(o_me @ o_me)
    rho = jnp.sqrt(e @ e)
    num = m * m - rho * rho - r_me * r_me
    gamma = jnp.where(rho * r_me > 0, num / jnp.where(rho * r_me > 0, 2 * r_me * rho, 1.0),
                      jnp.where(num >= 0, jnp.inf, -jnp.inf))
    beta = jnp.arccos(jnp.clip(gamma, -1.0, 1.0))
    ux, uy = -o_me[0], -o_me[1]
    phi = jnp.arctan2(e[0] * uy - e[1] * ux, e[0] * ux + e[1] * uy)   # angle from e to u
    ahead = jnp.where(w_me > 0, jnp.where(phi <= -beta, -beta - phi, 2 * jnp.pi - beta - phi),
                      jnp.where(phi >= beta, phi - beta, phi + 2 * jnp.pi - beta))
    inside = (jnp.abs(phi) >= beta) & (gamma > -1) & (m > 0)
    h = jnp.where(inside, _safe_div(ahead, jnp.abs(w_me), jnp.inf), 0.0)
    return jnp.where((gamma >= 1) & (m > 0), jnp.inf, h)


def _certified_step(D, vi, vj, ki: Kinematics, kj: Kinematics, L, arcs: bool = False):
    """Largest h such that a rigorous bound keeps |D| < L on [t, t + h] (see module doc).

    With ``arcs`` (used for small lane pools, where the slow circling pairs end up), two
    UAVs on arcs at one climb rate also get the arc/disc bound: |D_xy| <= |p_i - c_j| + R_j
    with p_i followed exactly on its circle (and the same with i and j swapped).
    """
    W = vi - vj
    d2 = D @ D
    d = jnp.sqrt(d2)
    b = D @ W
    gap = L * L - d2
    wi, wj = ki.curvature * ki.speed, kj.curvature * kj.speed   # turn rates, rad/s
    same_rate = wi == wj
    w_xy = jnp.sqrt(W[0] ** 2 + W[1] ** 2)
    accel = jnp.where(same_rate, jnp.abs(wi) * w_xy,
                      ki.speed ** 2 * jnp.abs(ki.curvature) + kj.speed ** 2 * jnp.abs(kj.curvature))
    # second order: (|W|^2 + L A) h^2 + 2 b h - gap <= 0, root in cancellation-free form
    q = W @ W + L * accel
    sq = jnp.sqrt(b * b + q * gap)
    h2 = jnp.where(b >= 0, _safe_div(gap, b + sq, jnp.inf), _safe_div(sq - b, q, jnp.inf))
    # first order
    s_max = jnp.linalg.norm(vi) + jnp.linalg.norm(vj)
    h1 = _safe_div(L - d, s_max, jnp.inf)
    base = jnp.maximum(h1, h2)
    # circles: anchor a = p + J v / omega (the centre) for arcs, a = p for straight
    def offset(v, w):
        return jnp.stack([_safe_div(-v[1], w, 0.0), _safe_div(v[0], w, 0.0), jnp.zeros_like(w)])
    oi, oj = offset(vi, wi), offset(vj, wj)
    # same rate: the relative offset straight from W, without cancelling two large offsets
    # (turn radii of 1e12 m in float32)
    o_rel = jnp.where(same_rate, offset(W, wi), oi - oj)
    a0 = D + o_rel
    a1 = jnp.where(wi != 0, vi * jnp.array([0, 0, 1], D.dtype), vi) - \
        jnp.where(wj != 0, vj * jnp.array([0, 0, 1], D.dtype), vj)
    rho = jnp.where(same_rate, jnp.linalg.norm(o_rel),
                    jnp.linalg.norm(oi) + jnp.linalg.norm(oj))
    m = L - rho
    c2, c1, c0 = a1 @ a1, a0 @ a1, a0 @ a0 - m * m
    disc = c1 * c1 - c2 * c0
    sd = jnp.sqrt(jnp.maximum(disc, 0.0))
    h_in = _safe_div(-c1 - sd, c2, -jnp.inf)          # circle bound <= L on [h_in, h_out]
    h_out = _safe_div(-c1 + sd, c2, jnp.where(c0 <= 0, jnp.inf, -jnp.inf))
    usable = (m > 0) & (disc >= 0) & (h_in <= base)
    step = jnp.where(usable, jnp.maximum(base, h_out), base)
    if not arcs:
        return step
    lxy2 = L * L - D[2] * D[2]
    lxy = jnp.sqrt(jnp.maximum(lxy2, 0.0))
    e = a0[:2]                                   # c_i - c_j
    ri, rj = jnp.sqrt(oi[:2] @ oi[:2]), jnp.sqrt(oj[:2] @ oj[:2])
    h_arc = jnp.maximum(_arc_step(e, oi[:2], wi, lxy - rj), _arc_step(-e, oj[:2], wj, lxy - ri))
    # radii beyond 10 L: the UAV is nearly straight and the angles would lose precision
    both = ((wi != 0) & (wj != 0) & (ki.climb_rate == kj.climb_rate) & (lxy2 > 0)
            & (ri < 10 * L) & (rj < 10 * L))
    return jnp.where(both, jnp.maximum(step, h_arc), step)


def _advance(lane: _Lane, ki: Kinematics, kj: Kinematics, r, horizon, tol, arcs=False):
    """One distance evaluation: a certified step, or a Newton/bisection step once bracketed.

    Returns (new lane, finished, value): value is the lifetime when finished.
    """
    dtype = lane.D.dtype
    eps = jnp.finfo(dtype).eps
    d_last = jnp.linalg.norm(lane.D)
    t_cert = lane.t_lo + _certified_step(lane.D, lane.vi, lane.vj, ki, kj, r + 0.5 * tol, arcs)
    rate = _safe_div(lane.D @ (lane.vi - lane.vj), d_last, 0.0)   # d'(t_last)
    t_newton = lane.t_last + _safe_div(r - d_last, rate, jnp.inf)
    inside = (t_newton > lane.t_lo) & (t_newton < lane.t_hi)
    t_refine = jnp.where(inside, t_newton, 0.5 * (lane.t_lo + lane.t_hi))
    past_horizon = ~lane.bracketed & (t_cert >= horizon)
    t_new = jnp.where(lane.bracketed, t_refine, jnp.minimum(t_cert, horizon))

    D, vi, vj = _relative_state(ki, kj, t_new)
    d = jnp.linalg.norm(D)
    crossed = d >= r
    t_lo = jnp.where(crossed, lane.t_lo, t_new)
    t_hi = jnp.where(crossed, t_new, lane.t_hi)
    bracketed = lane.bracketed | crossed
    new = _Lane(t_lo, t_hi, t_new, D, vi, vj, bracketed, lane.steps + 1)

    # converged when the next Newton correction is below the time tolerance: taking it
    # (inside the bracket) leaves an error of order its square
    scale = jnp.maximum(t_new, 1.0)
    correction = _safe_div(r - d, _safe_div(D @ (vi - vj), d, 0.0), jnp.inf)
    on_root = (jnp.abs(d - r) <= 4 * eps * r) | (
        jnp.abs(correction) <= jnp.maximum(_NEWTON_RTOL, 4 * eps) * scale)
    narrow = t_hi - t_lo <= 4 * eps * jnp.maximum(t_hi, 1.0)
    polish = jnp.clip(t_new + jnp.where(jnp.isfinite(correction), correction, 0.0), t_lo, t_hi)
    root = jnp.where(on_root, polish, 0.5 * (t_lo + t_hi))
    finished = past_horizon | (bracketed & (on_root | narrow))
    value = jnp.where(past_horizon, jnp.inf, root)
    return new, finished, value


# --------------------------------------------------------------------------- batched solve

def _take(tree, idx):
    return jax.tree_util.tree_map(lambda a: a[idx], tree)


def _solve_queue(kin: Kinematics, ranges, qi, qj, count, horizon, tol, lanes, max_steps):
    """Lifetimes of the first ``count`` pairs of the queue (qi, qj), all linked at t = 0.

    ``horizon`` is a scalar or one per queued pair. Returns (lifetime (P,), distance
    evaluations (P,)); entries past ``count`` are 0.
    """
    p = qi.shape[0]
    dtype = kin.position.dtype
    sizes = [min(lanes, p)]
    while sizes[-1] // _SHRINK >= _MIN_LANES:
        sizes.append(sizes[-1] // _SHRINK)
    sizes.append(0)

    horizon = jnp.broadcast_to(horizon, (p,))

    def pair_kin(q):   # gathered once per refill and kept in the loop state
        qc = jnp.minimum(q, p - 1)
        i, j = qi[qc], qj[qc]
        return _take(kin, i), _take(kin, j), jnp.minimum(ranges[i], ranges[j]), horizon[qc]

    init = jax.vmap(lambda pk: _initial_lane(pk[0], pk[1], dtype))
    # the arc/disc bound costs two atan2/acos per step: worth it only in small pools
    advance = {arcs: jax.vmap(lambda lane, pk, arcs=arcs: _advance(lane, *pk, tol, arcs))
               for arcs in (False, True)}

    def select(mask, new, old):
        return jax.tree_util.tree_map(
            lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (b.ndim - 1)), a, b), new, old)

    def run_lanes(q, pk, lane, out, evals, ptr, refill):
        active = q < p
        lane, done, value = advance[q.shape[0] <= _ARC_POOL](lane, pk)
        capped = lane.steps >= max_steps
        value = jnp.where(done, value, jnp.where(lane.bracketed,
                                                 0.5 * (lane.t_lo + lane.t_hi), lane.t_lo))
        finished = active & (done | capped)
        slot = jnp.where(finished, q, p)
        out = out.at[slot].set(value, mode="drop")
        evals = evals.at[slot].set(lane.steps, mode="drop")
        q = jnp.where(finished, p, q)
        if refill:   # finished lanes take the next pairs of the queue
            rank = jnp.cumsum(finished) - 1
            cand = ptr + rank
            take = finished & (cand < count)
            q = jnp.where(take, cand, q)
            new_pk = pair_kin(q)
            pk = select(take, new_pk, pk)
            lane = select(take, init(new_pk), lane)
            ptr = jnp.minimum(ptr + jnp.sum(finished, dtype=ptr.dtype), count)
        return q, pk, lane, out, evals, ptr

    q = jnp.where(jnp.arange(sizes[0]) < count, jnp.arange(sizes[0]), p)
    pk = pair_kin(q)
    lane = init(pk)
    out = jnp.zeros(p, dtype)
    evals = jnp.zeros(p, jnp.int32)
    count = jnp.minimum(jnp.asarray(count, jnp.int32), p)   # the queue holds p pairs
    ptr = jnp.minimum(jnp.asarray(sizes[0], jnp.int32), count)
    for phase, (size, nxt) in enumerate(zip(sizes[:-1], sizes[1:])):
        refill = phase == 0
        if phase > 0:   # compact the still-active lanes into a smaller pool
            active = q < p
            idx = jnp.nonzero(active, size=size, fill_value=0)[0]
            keep = jnp.arange(size) < jnp.sum(active)
            lane, pk = _take(lane, idx), _take(pk, idx)
            q = jnp.where(keep, q[idx], p)

        def cond(c, nxt=nxt, refill=refill):
            q, ptr = c[0], c[-1]
            busy = jnp.sum(q < p) > nxt
            return (busy | (ptr < count)) if refill else busy

        def body(c, refill=refill):
            return run_lanes(*c, refill)

        q, pk, lane, out, evals, ptr = jax.lax.while_loop(cond, body,
                                                          (q, pk, lane, out, evals, ptr))
    return out, evals


def _compact(mask, size: int):
    """Flat indices of the first ``size`` True entries of ``mask`` (cumsum + binary search).

    Returns (indices (size,), count, ranks): entries past ``count`` are padding.
    """
    ranks = jnp.cumsum(mask, dtype=jnp.int32)
    targets = jnp.arange(1, size + 1, dtype=jnp.int32)
    idx = jnp.searchsorted(ranks, targets, side="left")
    return jnp.minimum(idx, mask.shape[0] - 1), ranks[-1], ranks


@functools.partial(jax.custom_jvp, nondiff_argnums=(7, 8))
def _queue_lifetimes(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps):
    """Lifetimes of the first ``count`` queued pairs (all linked at t = 0); 0 past count."""
    return _solve_queue(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps)[0]


@_queue_lifetimes.defjvp
def _queue_lifetimes_jvp(lanes, max_steps, primals, tangents):
    kin, ranges, qi, qj, count, horizon, tol = primals
    llt = _queue_lifetimes(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps)
    solved = jnp.isfinite(llt) & (llt > 0)
    t = jnp.where(solved, llt, 0.0)

    def gap(kin, ranges):   # g = |D(t*)| - r_ij, and dg/dt
        D, vi, vj = jax.vmap(_relative_state)(_take(kin, qi), _take(kin, qj), t)
        d2 = jnp.sum(D * D, -1)
        # double where: unsolved pairs sit at t = 0, where coincident UAVs have D = 0 and
        # the norm's derivative would turn zero cotangents into NaN in reverse mode
        pos = solved & (d2 > 0)
        d = jnp.where(pos, jnp.sqrt(jnp.where(pos, d2, 1.0)), 0.0)
        rate = jnp.sum(D * (vi - vj), -1) / jnp.where(pos, d, 1.0)
        return d - jnp.minimum(ranges[qi], ranges[qj]), rate

    (_, rate), (dg, _) = jax.jvp(gap, (kin, ranges), (tangents[0], tangents[1]))
    ok = solved & (rate > 0)
    return llt, jnp.where(ok, -dg / jnp.where(ok, rate, 1.0), 0.0)


def _lifetimes_of(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps, with_evals):
    """Lifetimes (and evaluation counts) of the first ``count`` queued pairs, all linked."""
    if with_evals:   # the counting path is not differentiated
        return _solve_queue(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps)
    llt = _queue_lifetimes(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps)
    return llt, jnp.zeros(qi.shape, jnp.int32)


# --------------------------------------------------------------------------- public API

def uav_ranges(comm_range, n, dtype):
    """One range per UAV, m, from a scalar or an (N,) array; ValueError if not finite > 0."""
    r = jnp.asarray(comm_range, dtype)
    if r.ndim == 0:
        r = jnp.full((n,), r)
    if r.shape != (n,):
        raise ValueError(f"comm_range: expected a scalar or one range per UAV ({n},), "
                         f"got shape {r.shape}")
    if not isinstance(r, jax.core.Tracer):
        bad = np.flatnonzero(~(np.isfinite(np.asarray(r)) & (np.asarray(r) > 0)))
        if bad.size:
            raise ValueError(f"comm_range: UAV {bad[0]}: expected a finite range > 0 m, "
                             f"got {float(r[bad[0]])}")
    return r


def _check_args(horizon, tol):
    for name, v in (("horizon", horizon), ("tol", tol)):
        if isinstance(v, jax.core.Tracer):
            continue
        a = np.asarray(v, dtype=float)
        bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)).reshape(-1))
        if bad.size:
            where = f" (entry {bad[0]})" if a.ndim else ""
            raise ValueError(f"{name}: expected finite numbers > 0, got "
                             f"{a.reshape(-1)[bad[0]]}{where}")


def _bucket(n: int) -> int:
    """Padded size: sizes of similar magnitude share one compiled kernel (steps of 1/8)."""
    if n <= 16:
        return 16
    step = 1 << max(0, (n - 1).bit_length() - 4)
    return -(-n // step) * step


def _queue_size(count_fn, fallback: int, bound):
    """Static buffer length: the bucketed count when it can be read (also under grad
    and jvp, whose primals are concrete), else the caller's ``bound`` or ``fallback``."""
    if bound is not None:
        return max(1, int(bound))
    try:
        return min(fallback, _bucket(max(1, int(count_fn()))))
    except (jax.errors.ConcretizationTypeError, TypeError):
        return fallback


def _padded(swarm: Swarm, ranges, n_pad):
    pad = n_pad - swarm.position.shape[0]
    fields = [jnp.pad(jnp.asarray(f), ((0, pad),) + ((0, 0),) * (jnp.ndim(f) - 1))
              for f in swarm]
    return Swarm(*fields), jnp.pad(ranges, (0, pad), constant_values=1.0)


def _sweep_width(ranges, valid):
    # slack for float32 rounding of large coordinates in the strip tests (8 cm at 800 m)
    return jnp.max(jnp.where(valid, ranges, 0.0)) * (1.0 + 1e-4)


@jax.jit
def _count_candidates(position, ranges, valid):
    return count_candidates(position, _sweep_width(ranges, valid), valid)


@functools.partial(jax.jit, static_argnames=("size", "lanes", "max_steps", "with_evals"))
def _links_kernel(swarm, ranges, valid, horizon, tol, size, lanes, max_steps, with_evals):
    """Linked pairs (i, j), their count, lifetimes and evaluation counts, in buffers of
    ``size``; ``overflow`` when the sweep listed more candidates than ``size``."""
    kin = kinematics(swarm)
    ci, cj, n_cand = candidates(kin.position, _sweep_width(ranges, valid), valid, size)
    linked = _linked_pairs(kin.position, ranges, ci, cj) & (jnp.arange(size) < n_cand)
    order, count, _ = _compact(linked, size)
    qi, qj = ci[order], cj[order]
    llt, evals = _lifetimes_of(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps,
                               with_evals)
    return qi, qj, count, llt, evals, n_cand > size


def _links(swarm, comm_range, horizon, tol, max_candidates, lanes, max_steps, with_evals):
    """Shared front of the dense and the COO forms: validation, bucketing, the solve."""
    _check_args(horizon, tol)
    n = swarm.position.shape[0]
    dtype = float_dtype(swarm)
    padded, ranges = _padded(swarm, uav_ranges(comm_range, n, dtype), _bucket(n))
    n_pad = padded.position.shape[0]
    valid = jnp.arange(n_pad) < n
    size = _queue_size(lambda: _count_candidates(padded.position, ranges, valid),
                       max(1, n_pad * (n_pad - 1) // 2), max_candidates)
    return _links_kernel(padded, ranges, valid, horizon, tol, size, lanes, max_steps,
                         with_evals)


@functools.partial(jax.jit, static_argnames=("n",))
def _to_dense(qi, qj, count, llt, evals, overflow, n):
    ok = jnp.arange(qi.shape[0]) < count
    ri, rj = jnp.where(ok, qi, n), jnp.where(ok, qj, n)
    m = jnp.zeros((n, n), llt.dtype).at[ri, qj].set(llt, mode="drop")
    m = jnp.where(overflow, jnp.nan, m.at[rj, qi].set(llt, mode="drop"))
    e = jnp.zeros((n, n), jnp.int32).at[ri, qj].set(evals, mode="drop")
    e = e.at[rj, qi].set(evals, mode="drop")
    diag = jnp.arange(n)
    return m.at[diag, diag].set(jnp.inf), e


@functools.partial(jax.jit, static_argnames=("size",))
def _candidate_links(position, ranges, valid, size):
    ci, cj, n_cand = candidates(position, _sweep_width(ranges, valid), valid, size)
    return ci, cj, _linked_pairs(position, ranges, ci, cj) & (jnp.arange(size) < n_cand)


def linked_pairs(swarm: Swarm, comm_range) -> np.ndarray:
    """(K, 2) int pairs i < j within range at t0, found by the strip sweep (no N^2 pass).

    Host function (the output length is data dependent); not jittable.
    """
    n = swarm.position.shape[0]
    dtype = float_dtype(swarm)
    ranges = uav_ranges(comm_range, n, dtype)
    valid = jnp.ones(n, bool)
    size = _bucket(max(1, int(_count_candidates(swarm.position, ranges, valid))))
    ci, cj, ok = (np.asarray(a) for a in _candidate_links(swarm.position, ranges, valid, size))
    i, j = ci[ok], cj[ok]
    return np.stack([np.minimum(i, j), np.maximum(i, j)], -1).astype(np.int64)


def lifetime_matrix(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                    max_candidates: int | None = None, lanes: int = DEFAULT_LANES,
                    max_steps: int = DEFAULT_MAX_STEPS, return_evaluations: bool = False):
    """Link lifetime of every pair of UAVs, in one jitted call.

    Args:
      swarm: the swarm at time t0 (positions m, heading rad, speeds m/s,
        curvature 1/m, climb rate m/s).
      comm_range: transmission range, m: a scalar or one per UAV
        (r_ij = min(r_i, r_j)).
      horizon: s; lifetimes beyond it are +inf.
      tol: m; no excursion beyond the range deeper than ``tol`` is skipped.
      max_candidates: static bound on the candidate pairs of the strip sweep
        (a superset of the linked pairs, about 2x). By default they are counted
        first (one cheap call) and bucketed; under ``jax.jit`` or ``vmap`` they
        cannot be counted and the bound is N(N-1)/2 (correct, slower). If the
        bound is too small the whole matrix is NaN off the diagonal.
      lanes: size of the solver's lane pool (tuning, not semantics).
      max_steps: distance evaluations per pair before the solver stops and
        reports its certified lower bound (never reached in practice; such a
        pair shows ``max_steps`` in the evaluation counts).
      return_evaluations: also return the (N, N) int count of distance
        evaluations per pair (not differentiable).

    Returns:
      (N, N) array, s: LLT_ij = inf{t >= 0 : |p_i(t) - p_j(t)| >= r_ij};
      0 where the pair is not linked now, +inf where it does not break within
      the horizon and on the diagonal. Symmetric. The dtype follows the inputs
      (float64 when x64 is on). Differentiable (custom JVP, see module doc).
    """
    qi, qj, count, llt, evals, overflow = _links(swarm, comm_range, horizon, tol,
                                                 max_candidates, lanes, max_steps,
                                                 return_evaluations)
    m, e = _to_dense(qi, qj, count, llt, evals, overflow, swarm.position.shape[0])
    return (m, e) if return_evaluations else m


def lifetime_links(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                   lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS):
    """Linked pairs and their lifetimes as a pair list (COO): no N x N array anywhere.

    For swarms too big for a dense matrix. Candidates come from a strip sweep
    (:mod:`llt_jax.neighbours`), O(N log N + pairs). Not jittable (the output
    length is the number of links); under ``jit`` use :func:`lifetime_pairs`.

    Returns:
      (pairs (K, 2) int, i < j in each row, rows in no particular order; lifetimes
      (K,) s) for the K pairs linked at t0.
    """
    qi, qj, count, llt, _, _ = _links(swarm, comm_range, horizon, tol, None, lanes,
                                      max_steps, False)
    k = int(count)
    lo, hi = jnp.minimum(qi[:k], qj[:k]), jnp.maximum(qi[:k], qj[:k])
    return jnp.stack([lo, hi], -1), llt[:k]


def _linked_pairs(position, ranges, pi, pj):
    d = position[pi] - position[pj]
    r = jnp.minimum(ranges[pi], ranges[pj])
    return (pi != pj) & (jnp.sum(d * d, -1) < r * r)


@jax.jit
def _count_pairs(position, ranges, pi, pj):
    return jnp.sum(_linked_pairs(position, ranges, pi, pj))


def pairs_solve(swarm, ranges, pi, pj, horizon, tol, size, lanes, max_steps, with_evals):
    """Lifetimes of the pairs (pi, pj) with a queue of ``size`` linked pairs (traceable;
    the body of :func:`lifetime_pairs`, also run per device by :mod:`llt_jax.sharding`)."""
    kin = kinematics(swarm)
    linked = _linked_pairs(kin.position, ranges, pi, pj)
    order, count, ranks = _compact(linked, size)
    horizon = jnp.broadcast_to(horizon, pi.shape)[order]
    llt, evals = _lifetimes_of(kin, ranges, pi[order], pj[order], count, horizon, tol,
                               lanes, max_steps, with_evals)
    slot = jnp.where(jnp.arange(size) < count, order, pi.shape[0])
    out = jnp.zeros(pi.shape, llt.dtype).at[slot].set(llt, mode="drop")
    out = jnp.where(pi == pj, jnp.inf, jnp.where(linked & (ranks > size), jnp.nan, out))
    return out, jnp.zeros(pi.shape, jnp.int32).at[slot].set(evals, mode="drop")


_pairs_kernel = jax.jit(pairs_solve, static_argnames=("size", "lanes", "max_steps", "with_evals"))


def check_pairs(pairs, n: int):
    """``pairs`` as a (P, 2) integer array of UAV indices in [0, n); ValueError otherwise."""
    pairs = jnp.asarray(pairs)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or not jnp.issubdtype(pairs.dtype, jnp.integer):
        raise ValueError(f"pairs: expected a (P, 2) integer array, got shape {pairs.shape} "
                         f"dtype {pairs.dtype}")
    if not isinstance(pairs, jax.core.Tracer) and pairs.size and (
            int(pairs.min()) < 0 or int(pairs.max()) >= n):
        raise ValueError(f"pairs: indices must lie in [0, {n}), got [{int(pairs.min())}, "
                         f"{int(pairs.max())}]")
    return pairs


def lifetime_pairs(swarm: Swarm, pairs, comm_range, horizon=DEFAULT_HORIZON, *,
                   tol=DEFAULT_TOL, max_links: int | None = None, lanes: int = DEFAULT_LANES,
                   max_steps: int = DEFAULT_MAX_STEPS, return_evaluations: bool = False):
    """Link lifetimes of a list of pairs (COO), for swarms too big for a dense matrix.

    Args:
      swarm, comm_range, horizon, tol, lanes, max_steps: as in :func:`lifetime_matrix`.
      pairs: (P, 2) integer UAV indices; a pair (i, i) gives +inf.
      horizon: s, a scalar or one per pair.
      max_links: static bound on linked pairs among ``pairs`` (default: counted, else P).

    Returns:
      (P,) lifetimes, s (and (P,) evaluation counts if ``return_evaluations``).
    """
    _check_args(horizon, tol)
    n = swarm.position.shape[0]
    pairs = check_pairs(pairs, n)
    dtype = float_dtype(swarm)
    ranges = uav_ranges(comm_range, n, dtype)
    pi, pj = pairs[:, 0], pairs[:, 1]
    size = _queue_size(lambda: _count_pairs(swarm.position, ranges, pi, pj),
                       max(1, pairs.shape[0]), max_links)
    llt, evals = _pairs_kernel(swarm, ranges, pi, pj, horizon, tol, size, lanes, max_steps,
                               return_evaluations)
    return (llt, evals) if return_evaluations else llt


def pair_lifetime(a: Swarm, b: Swarm, comm_range, horizon=DEFAULT_HORIZON, *,
                  tol=DEFAULT_TOL):
    """Lifetime of the link between two single UAVs (fields without the UAV axis).

    Works under ``jax.vmap``, ``jax.jit`` and both differentiation modes.

    Returns:
      Scalar LLT, s (0 if not linked, +inf if unbroken within the horizon).
    """
    both = Swarm(*[jnp.stack([jnp.asarray(x), jnp.asarray(y)]) for x, y in zip(a, b)])
    return lifetime_pairs(both, np.array([[0, 1]]), comm_range, horizon, tol=tol,
                          max_links=1, lanes=1)[0]
