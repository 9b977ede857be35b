"""Swarm state: one row per UAV, every trajectory as constant-curvature motion.

A UAV moves with horizontal speed ``V`` along heading ``psi`` (rad, CCW from
+x) with signed curvature ``kappa`` (+1/R counter-clockwise, -1/R clockwise,
0 straight) and climbs at ``vz``. The report's three cases (arc/arc,
arc/straight, straight/straight) are all this one motion; see
:mod:`llt_jax.motion`.

**Ellipses.** A swarm may also carry :class:`EllipseAxes` (``Swarm.ellipse``): the UAVs
whose ``semi_major`` is > 0 fly an ellipse with those axes at constant ground speed V
(:mod:`llt_jax.ellipse`), counter-clockwise when their curvature is > 0, clockwise when
< 0. Their row is their state now: position, heading (the tangent), speed and climb rate
fix where on the ellipse they are and so its centre, as position, heading and curvature
fix an arc's centre; the curvature's magnitude is not used (:func:`hello_fields` and
:func:`~llt_jax.ellipse.ellipse_swarm` store the ellipse's curvature there, so that
the row is also the UAV's instantaneous constant-curvature state).

**Validation.** :class:`Swarm` is a plain NamedTuple (a pytree), so ``Swarm(...)`` and
``._replace(...)`` check nothing; every engine entry point runs :func:`check_swarm`,
which always checks shapes (they are static, also under ``jit``) and, whenever the
values are concrete, that they are finite and speeds are >= 0. Under ``jit`` the
values are traced: the engine then marks pairs with non-finite or negative inputs as
failed (``Status.BAD_INPUT``, NaN lifetime) instead of raising.

This module does not import JAX at import time: file readers and the command line
validate with NumPy before JAX (and its precision) is set up.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np

from .ellipse_points import anomaly_on_ellipse, curvature_at_heading
from .numerics import wrap_angle

if TYPE_CHECKING:
    import jax

__all__ = ["Swarm", "EllipseAxes", "STATES", "parse_state", "validate_swarm", "check_swarm",
           "hello_fields", "float_dtype", "check_finite", "FIELDS", "AXES"]

#: Movement states of the report's Hello message and their direction sign.
STATES = {"cw": -1, "clockwise": -1, "ccw": 1, "counterclockwise": 1,
          "counter-clockwise": 1, "straight": 0}

#: Relative tolerance on |p - c| = R for an arc row.
ON_CIRCLE_RTOL = 1e-6

#: Field names in order (the constant-curvature state; ``ellipse`` is optional).
FIELDS = ("position", "heading", "speed", "curvature", "climb_rate")

#: Fields of :class:`EllipseAxes`.
AXES = ("semi_major", "semi_minor", "orientation")


class EllipseAxes(NamedTuple):
    """Ellipses of the UAVs on elliptical orbits (a pytree; leaves (N,), row k is UAV k).

    Attributes:
      semi_major: a, m; 0 for a UAV that flies its constant-curvature motion.
      semi_minor: b, m, 0 < b <= a where a > 0 (finite, not used, where a = 0).
      orientation: psi, direction of the major axis, rad CCW from +x (finite everywhere).
    """

    semi_major: "jax.Array"
    semi_minor: "jax.Array"
    orientation: "jax.Array"


class Swarm(NamedTuple):
    """A pytree of per-UAV arrays (row k is UAV k).

    Attributes:
      position: (N, 3) metres.
      heading: (N,) radians, direction of horizontal motion, CCW from +x.
      speed: (N,) horizontal speed, m/s, >= 0.
      curvature: (N,) signed curvature 1/m: +1/R CCW, -1/R CW, 0 straight.
      climb_rate: (N,) vertical speed, m/s.
      ellipse: :class:`EllipseAxes` or None (every UAV on arcs and straights); the
        UAVs with semi_major > 0 fly ellipses (module doc).
    """

    position: "jax.Array"
    heading: "jax.Array"
    speed: "jax.Array"
    curvature: "jax.Array"
    climb_rate: "jax.Array"
    ellipse: EllipseAxes | None = None

    @property
    def size(self) -> int:
        """Number of UAVs."""
        return self.position.shape[0]

    @classmethod
    def create(cls, position, heading, speed, curvature=None, climb_rate=None,
               ellipse=None) -> "Swarm":
        """Validated swarm from engine-form fields (curvature, climb default 0).

        ``ellipse``: optional :class:`EllipseAxes` (or a tuple of its three fields).

        Raises:
          ValueError: naming the field (and UAV) for a wrong shape, a non-number, a
            non-finite value, a negative speed or bad ellipse axes.
        """
        import jax.numpy as jnp

        position = _float_array("position", position)
        n = position.shape[0] if position.ndim == 2 else -1
        zeros = np.zeros(max(n, 0))
        fields = dict(position=position, heading=_float_array("heading", heading),
                      speed=_float_array("speed", speed),
                      curvature=zeros if curvature is None else _float_array("curvature",
                                                                             curvature),
                      climb_rate=zeros if climb_rate is None else _float_array("climb_rate",
                                                                               climb_rate))
        if ellipse is not None:
            _check_axes_tuple(ellipse)
            fields["ellipse"] = EllipseAxes(*[_float_array(f"ellipse.{k}", v)
                                              for k, v in zip(AXES, ellipse)])
        validate_swarm(fields, jnp.result_type(float))
        axes = fields.pop("ellipse", None)
        return cls(**{k: jnp.asarray(v) for k, v in fields.items()},
                   ellipse=None if axes is None else EllipseAxes(*map(jnp.asarray, axes)))

    @classmethod
    def from_hello(cls, position, state, center, radius, speed, heading=None,
                   climb_rate=None, *, semi_minor=None, orientation=None) -> "Swarm":
        """Swarm from the report's Hello-message fields (see :func:`hello_fields`)."""
        return cls.create(**hello_fields(position, state, center, radius, speed, heading,
                                         climb_rate, semi_minor=semi_minor,
                                         orientation=orientation))


