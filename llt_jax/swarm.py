"""Swarm state: one row per UAV, every trajectory as constant-curvature motion.

A UAV moves with horizontal speed ``V`` along heading ``psi`` (rad, CCW from
+x) with signed curvature ``kappa`` (+1/R counter-clockwise, -1/R clockwise,
0 straight) and climbs at ``vz``. The report's three cases (arc/arc,
arc/straight, straight/straight) are all this one motion; see
:mod:`llt_jax.motion`.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax.numpy as jnp
import numpy as np

__all__ = ["Swarm", "STATES", "parse_state", "validate_swarm", "float_dtype"]

#: Movement states of the report's Hello message and their direction sign.
STATES = {"cw": -1, "clockwise": -1, "ccw": 1, "counterclockwise": 1,
          "counter-clockwise": 1, "straight": 0}

#: Relative tolerance on |p - c| = R for an arc row.
ON_CIRCLE_RTOL = 1e-6


class Swarm(NamedTuple):
    """A pytree of per-UAV arrays (row k is UAV k).

    Attributes:
      position: (N, 3) metres.
      heading: (N,) radians, direction of horizontal motion, CCW from +x.
      speed: (N,) horizontal speed, m/s, >= 0.
      curvature: (N,) signed curvature 1/m: +1/R CCW, -1/R CW, 0 straight.
      climb_rate: (N,) vertical speed, m/s.
    """

    position: jnp.ndarray
    heading: jnp.ndarray
    speed: jnp.ndarray
    curvature: jnp.ndarray
    climb_rate: jnp.ndarray

    @property
    def size(self) -> int:
        """Number of UAVs."""
        return self.position.shape[0]

    @classmethod
    def create(cls, position, heading, speed, curvature=None, climb_rate=None) -> "Swarm":
        """Validated swarm from engine-form fields (curvature, climb default 0)."""
        position = np.asarray(position, dtype=float)
        n = position.shape[0] if position.ndim == 2 else -1
        zeros = np.zeros(max(n, 0))
        fields = dict(position=position, heading=np.asarray(heading, float),
                      speed=np.asarray(speed, float),
                      curvature=zeros if curvature is None else np.asarray(curvature, float),
                      climb_rate=zeros if climb_rate is None else np.asarray(climb_rate, float))
        validate_swarm(fields)
        return cls(**{k: jnp.asarray(v) for k, v in fields.items()})

    @classmethod
    def from_hello(cls, position, state, center, radius, speed, heading=None,
                   climb_rate=None) -> "Swarm":
        """Swarm from the report's Hello-message fields.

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
          The swarm with curvature = dir / R.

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
        center_a = np.zeros((n, 2)) if center is None else np.asarray(center, dtype=float)
        radius_a = np.zeros(n) if radius is None else np.asarray(radius, dtype=float)
        heading_a = np.full(n, np.nan) if heading is None else np.asarray(heading, dtype=float)
        _check_shape("center", center_a, (n, 2))
        _check_shape("radius", radius_a, (n,))
        _check_shape("heading", heading_a, (n,))

        curvature = np.zeros(n)
        psi = np.zeros(n)
        for k in range(n):
            if is_arc[k]:
                c, rad = center_a[k], radius_a[k]
                if not np.all(np.isfinite(c)):
                    raise ValueError(f"center: UAV {k}: expected finite numbers, got {c.tolist()}")
                if not (np.isfinite(rad) and rad > 0):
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
                        f"got {heading_a[k]}")
                psi[k] = heading_a[k]
        return cls.create(position, np.angle(np.exp(1j * psi)), speed, curvature, climb)


def float_dtype(swarm: Swarm):
    """The floating dtype computations on ``swarm`` run in (its positions', at least float)."""
    return jnp.result_type(jnp.asarray(swarm.position).dtype, float)


def parse_state(value, row: int | None = None) -> int:
    """Direction sign of a movement state: "cw" -> -1, "ccw" -> +1, "straight" -> 0.

    Accepts the names in :data:`STATES` (any case) or the numbers -1, 0, 1.
    """
    where = "" if row is None else f"UAV {row}: "
    if isinstance(value, str):
        key = value.strip().lower()
        if key in STATES:
            return STATES[key]
        try:
            value = float(key)
        except ValueError:
            raise ValueError(f"state: {where}unknown movement state {value!r}; expected "
                             "'cw', 'ccw', 'straight' or -1, 1, 0") from None
    if value in (-1, 0, 1):
        return int(value)
    raise ValueError(f"state: {where}unknown movement state {value!r}; expected "
                     "'cw', 'ccw', 'straight' or -1, 1, 0")


def validate_swarm(fields) -> None:
    """Check shapes and values of engine-form fields; ValueError names the field and row."""
    get = fields._asdict() if isinstance(fields, Swarm) else fields
    position = np.asarray(get["position"], dtype=float)
    if position.ndim != 2 or position.shape[1] != 3:
        raise ValueError(f"position: expected shape (N, 3), got {position.shape}")
    n = position.shape[0]
    _check_finite("position", position)
    for name in ("heading", "speed", "curvature", "climb_rate"):
        arr = np.asarray(get[name], dtype=float)
        _check_shape(name, arr, (n,))
        _check_finite(name, arr)
    speed = np.asarray(get["speed"], dtype=float)
    bad = np.flatnonzero(speed < 0)
    if bad.size:
        raise ValueError(f"speed: UAV {bad[0]}: expected a speed >= 0, got {speed[bad[0]]}")


def _rows(values, n: int, name: str) -> Sequence:
    values = np.asarray(values, dtype=object).reshape(-1) if not isinstance(values, str) else None
    if values is None or values.shape[0] != n:
        got = "a string" if values is None else f"{values.shape[0]} rows"
        raise ValueError(f"{name}: expected {n} rows, got {got}")
    return list(values)


def _float_array(name: str, value, shape=None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    if shape is not None:
        _check_shape(name, arr, shape)
    _check_finite(name, arr)
    return arr


def _check_shape(name: str, arr: np.ndarray, shape) -> None:
    if arr.shape != tuple(shape):
        raise ValueError(f"{name}: expected shape {tuple(shape)}, got {arr.shape}")


def _check_finite(name: str, arr: np.ndarray) -> None:
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        row = int(bad[0][0])
        raise ValueError(f"{name}: UAV {row}: expected finite numbers, got "
                         f"{np.asarray(arr)[row].tolist()}")
