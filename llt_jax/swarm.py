"""Swarm state: one row per UAV, every trajectory as constant-curvature motion.

A UAV moves with horizontal speed ``V`` along heading ``psi`` (rad, CCW from
+x) with signed curvature ``kappa`` (+1/R counter-clockwise, -1/R clockwise,
0 straight) and climbs at ``vz``. The report's three cases (arc/arc,
arc/straight, straight/straight) are all this one motion; see
:mod:`llt_jax.motion`.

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

from .numerics import wrap_angle

if TYPE_CHECKING:
    import jax

__all__ = ["Swarm", "STATES", "parse_state", "validate_swarm", "check_swarm", "hello_fields",
           "float_dtype", "check_finite", "FIELDS"]

#: Movement states of the report's Hello message and their direction sign.
STATES = {"cw": -1, "clockwise": -1, "ccw": 1, "counterclockwise": 1,
          "counter-clockwise": 1, "straight": 0}

#: Relative tolerance on |p - c| = R for an arc row.
ON_CIRCLE_RTOL = 1e-6

#: Field names in order.
FIELDS = ("position", "heading", "speed", "curvature", "climb_rate")


class Swarm(NamedTuple):
    """A pytree of per-UAV arrays (row k is UAV k).

    Attributes:
      position: (N, 3) metres.
      heading: (N,) radians, direction of horizontal motion, CCW from +x.
      speed: (N,) horizontal speed, m/s, >= 0.
      curvature: (N,) signed curvature 1/m: +1/R CCW, -1/R CW, 0 straight.
      climb_rate: (N,) vertical speed, m/s.
    """

    position: "jax.Array"
    heading: "jax.Array"
    speed: "jax.Array"
    curvature: "jax.Array"
    climb_rate: "jax.Array"

    @property
    def size(self) -> int:
        """Number of UAVs."""
        return self.position.shape[0]

    @classmethod
    def create(cls, position, heading, speed, curvature=None, climb_rate=None) -> "Swarm":
        """Validated swarm from engine-form fields (curvature, climb default 0).

        Raises:
          ValueError: naming the field (and UAV) for a wrong shape, a non-number, a
            non-finite value or a negative speed.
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
        validate_swarm(fields)
        return cls(**{k: jnp.asarray(v) for k, v in fields.items()})

    @classmethod
    def from_hello(cls, position, state, center, radius, speed, heading=None,
                   climb_rate=None) -> "Swarm":
        """Swarm from the report's Hello-message fields (see :func:`hello_fields`)."""
        return cls.create(**hello_fields(position, state, center, radius, speed, heading,
                                         climb_rate))


def hello_fields(position, state, center, radius, speed, heading=None,
                 climb_rate=None) -> dict:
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

    Returns:
      dict of the :data:`FIELDS` as NumPy float arrays, curvature = dir / R.

    Raises:
      ValueError: unknown state, non-finite or negative numbers, a straight
        row without heading, or an arc row whose position is not on its
        circle (|p - c| = R to 1e-6 relative), naming the UAV and both numbers.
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
            dist = float(np.hypot(off[0], off[1]))
            if abs(dist - rad) > ON_CIRCLE_RTOL * rad:
                raise ValueError(
                    f"position: UAV {k} is not on its circle: |p - c| = {dist!r} m "
                    f"but radius = {rad!r} m (tolerance {ON_CIRCLE_RTOL:g} relative)")
            curvature[k] = direction[k] / rad
            psi[k] = np.arctan2(off[1], off[0]) + direction[k] * np.pi / 2
        else:
            if not np.isfinite(heading_a[k]):
                raise ValueError(
                    f"heading: UAV {k} flies straight and needs a finite heading, "
                    f"got {float(heading_a[k])}")
            psi[k] = heading_a[k]
    fields = dict(position=position, heading=wrap_angle(psi), speed=speed,
                  curvature=curvature, climb_rate=climb)
    validate_swarm(fields)
    return fields


def float_dtype(swarm: Swarm):
    """The floating dtype computations on ``swarm`` run in: the widest of its fields'
    dtypes, at least JAX's default float (float64 only when x64 is on)."""
    import jax.numpy as jnp

    return jnp.result_type(*[jnp.asarray(f).dtype for f in swarm], float)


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


def validate_swarm(fields) -> None:
    """Check shapes and values of engine-form fields; ValueError names the field and row.

    Accepts a :class:`Swarm` or a dict of NumPy-convertible fields (concrete values).
    """
    get = fields._asdict() if isinstance(fields, Swarm) else fields
    position = _float_array("position", get["position"])
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position: expected shape (N, 3), got {position.shape}")
    n = position.shape[0]
    for name in FIELDS[1:]:
        _float_array(name, get[name], (n,))
    speed = np.asarray(get["speed"], dtype=float)
    bad = np.flatnonzero(speed < 0)
    if bad.size:
        raise ValueError(f"speed: UAV {bad[0]}: expected a speed >= 0, got {float(speed[bad[0]])}")


def check_swarm(swarm, name: str = "swarm") -> Swarm:
    """The engine's input check: a :class:`Swarm` of one float dtype, shapes right.

    Shapes are always checked (static, also under ``jit``); values (finite, speed >= 0)
    only when concrete. Fields are cast to :func:`float_dtype` so that mixed float32 /
    float64 inputs compute in one precision.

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
    dtype = jnp.result_type(*[a.dtype for a in fields], float)
    out = Swarm(*[a.astype(dtype) for a in fields])
    if not any(isinstance(a, jax.core.Tracer) for a in out):
        try:
            validate_swarm(Swarm(*[np.asarray(a) for a in out]))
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