def hello_fields(position, state, center, radius, speed, heading=None,
                 climb_rate=None, *, semi_minor=None, orientation=None) -> dict:
    """Engine-form fields (NumPy, validated) from the report's Hello-message fields.

    Args:
      position: (N, 3) current GPS position, m.
      state: (N,) "cw" / "ccw" / "straight" or -1 / +1 / 0.
      center: (N, 2) turn centre, m (ignored for straight rows).
      radius: (N,) turn radius R > 0, m (ignored for straight rows).
      speed: (N,) horizontal speed, m/s.
      heading: (N,) rad CCW from +x; required for straight rows, ignored for
        arcs, whose heading is the tangent implied by position, centre and
        direction: psi = atan2(y - cy, x - cx) + dir * pi/2.
      climb_rate: (N,) m/s, default 0.
      semi_minor: (N,) m, or None: a turning row with 0 < semi_minor < radius flies
        the ellipse of semi-major axis ``radius`` and semi-minor axis ``semi_minor``
        about ``center`` at constant ground speed; NaN (an empty cell) or equal to
        ``radius``: the circle.
      orientation: (N,) rad CCW from +x, the ellipse's major axis (default 0; must be
        finite on an ellipse row, ignored elsewhere).

    Returns:
      dict of the :data:`FIELDS` as NumPy float arrays, curvature = dir / R, and
      ``ellipse`` (:class:`EllipseAxes`, NumPy) when some row is an ellipse: its
      heading is the ellipse's tangent at the position and its curvature the
      ellipse's there, dir a b / w^3 with w = sqrt(a^2 sin^2 E + b^2 cos^2 E).

    Raises:
      ValueError: unknown state, non-finite or negative numbers, a straight
        row without heading, an arc row whose position is not on its
        circle (|p - c| = R to 1e-6 relative) or an ellipse row whose position is not
        on its ellipse (within 1e-6 a), or semi_minor > radius, naming the UAV and the
        numbers.
    """
    position = _float_array("position", position)
    n = position.shape[0] if position.ndim == 2 else -1
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position: expected shape (N, 3), got {position.shape}")
    direction = np.array([parse_state(s, row=k)
                          for k, s in enumerate(_rows(state, n, "state"))], dtype=float)
    is_arc = direction != 0
    speed = _float_array("speed", speed, (n,))
    climb = np.zeros(n) if climb_rate is None else _float_array("climb_rate", climb_rate, (n,))
    center_a = np.zeros((n, 2)) if center is None else _float_array("center", center, (n, 2),
                                                                    finite=False)
    radius_a = np.zeros(n) if radius is None else _float_array("radius", radius, (n,),
                                                               finite=False)
    heading_a = (np.full(n, np.nan) if heading is None
                 else _float_array("heading", heading, (n,), finite=False))

    minor = (np.full(n, np.nan) if semi_minor is None
             else _float_array("semi_minor", semi_minor, (n,), finite=False))
    axis = (np.zeros(n) if orientation is None
            else _float_array("orientation", orientation, (n,), finite=False))
    curvature = np.zeros(n)
    psi = np.zeros(n)
    for k in range(n):
        if is_arc[k]:
            c, rad = center_a[k], float(radius_a[k])
            if not np.all(np.isfinite(c)):
                raise ValueError(f"center: UAV {k}: expected finite numbers, got "
                                 f"{[float(x) for x in c]}")
            if not (math.isfinite(rad) and rad > 0):
                raise ValueError(f"radius: UAV {k}: expected a finite radius > 0, got {rad}")
            off = position[k, :2] - c
            b = minor[k]
            if math.isnan(b) or b == rad:
                _on_circle(k, position[k, :2], c, rad)
                curvature[k] = direction[k] / rad
                psi[k] = np.arctan2(off[1], off[0]) + direction[k] * np.pi / 2
            elif not (math.isfinite(b) and 0 < b < rad):
                raise ValueError(f"semi_minor: UAV {k}: expected 0 < semi_minor <= radius "
                                 f"(the semi-major axis) = {rad!r} m, got {float(b)!r}")
            elif not math.isfinite(axis[k]):
                raise ValueError(f"orientation: UAV {k}: expected a finite angle, got "
                                 f"{float(axis[k])}")
        else:
            if not np.isfinite(heading_a[k]):
                raise ValueError(
                    f"heading: UAV {k} flies straight and needs a finite heading, "
                    f"got {float(heading_a[k])}")
            psi[k] = heading_a[k]
    on = is_arc & np.isfinite(minor) & (minor != radius_a)
    fields = dict(position=position, heading=psi, speed=speed, curvature=curvature,
                  climb_rate=climb)
    if on.any():
        fields["ellipse"] = _ellipse_rows(fields, on, direction, center_a, radius_a, minor,
                                          np.where(on, axis, 0.0))
    fields["heading"] = wrap_angle(fields["heading"])
    validate_swarm(fields)
    return fields


