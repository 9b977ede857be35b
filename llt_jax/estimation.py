"""A UAV's constant-curvature state from its GPS fixes.

**Least squares over a window** (:func:`fit_swarm`, what ``llt-jax estimate`` uses). For
each UAV the newest ``window`` fixes (any spacing) are fitted by the motion the engine
assumes: horizontally ``p(t) = p0 + V tau e^{i psi} g(kappa V tau)`` with
``g(phi) = (e^{i phi} - 1) / (i phi)`` (the chord of :mod:`llt_jax.motion`, smooth
through kappa = 0) and ``tau = t - t_last``, vertically ``z0 + vz tau``. Two horizontal
models are fitted: straight (kappa = 0, linear least squares) and arc (Levenberg-
Marquardt over x0, y0, psi, V, kappa, started from the straight fit and from two
three-fix circles, the best kept). Straight vs arc is a likelihood-ratio test against
the stated GPS noise sigma (independent, per coordinate): the arc is taken when

    (RSS_straight - RSS_arc) / sigma^2 > 10.83   (chi^2 with 1 dof, 0.1 % false arcs)

so a straight flight comes back straight unless its fixes really bend. Each UAV is
also checked for consistency: RSS / sigma^2 of the chosen model (horizontal and
vertical) beyond the 0.1 % point of its chi^2 law means the fixes do not fit one
constant-curvature motion with that noise (a trajectory change inside the window, or
a sigma stated too small). The fit gives the state at any time, so all UAVs are
reported at one common time ``at``. A UAV that turns more than half a circle between
two consecutive fixes is aliased (no method can tell); keep fixes closer in time.

Measured on 400 random UAVs (V 10-40 m/s, R 50-600 m, a third straight, range 800 m,
2742 linked pairs with a finite LLT; 10 fixes per UAV, window 10), |LLT error| median /
90th percentile, s, against the three-fix method on the newest three fixes
(``collinear_tol`` = max(1 mm, 3 sigma)):

    sigma     fixes 1 s apart                  fixes 5 s apart
              window fit     three fixes       window fit       three fixes
    0.01 m    0.002 / 0.02   0.03 / 0.5        0.0004 / 0.002   0.003 / 0.03
    0.1 m     0.02  / 0.2    0.3  / 9          0.004  / 0.02    0.03  / 0.3
    1 m       0.2   / 2.7    4    / 45         0.04   / 0.2     0.2   / 3

Every straight flight came back straight at all six settings; arcs were found except
2 % of them at 1 m with fixes 1 s apart (radii the noise hides). A few grazing pairs
(their distance barely touches the range) keep large errors under any estimate: a
centimetre decides whether they break now or much later.

**Three fixes, closed form** (:func:`estimate_swarm`). Three fixes a, b, c (oldest
first) on a circle determine it. With horizontal chords B = b - a, C = c - b,
A = c - a and angles measured by atan2(cross, dot), inscribed angles give everything
without the centre:

* the turn angle at b, delta = angle(B -> C), is half the heading change from a to c
  (sign: + CCW, - CW); curvature kappa = 2 sin(delta) / |A|;
* heading at c: psi_c = dir(C) + angle(B -> A);
* speed V = |A| / (sinc(delta) (dt_ab + dt_bc)); climb rate (z_c - z_a) / (dt_ab + dt_bc).

Exact without noise for uneven spacing. With noise of std sigma per coordinate and
chord l = V dt, std(kappa) ~ sqrt(6) sigma / l^2, std(psi_c) ~ 2.55 sigma / l,
std(V) ~ sigma / (sqrt(2) dt) (tested against Monte Carlo): with fixes 1 s apart at
20 m/s, sigma = 1 m gives std(kappa) ~ 6e-3 1/m, more than the curvature of any
radius over 170 m, and even 1 cm noise turns straight flights into arcs of tens of
kilometres radius (LLT errors of a minute). Prefer :func:`fit_swarm`.

Both functions compute in NumPy float64 on the host (positions far from the origin
keep their accuracy whatever JAX's precision).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .limits import check_number
from .swarm import Swarm

__all__ = ["estimate_swarm", "fit_swarm", "TrackFit", "chi2_quantile", "DEFAULT_WINDOW",
           "ARC_TEST_LEVEL", "DEFAULT_COLLINEAR_TOL", "three_fix_state"]

#: Fixes per UAV the least-squares fit uses (the newest ones).
DEFAULT_WINDOW = 10
#: m: with three fixes, a middle fix this close to the line through the others is straight.
DEFAULT_COLLINEAR_TOL = 1e-3

#: False-alarm probability of the straight-vs-arc and consistency tests.
ARC_TEST_LEVEL = 1e-3

_LM_ITERATIONS = 60


class TrackFit(NamedTuple):
    """What :func:`fit_swarm` found, one row per UAV.

    Attributes:
      swarm: the :class:`Swarm` at time ``at`` (NumPy float64 fields).
      straight: (N,) bool, the arc did not fit significantly better than a straight line.
      rms: (N,) m, RMS residual per coordinate of the chosen model (about sigma when the
        model holds).
      consistent: (N,) bool, the residuals are within what sigma allows (chi^2 test).
      used: (N,) int, the fixes fitted.
    """

    swarm: Swarm
    straight: np.ndarray
    rms: np.ndarray
    consistent: np.ndarray
    used: np.ndarray


def chi2_quantile(p: float, dof):
    """Upper-tail quantile q of chi^2 with integer ``dof`` degrees of freedom,
    P(X > q) = p, by bisection on the closed-form survival function (an erfc term plus
    a Poisson-like sum)."""
    k = np.asarray(dof)
    out = np.empty(k.shape)
    for d in np.unique(k):
        lo, hi = 0.0, 10.0 * float(d) + 200.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _chi2_survival(mid, int(d)) > p else (lo, mid)
        out[k == d] = 0.5 * (lo + hi)
    return out if out.ndim else float(out)


def _chi2_survival(x: float, k: int) -> float:
    """P(X > x) for X ~ chi^2 with k dof (integer k >= 1)."""
    h = x / 2
    if k % 2 == 0:
        term, total = math.exp(-h), 0.0
        for i in range(k // 2):
            total += term
            term *= h / (i + 1)
        return total
    term = math.exp(-h) * math.sqrt(h) / math.gamma(1.5)
    total = math.erfc(math.sqrt(h))
    for i in range(k // 2):
        total += term
        term *= h / (i + 1.5)
    return total


# --------------------------------------------------------------------------- closed form

def _angle(u, v):
    """Signed angle from 2-D vector u to v, rad in (-pi, pi]."""
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1]
    return np.arctan2(cross, dot)


def three_fix_state(a, b, c, span, collinear_tol):
    """Engine-form fields at c from three fixes (N, 3) over ``span`` = t_c - t_a (N,), with
    NumPy alone (the trace readers use it before JAX is imported)."""
    B, C, A = (b - a)[:, :2], (c - b)[:, :2], (c - a)[:, :2]
    chord = np.hypot(A[:, 0], A[:, 1])
    safe = np.where(chord > 0, chord, 1.0)
    offset = np.abs(A[:, 0] * B[:, 1] - A[:, 1] * B[:, 0]) / safe   # b from the line a-c
    straight = offset <= collinear_tol
    delta = np.where(straight, 0.0, _angle(B, C))
    heading = np.where(straight, np.arctan2(A[:, 1], A[:, 0]),
                       np.arctan2(C[:, 1], C[:, 0]) + _angle(B, A))
    hover = chord == 0
    return dict(position=c, heading=np.where(hover, 0.0, np.angle(np.exp(1j * heading))),
                speed=np.where(hover, 0.0, chord / (np.sinc(delta / np.pi) * span)),
                curvature=np.where(hover, 0.0, 2.0 * np.sin(delta) / safe),
                climb_rate=(c[:, 2] - a[:, 2]) / span)


def _fixes(name, x):
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name}: UAV {bad[0][0]}: expected finite numbers, got "
                         f"{a[bad[0][0]].tolist()}")
    return a


def _intervals(dt, n):
    parts = dt if isinstance(dt, (tuple, list)) and len(dt) == 2 else (dt, dt)
    out = []
    for k, d in enumerate(parts):
        a = np.asarray(d, dtype=float)
        if a.ndim and a.shape != (n,):
            raise ValueError(f"dt: expected a scalar, one per UAV ({n},), or a pair "
                             f"(dt_ab, dt_bc) of those; got shape {a.shape}")
        a = np.broadcast_to(a, (n,))
        bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
        if bad.size:
            which = "dt" if parts[0] is parts[1] else ("dt_ab", "dt_bc")[k]
            raise ValueError(f"{which}: UAV {bad[0]}: expected a finite interval > 0 s, got "
                             f"{float(a[bad[0]])}")
        out.append(a)
    return out


def estimate_swarm(fix_a, fix_b, fix_c, dt, *, collinear_tol=DEFAULT_COLLINEAR_TOL) -> Swarm:
    """Constant-curvature states of N UAVs from three consecutive GPS fixes each.

    Args:
      fix_a, fix_b, fix_c: (N, 3) positions, m, oldest first.
      dt: s, the time between fixes: a scalar or (N,) for even spacing, or a
        pair (dt_ab, dt_bc) of those for uneven spacing.
      collinear_tol: m; b within this distance of the line a-c means straight.

    Returns:
      The :class:`Swarm` at the time of ``fix_c``: position c, heading psi_c,
      speed, signed curvature kappa and climb rate (formulas in the module
      doc). A UAV whose three fixes coincide is hovering (speed 0, heading 0).
      JAX arrays of JAX's default float.

    Raises:
      ValueError: bad shapes, non-finite fixes, intervals <= 0, or a UAV whose
        first and last fixes coincide while the middle one differs (a full
        circle between fixes: ambiguous), naming the UAV.
    """
    a, b, c = _fixes("fix_a", fix_a), _fixes("fix_b", fix_b), _fixes("fix_c", fix_c)
    n = a.shape[0]
    if b.shape[0] != n or c.shape[0] != n:
        raise ValueError(f"fix_b, fix_c: expected {n} rows like fix_a, got {b.shape[0]} and "
                         f"{c.shape[0]}")
    dt_ab, dt_bc = _intervals(dt, n)
    check_number("collinear_tol", collinear_tol, low=0, unit="m")
    loop = np.flatnonzero(np.all(a[:, :2] == c[:, :2], -1) & np.any(a[:, :2] != b[:, :2], -1))
    if loop.size:
        raise ValueError(f"fix_a, fix_c: UAV {loop[0]}: the first and last fixes coincide but "
                         "the middle one differs (a full circle between fixes); use fixes "
                         "closer in time")
    return Swarm.create(**three_fix_state(a, b, c, dt_ab + dt_bc, collinear_tol))


# --------------------------------------------------------------------------- least squares

def _g(phi):
    """g(phi) = (e^{i phi} - 1) / (i phi) and its derivative, without cancellation."""
    g = np.sinc(phi / np.pi) + 0.5j * phi * np.sinc(phi / (2 * np.pi)) ** 2
    small = np.abs(phi) < 0.05
    p = np.where(small, 1.0, phi)
    closed = ((p * np.cos(p) - np.sin(p)) + 1j * (p * np.sin(p) - (1 - np.cos(p)))) / p ** 2
    f2 = phi * phi
    series = (phi * (-1 / 3 + f2 * (1 / 30 - f2 / 840))
              + 1j * (0.5 + f2 * (-1 / 8 + f2 * (1 / 144 - f2 / 5760))))
    return g, np.where(small, series, closed)


def _arc_model(theta, tau):
    """Horizontal positions (complex, (N, W)) and the Jacobian (N, W, 5) of the arc model
    in theta = (x0, y0, psi, V, kappa)."""
    x0, y0, psi, v, kappa = (theta[:, k:k + 1] for k in range(5))
    phi = kappa * v * tau
    g, dg = _g(phi)
    turn = np.exp(1j * psi)
    d = v * tau * turn * g
    jac = np.stack([np.ones_like(d), np.full_like(d, 1j), 1j * d,
                    tau * turn * (g + phi * dg), (v * tau) ** 2 * turn * dg], -1)
    return x0 + 1j * y0 + d, jac


def _levenberg_marquardt(theta, tau, obs, w):
    """Weighted least squares of the arc model from ``theta`` (N, 5); returns (theta, RSS)."""
    def rss_of(th):
        r = obs - _arc_model(th, tau)[0]
        return np.sum(w * (r.real ** 2 + r.imag ** 2), -1)

    rss = rss_of(theta)
    lam = np.full(theta.shape[0], 1e-3)
    for _ in range(_LM_ITERATIONS):
        model, jac = _arc_model(theta, tau)
        r = obs - model
        jr = np.concatenate([jac.real, jac.imag], 1) * np.concatenate([w, w], 1)[..., None]
        rr = np.concatenate([r.real, r.imag], 1)
        jj = np.concatenate([jac.real, jac.imag], 1)
        h = np.einsum("nwp,nwq->npq", jr, jj)
        grad = np.einsum("nwp,nw->np", jr, rr)
        diag = np.einsum("npp->np", h)
        # Marquardt's scaling, with a floor so a parameter the data cannot see (kappa of
        # a hovering UAV) keeps the system positive definite
        diag = diag + 1e-12 * diag.max(-1, keepdims=True) + 1e-300
        step = np.linalg.solve(h + (lam[:, None] * diag)[:, :, None] * np.eye(5),
                               grad[..., None])[..., 0]
        trial = theta + np.where(np.isfinite(step), step, 0.0)
        new = rss_of(trial)
        better = new < rss
        theta = np.where(better[:, None], trial, theta)
        rss = np.where(better, new, rss)
        lam = np.clip(np.where(better, lam / 3, lam * 4), 1e-12, 1e12)
    return theta, rss


def _line_fit(tau, values, w):
    """Weighted straight-line fit values ~ a + b tau per row; returns (a, b, RSS)."""
    sw, st, stt = w.sum(-1), (w * tau).sum(-1), (w * tau * tau).sum(-1)
    sv, stv = (w * values).sum(-1), (w * tau * values).sum(-1)
    det = sw * stt - st * st
    ok = det > 0
    det = np.where(ok, det, 1.0)
    b = np.where(ok, (sw * stv - st * sv) / det, 0.0)
    a = np.where(ok, (stt * sv - st * stv) / det, sv / np.maximum(sw, 1))
    r = values - a[:, None] - b[:, None] * tau
    return a, b, np.sum(w * np.abs(r) ** 2, -1)


def _padded_window(times, fixes, window):
    n = len(times)
    used = np.array([min(len(t), window) for t in times])
    width = int(used.max())
    t = np.zeros((n, width))
    xyz = np.zeros((n, width, 3))
    w = np.zeros((n, width))
    for k in range(n):
        m = used[k]
        t[k, :m], xyz[k, :m], w[k, :m] = times[k][-m:], fixes[k][-m:], 1.0
        t[k, m:], xyz[k, m:] = t[k, m - 1], xyz[k, m - 1]    # weight 0: padding
    return t, xyz, w, used


def _check_tracks(times, fixes, sigma, window):
    if len(times) != len(fixes) or not len(times):
        raise ValueError(f"times, fixes: expected one entry per UAV each, got {len(times)} "
                         f"and {len(fixes)}")
    ts, ps = [], []
    for k, (t, p) in enumerate(zip(times, fixes)):
        t = np.asarray(t, float).reshape(-1)
        p = np.asarray(p, float)
        if p.shape != (t.size, 3):
            raise ValueError(f"fixes: UAV {k}: expected shape ({t.size}, 3), got {p.shape}")
        if t.size < 3:
            raise ValueError(f"times: UAV {k}: {t.size} fix(es), need at least 3")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ValueError(f"times, fixes: UAV {k}: expected finite numbers")
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"times: UAV {k}: expected strictly increasing times")
        ts.append(t)
        ps.append(p)
    s = np.broadcast_to(np.asarray(sigma, float), (len(ts),))
    bad = np.flatnonzero(~(np.isfinite(s) & (s > 0)))
    if bad.size:
        raise ValueError(f"sigma: UAV {bad[0]}: expected the GPS noise std > 0 m, got "
                         f"{float(s[bad[0]])}")
    if isinstance(window, bool) or int(window) != window or window < 3:
        raise ValueError(f"window: expected an integer >= 3 (fixes), got {window!r}")
    return ts, ps, s


def fit_swarm(times, fixes, sigma, *, at=None, window: int = DEFAULT_WINDOW) -> TrackFit:
    """Constant-curvature states of N UAVs by least squares over their newest fixes.

    Args:
      times: N sequences of fix times, s, strictly increasing per UAV, 3 or more each.
      fixes: N arrays (M_k, 3) of positions, m, matching ``times``.
      sigma: m, the GPS noise std per coordinate (scalar or (N,)), > 0. It decides
        straight vs arc and the consistency check (module doc); state it honestly.
      at: s, the common time of the returned states (default the newest fix of all).
      window: the newest this many fixes of each UAV are fitted (>= 3).

    Returns:
      A :class:`TrackFit`; its ``swarm`` holds the states at ``at`` (NumPy float64).

    Raises:
      ValueError: ragged or non-finite input, fewer than 3 fixes, times not increasing,
        sigma <= 0, a bad window or ``at``, naming the UAV (row of ``times``).
    """
    ts, ps, sig = _check_tracks(times, fixes, sigma, window)
    t, xyz, w, used = _padded_window(ts, ps, int(window))
    t_last = t[np.arange(len(ts)), used - 1]
    at = float(max(tt[-1] for tt in ts)) if at is None else at
    if isinstance(at, bool) or not math.isfinite(at):
        raise ValueError(f"at: expected a finite time, s, got {at!r}")
    tau = t - t_last[:, None]
    obs = xyz[..., 0] + 1j * xyz[..., 1]

    # straight: linear least squares; vertical: the same line fit in z
    p0, vel, rss_line = _line_fit(tau, obs, w)
    z0, vz, rss_z = _line_fit(tau, xyz[..., 2], w)
    line = np.stack([p0.real, p0.imag, np.angle(vel), np.abs(vel), np.zeros_like(z0)], -1)

    # arc: Levenberg-Marquardt from the line and from two three-fix circles
    rows = np.arange(len(ts))
    best, rss_arc = _levenberg_marquardt(line, tau, obs, w)
    for picks in ((used - 3, used - 2, used - 1), (0 * used, (used - 1) // 2, used - 1)):
        a, b, c = (xyz[rows, k] for k in picks)
        f = three_fix_state(a, b, c, t[rows, picks[2]] - t[rows, picks[0]], 0.0)
        start = np.stack([c[:, 0], c[:, 1], f["heading"], f["speed"], f["curvature"]], -1)
        theta, rss = _levenberg_marquardt(start, tau, obs, w)
        better = rss < rss_arc
        best, rss_arc = np.where(better[:, None], theta, best), np.where(better, rss, rss_arc)

    var = sig ** 2
    straight = (rss_line - rss_arc) / var <= chi2_quantile(ARC_TEST_LEVEL, 1)
    theta = np.where(straight[:, None], line, best)
    rss = np.where(straight, rss_line, rss_arc) + rss_z
    dof = 3 * used - np.where(straight, 4, 5) - 2
    consistent = (dof <= 0) | (rss / var <= chi2_quantile(ARC_TEST_LEVEL, np.maximum(dof, 1)))

    # the state at `at`; V < 0 is the same motion as (-V, psi + pi, -kappa)
    flip = theta[:, 3] < 0
    theta[flip, 2] += np.pi
    theta[flip, 3:5] *= -1
    dt_at = at - t_last
    here, _ = _arc_model(theta, dt_at[:, None])
    position = np.stack([here[:, 0].real, here[:, 0].imag, z0 + vz * dt_at], -1)
    heading = theta[:, 2] + theta[:, 4] * theta[:, 3] * dt_at
    fields = dict(position=position, heading=np.angle(np.exp(1j * heading)),
                  speed=theta[:, 3], curvature=theta[:, 4], climb_rate=vz)
    return TrackFit(Swarm(**fields), straight, np.sqrt(rss / (3 * used)), consistent, used)
