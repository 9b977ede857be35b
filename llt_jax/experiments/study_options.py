"""The route study's options and their checks, without JAX (the command line checks its
arguments with these before it imports JAX)."""

from __future__ import annotations

import math

import numpy as np

from ..keys import as_key

__all__ = ["POLICIES", "KNOWN_POLICIES", "REROUTE", "check_policies",
           "check_reroute", "check_flows", "check_flow_count", "check_ticks", "MAX_TICKS",
           "MAX_FLOWS"]

#: The routing policies :func:`llt_jax.route_study` runs by default.
POLICIES = ("llt", "let", "hops", "oracle")
#: Every policy it knows: also "oracle_instant", perfect knowledge reconnecting at any
#: instant (what the Hello delay costs; not a bound).
KNOWN_POLICIES = POLICIES + ("oracle_instant",)
#: Most Hello ticks in a study window (each tick holds its known links in memory).
MAX_TICKS = 1_000_000
#: Most flows in one study (each flow and policy is simulated on the host).
MAX_FLOWS = 100_000
#: Re-routing rules.
REROUTE = ("on_break", "on_change")


def check_policies(policies) -> tuple:
    """The policies as a tuple of distinct known names; ValueError naming ``policies``."""
    if isinstance(policies, str):
        policies = (policies,)
    try:
        out = tuple(policies)
    except TypeError:
        raise ValueError(f"policies: expected a sequence of {KNOWN_POLICIES}, got "
                         f"{policies!r}") from None
    if not out:
        raise ValueError(f"policies: expected at least one of {KNOWN_POLICIES}")
    for p in out:
        if p not in KNOWN_POLICIES:
            raise ValueError(f"policies: unknown policy {p!r}; expected some of "
                             f"{KNOWN_POLICIES}")
    if len(set(out)) != len(out):
        raise ValueError(f"policies: each policy at most once, got {out}")
    return out


def check_flow_count(f: int) -> int:
    """A flow count within :data:`MAX_FLOWS`; ValueError naming ``flows``."""
    if f > MAX_FLOWS:
        raise ValueError(f"flows: {f} flows exceed the limit of {MAX_FLOWS} per study "
                         "(run several studies)")
    return f


def check_flows(flows, n: int, key) -> np.ndarray:
    """(F, 2) int64 flows; an int F draws F distinct (source, destination) pairs from
    ``key`` (JAX imported then only). ValueError naming ``flows`` or ``key``."""
    if isinstance(flows, (int, np.integer)) and not isinstance(flows, (bool, np.bool_)):
        f = int(flows)
        if f < 1:
            raise ValueError(f"flows: expected a count >= 1, got {f}")
        check_flow_count(f)
        if n < 2 or f > n * (n - 1):
            raise ValueError(f"flows: {f} distinct (source, destination) pairs need "
                             f"{f} <= N (N - 1) = {n * (n - 1)}")
        if key is None:
            raise ValueError("key: needed to draw random flows (flows is a count); pass a "
                             "jax.random key or an int seed")
        import jax

        idx = np.asarray(jax.random.choice(as_key(key), n * (n - 1), (f,), replace=False))
        src = idx // (n - 1)
        dst = idx % (n - 1)
        return np.stack([src, dst + (dst >= src)], -1).astype(np.int64)
    a = np.asarray(flows)
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] == 0 or not (
            np.issubdtype(a.dtype, np.integer) and not np.issubdtype(a.dtype, np.bool_)):
        raise ValueError(f"flows: expected a count or a non-empty (F, 2) integer array of "
                         f"(source, destination) UAV rows, got shape {a.shape} dtype "
                         f"{a.dtype}")
    check_flow_count(a.shape[0])
    bad = np.flatnonzero((a < 0).any(1) | (a >= n).any(1))
    if bad.size:
        raise ValueError(f"flows: flow {bad[0]} = {a[bad[0]].tolist()}: UAV rows must lie "
                         f"in [0, {n})")
    same = np.flatnonzero(a[:, 0] == a[:, 1])
    if same.size:
        raise ValueError(f"flows: flow {same[0]} goes from UAV {a[same[0], 0]} to itself")
    return a.astype(np.int64)


def check_reroute(reroute) -> str:
    """A known re-routing rule; ValueError naming ``reroute``."""
    if reroute not in REROUTE:
        raise ValueError(f"reroute: expected one of {REROUTE}, got {reroute!r}")
    return reroute


def check_ticks(hello_interval: float, duration: float) -> int:
    """The number of Hello ticks in a window of ``duration`` s; ValueError naming
    ``hello_interval`` when there would be more than :data:`MAX_TICKS` (a Hello interval
    far below the trace's resolution would hold every tick's links in memory)."""
    ticks = math.ceil(duration / hello_interval) if duration > 0 else 1
    if ticks > MAX_TICKS:
        raise ValueError(f"hello_interval: {hello_interval:g} s gives {ticks:.3g} Hello ticks "
                         f"in the {duration:g} s window, over the limit of {MAX_TICKS}; "
                         f"expected at least {duration / MAX_TICKS:.3g} s")
    return ticks