def _on_circle(k, xy, c, rad):
    dist = float(np.hypot(*(xy - c)))
    if abs(dist - rad) > ON_CIRCLE_RTOL * rad:
        raise ValueError(f"position: UAV {k} is not on its circle: |p - c| = {dist!r} m "
                         f"but radius = {rad!r} m (tolerance {ON_CIRCLE_RTOL:g} relative)")


def _ellipse_rows(fields, on, direction, center, a, b, psi) -> EllipseAxes:
    """Heading and curvature of the ellipse rows (in ``fields``, in place) from where their
    positions lie on the ellipses, and the :class:`EllipseAxes` (a = 0 elsewhere)."""
    rows = np.flatnonzero(on)
    a, b, psi, d = a[rows], b[rows], psi[rows], direction[rows]
    e0 = anomaly_on_ellipse(fields["position"][rows, :2], center[rows], a, b, psi, rows)
    local = np.arctan2(d * b * np.cos(e0), -d * a * np.sin(e0))   # the tangent at E0
    fields["heading"][rows] = psi + local
    fields["curvature"][rows] = d * curvature_at_heading(local, a, b)
    n = on.shape[0]
    axes = EllipseAxes(np.zeros(n), np.zeros(n), np.zeros(n))
    for field, value in zip(axes, (a, b, psi)):
        field[rows] = value
    return axes


def float_dtype(swarm: Swarm):
    """The floating dtype computations on ``swarm`` run in: the widest of its fields'
    dtypes, at least JAX's default float (float64 only when x64 is on)."""
    import jax
    import jax.numpy as jnp

    return jnp.result_type(*[jnp.asarray(f).dtype for f in jax.tree_util.tree_leaves(swarm)],
                           float)


