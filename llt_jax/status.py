"""Solver status: every solved pair reports whether its answer can be trusted.

In the style of optimistix's ``RESULTS``: a solve returns, next to its values, a small
integer status per pair. :data:`Status.OK` covers every successful outcome (a certified
crossing, +inf for no crossing within the horizon, 0 for a pair not linked now); the
other codes are failures, and a failed pair's lifetime is always NaN, never a number
that looks like an answer. Eager calls turn failures into a :class:`SolveError` (or a
warning, when the caller asked for best effort) naming the count and the knob; under
``jax.jit`` nothing can be raised, so the status array comes back to the caller.
"""

from __future__ import annotations

import enum
import warnings

import numpy as np

__all__ = ["Status", "SolveError", "status_counts", "check_status", "concrete", "ON_FAILURE"]

#: Accepted values of the ``on_failure`` option.
ON_FAILURE = ("raise", "warn", "ignore")


class Status(enum.IntEnum):
    """Per-pair outcome of a lifetime solve (int8 in arrays)."""

    OK = 0          # certified: a crossing, +inf (no break within the horizon) or 0
    MAX_STEPS = 1   # the pair used ``max_steps`` distance evaluations without finishing
    OVERFLOW = 2    # a static buffer (``capacity``) was too small to hold the pair
    BAD_INPUT = 3   # non-finite or out-of-range input reached the kernel (under ``jit``)


_ADVICE = {
    Status.MAX_STEPS: "hit the step limit max_steps={max_steps}; raise max_steps",
    Status.OVERFLOW: "did not fit the buffer capacity={capacity}; raise capacity (or leave "
                     "it None so that it is sized by counting)",
    Status.BAD_INPUT: "had non-finite or out-of-range inputs (positions, speeds, ranges, "
                      "horizon, tol); check them",
}


class SolveError(RuntimeError):
    """Some pairs could not be solved; their lifetimes are NaN. ``counts[k]`` is the
    number of pairs with :class:`Status` ``k``."""

    def __init__(self, message: str, counts):
        super().__init__(message)
        self.counts = counts


def status_counts(status):
    """(len(Status),) int32 counts of each status code (traceable)."""
    import jax.numpy as jnp

    return jnp.bincount(jnp.asarray(status, jnp.int32).reshape(-1), length=len(Status))


def concrete(x):
    """``x`` as a NumPy array when its value is known now (eager, also under
    ``grad``/``jvp``), else None (under ``jit``/``vmap``)."""
    import jax

    if isinstance(x, jax.core.Tracer):
        value = x.to_concrete_value()
        return None if value is None else np.asarray(value)
    return np.asarray(x)


def check_status(counts, on_failure: str, what: str, **knobs) -> None:
    """Raise (or warn) when any pair failed, naming counts and knobs; no-op under ``jit``.

    Args:
      counts: from :func:`status_counts` (concrete or traced).
      on_failure: "raise", "warn" or "ignore".
      what: the function's name, for the message.
      knobs: values named in the advice (``max_steps``, ``capacity``).
    """
    if on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure: expected one of {ON_FAILURE}, got {on_failure!r}")
    if on_failure == "ignore":
        return
    c = concrete(counts)
    if c is None or not c[1:].any():
        return
    parts = [f"{int(c[s])} pair(s) " + _ADVICE[Status(s)].format(**{k: knobs.get(k)
                                                                    for k in ("max_steps",
                                                                              "capacity")})
             for s in range(1, len(Status)) if c[s]]
    msg = (f"{what}: " + "; ".join(parts) + ". Their lifetimes are NaN"
           + ("" if on_failure == "raise" else " (on_failure='warn')") + ".")
    if on_failure == "raise":
        raise SolveError(msg + " Pass on_failure='warn' to get the other lifetimes anyway.", c)
    warnings.warn(msg, RuntimeWarning, stacklevel=3)