def parse_state(value, row: int | None = None) -> int:
    """Direction sign of a movement state: "cw" -> -1, "ccw" -> +1, "straight" -> 0.

    Accepts the names in :data:`STATES` (any case) or the numbers -1, 0, 1 (not booleans).
    """
    where = "" if row is None else f"UAV {row}: "
    bad = ValueError(f"state: {where}unknown movement state {value!r}; expected "
                     "'cw', 'ccw', 'straight' or -1, 1, 0")
    if isinstance(value, (bool, np.bool_)):
        raise bad
    if isinstance(value, str):
        key = value.strip().lower()
        if key in STATES:
            return STATES[key]
        try:
            value = float(key)
        except ValueError:
            raise bad from None
    try:
        if value in (-1, 0, 1):
            return int(value)
    except (TypeError, ValueError):
        pass
    raise bad


#: Units of the fields, for the magnitude checks' messages.
UNITS = {"position": "m", "heading": "rad", "speed": "m/s", "curvature": "1/m",
         "climb_rate": "m/s", "semi_major": "m", "semi_minor": "m", "orientation": "rad"}


def validate_swarm(fields, dtype=np.float64) -> None:
    """Check shapes and values of engine-form fields; ValueError names the field and row.

    Every field finite and at most :func:`~llt_jax.limits.max_magnitude` of ``dtype``
    (the float type the swarm is computed in: 1e15 in float64, 1e6 in float32), speeds
    >= 0, ellipse axes 0 < b <= a with a non-zero curvature where a > 0.

    Accepts a :class:`Swarm` or a dict of NumPy-convertible fields (concrete values).
    """
    from .limits import check_magnitude

    get = fields._asdict() if isinstance(fields, Swarm) else fields
    position = _float_array("position", get["position"])
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position: expected shape (N, 3), got {position.shape}")
    n = position.shape[0]
    check_magnitude("position", position, dtype, hint="shift the origin")
    for name in FIELDS[1:]:
        check_magnitude(name, _float_array(name, get[name], (n,)), dtype, unit=UNITS[name])
    speed = np.asarray(get["speed"], dtype=float)
    bad = np.flatnonzero(speed < 0)
    if bad.size:
        raise ValueError(f"speed: UAV {bad[0]}: expected a speed >= 0, got {float(speed[bad[0]])}")
    if get.get("ellipse") is not None:
        _validate_axes(get["ellipse"], np.asarray(get["curvature"], dtype=float), n)
        for name, value in zip(AXES, get["ellipse"]):
            check_magnitude(f"ellipse.{name}", value, dtype, unit=UNITS[name])


def _check_axes_tuple(axes, name: str = "ellipse") -> None:
    if not isinstance(axes, tuple) or len(axes) != len(AXES):
        raise ValueError(f"{name}: expected llt_jax.EllipseAxes{AXES}, got "
                         f"{type(axes).__name__} of {len(axes) if isinstance(axes, tuple) else 1}")


def with_axes(swarm: Swarm) -> Swarm:
    """``swarm`` with :class:`EllipseAxes` (zeros: arcs and straights, of its speed's
    shape) when it has none, so that it can share one pytree with a swarm that has
    ellipses (stacked rows, joined plans)."""
    if swarm.ellipse is not None:
        return swarm
    import jax.numpy as jnp

    zero = jnp.zeros(jnp.shape(swarm.speed), jnp.asarray(swarm.speed).dtype)
    return swarm._replace(ellipse=EllipseAxes(zero, zero, zero))


def axes_problem(a, b, curvature):
    """The first broken rule of ellipse axes (any shape, float arrays): (index, field,
    expected, got) or None. Rules: a >= 0 (0: not an ellipse); where a > 0, 0 < b <= a
    and a non-zero curvature (its sign is the direction)."""
    on = a > 0
    checks = ((a < 0, "semi_major", "a semi-major axis >= 0 m (0: not an ellipse)", a),
              (on & ~(b > 0), "semi_minor", "a semi-minor axis > 0 m", b),
              (on & (b > a), "semi_minor", "semi_minor <= semi_major (swap the axes "
               "and turn the orientation by pi/2)", b),
              (on & (curvature == 0), "curvature", "a non-zero curvature on an ellipse (its "
               "sign is the direction: > 0 counter-clockwise)", curvature))
    for mask, name, want, got in checks:
        bad = np.argwhere(mask)
        if bad.size:
            idx = tuple(int(x) for x in bad[0])
            return idx, name, want, float(got[idx])
    return None


def _validate_axes(axes, curvature, n) -> None:
    _check_axes_tuple(axes)
    a, b, psi = (_float_array(f"ellipse.{k}", v, (n,)) for k, v in zip(AXES, axes))
    problem = axes_problem(a, b, curvature)
    if problem is not None:
        (row,), name, want, got = problem
        name = name if name == "curvature" else f"ellipse.{name}"
        raise ValueError(f"{name}: UAV {row}: expected {want}, got {got}")


def check_swarm(swarm, name: str = "swarm", *, ellipses: str | None = None) -> Swarm:
    """The engine's input check: a :class:`Swarm` of one float dtype, shapes right.

    Shapes are always checked (static, also under ``jit``); values (finite, magnitudes
    the dtype holds, speed >= 0, ellipse axes: :func:`validate_swarm`) only when
    concrete. Fields are cast to :func:`float_dtype` so that mixed float32 / float64
    inputs compute in one precision.

    Args:
      ellipses: None if the caller solves elliptical orbits; else the caller's name, and
        a swarm that carries :class:`EllipseAxes` is refused (rather than flown as
        circles).

    Raises:
      ValueError: naming ``name``, the field and the UAV.
    """
    import jax
    import jax.numpy as jnp

    if not isinstance(swarm, Swarm):
        raise ValueError(f"{name}: expected a llt_jax.Swarm, got {type(swarm).__name__}")
    fields = []
    for field, value in zip(FIELDS, swarm):
        try:
            a = jnp.asarray(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}.{field}: expected numbers, got {value!r}") from None
        if not (jnp.issubdtype(a.dtype, jnp.floating) or jnp.issubdtype(a.dtype, jnp.integer)):
            raise ValueError(f"{name}.{field}: expected real numbers, got dtype {a.dtype}")
        fields.append(a)
    pos = fields[0]
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"{name}.position: expected shape (N, 3), got {tuple(pos.shape)}")
    n = pos.shape[0]
    for field, a in zip(FIELDS[1:], fields[1:]):
        if a.shape != (n,):
            raise ValueError(f"{name}.{field}: expected shape ({n},) (one per UAV), got "
                             f"{tuple(a.shape)}")
    axes = swarm.ellipse
    if axes is not None:
        if ellipses is not None:
            raise ValueError(f"{name}.ellipse: {ellipses} supports arcs and straights only, "
                             "not elliptical orbits (their lifetimes: lifetime_matrix, "
                             "lifetime_links, lifetime_pairs)")
        _check_axes_tuple(axes, f"{name}.ellipse")
        axes = [jnp.asarray(a) for a in axes]
        for field, a in zip(AXES, axes):
            if a.shape != (n,):
                raise ValueError(f"{name}.ellipse.{field}: expected shape ({n},) (one per "
                                 f"UAV), got {tuple(a.shape)}")
    dtype = jnp.result_type(*[a.dtype for a in fields + (axes or [])], float)
    out = Swarm(*[a.astype(dtype) for a in fields],
                ellipse=None if axes is None else EllipseAxes(*[a.astype(dtype) for a in axes]))
    if not any(isinstance(a, jax.core.Tracer) for a in jax.tree_util.tree_leaves(out)):
        try:
            validate_swarm(jax.tree_util.tree_map(np.asarray, out), dtype)
        except ValueError as e:
            raise ValueError(f"{name}.{e}") from None
    return out


def _rows(values, n: int, name: str) -> Sequence:
    values = np.asarray(values, dtype=object).reshape(-1) if not isinstance(values, str) else None
    if values is None or values.shape[0] != n:
        got = "a string" if values is None else f"{values.shape[0]} rows"
        raise ValueError(f"{name}: expected {n} rows, got {got}")
    return list(values)


def _float_array(name: str, value, shape=None, finite: bool = True) -> np.ndarray:
    if isinstance(value, (bool, np.bool_)) or (
            isinstance(value, np.ndarray) and value.dtype == bool):
        raise ValueError(f"{name}: expected numbers, got booleans")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    if shape is not None and arr.shape != tuple(shape):
        raise ValueError(f"{name}: expected shape {tuple(shape)}, got {arr.shape}")
    if finite:
        check_finite(name, arr)
    return arr


def check_finite(name: str, arr: np.ndarray) -> None:
    """ValueError naming ``name`` and the first UAV (row) with a non-finite entry."""
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        row = int(bad[0][0])
        got = arr[row].tolist() if arr.ndim > 1 else float(arr[row])
        raise ValueError(f"{name}: UAV {row}: expected finite numbers, got {got}")
