"""Plans and link timelines in ns-3, in 3-D (the ``ns3`` extra: ``pip install "llt_jax[ns3]"``).

:func:`install_plan` puts a :class:`~llt_jax.Plan` (or a trace read with
:func:`llt_jax.read_trace_file`) onto ns-3 nodes: one ``ns3::WaypointMobilityModel`` per
UAV, node k of the container = plan row k. :func:`schedule_link_events` puts the plan's
link timeline (:func:`llt_jax.link_intervals`) into ns-3's event queue as link-up and
link-down events that call a Python function (to log, to drive a channel model, to
compare with what a routing protocol sees).

**What is exact.** ``WaypointMobilityModel`` moves a node in a straight line at constant
velocity between waypoints (3-D, climb included). A straight segment of the plan gets a
waypoint at each end, so ns-3's positions are the plan's (to float rounding and the
time rounding below). An arc is cut into equal pieces in time whose chords stay within
``max_chord_error`` (m, default :data:`llt_jax.plans.DEFAULT_CHORD_ERROR` = 0.1) of it:
the piece's sagitta R (1 - cos(dphi / 2)) <= max_chord_error, by
:func:`llt_jax.plans.plan_waypoints`, the routine the trace writers use. So, at every
time of the plan's window, ns-3's position of every node is within ``max_chord_error``
of :func:`llt_jax.plan_positions`; a pair's distance within twice that, so a link up or
down instant moves by at most 2 max_chord_error / |range rate| seen from ns-3.

**Time.** ns-3 time = plan time + ``time_offset`` (default 0), in integer nanoseconds
(ns-3's default resolution): waypoint and event times are rounded to the nearest ns
(a position error of at most |v| * 0.5 ns, 2e-8 m at 40 m/s). ns-3 needs waypoints in
strictly increasing time, so a jump of the plan (two waypoints at one instant, e.g. an
ns-2 ``set X_``) is made over 1 ns. Before its first waypoint a node holds the first
position; after the plan's end it holds the last (the plan itself would extrapolate).

**Hooks.** ns-3's Python bindings (cppyy) turn a Python callable into a
``std::function``; a small C++ helper compiled once with ``ns.cppyy.cppdef`` schedules
one ``Simulator::Schedule`` lambda per event that calls back into Python with the
event's index. Events at one nanosecond run in insertion order, which is the order of
:func:`link_events`: by time, downs before ups, then by pair. An exception raised in a
hook ends ``Simulator.Run()`` with that exception (cppyy re-raises it).

ns-3 is imported inside the functions, so ``import llt_jax`` works without it.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from .plans import DEFAULT_CHORD_ERROR, Plan, plan_waypoints

__all__ = ["Ns3Plan", "LinkEvent", "LinkEvents", "import_ns", "ns3_waypoints", "install_plan",
           "link_events", "schedule_link_events", "TICKS_PER_SECOND"]

#: ns-3 time ticks per second at its default resolution (nanoseconds).
TICKS_PER_SECOND = 1_000_000_000

_INSTALL = 'pip install "llt_jax[ns3]"'

# C++ the Python side calls: whole arrays per call (one cppyy crossing per node, not per
# waypoint), and events that call one Python function with their index.
_HELPERS = r"""
#include <cstdint>
#include <functional>
namespace llt_jax_ns3 {
void add_waypoints(ns3::Ptr<ns3::WaypointMobilityModel> model, const int64_t* ticks,
                   const double* xyz, size_t n) {
    for (size_t k = 0; k < n; ++k)
        model->AddWaypoint(ns3::Waypoint(ns3::NanoSeconds(ticks[k]),
                                         ns3::Vector(xyz[3 * k], xyz[3 * k + 1],
                                                     xyz[3 * k + 2])));
}
void schedule_indexed(const int64_t* ticks, size_t n, std::function<void(int64_t)> call) {
    const ns3::Time now = ns3::Simulator::Now();
    for (size_t k = 0; k < n; ++k) {
        const int64_t index = static_cast<int64_t>(k);
        ns3::Simulator::Schedule(ns3::NanoSeconds(ticks[k]) - now,
                                 [call, index]() { call(index); });
    }
}
}
"""
_compiled = []     # the helpers' namespace, once compiled
_dispatchers = []  # Python callables ns-3 holds through std::function: kept alive here


def import_ns():
    """ns-3's Python bindings (``from ns import ns``), with the C++ helpers of this module.

    Raises:
      ImportError: ns-3 is not installed, saying how to install it.
    """
    try:
        from ns import ns
    except ImportError as e:
        raise ImportError(f"llt_jax.ns3 needs ns-3's Python bindings (the ns3 package, "
                          f"ns-3 3.44 through cppyy): {_INSTALL}") from e
    if not _compiled:
        if not hasattr(ns.cppyy.gbl, "llt_jax_ns3"):    # not defined by an earlier import
            ns.cppyy.cppdef(_HELPERS)
        _compiled.append(ns.cppyy.gbl.llt_jax_ns3)
    return ns


def _ticks(t, time_offset: float, what: str) -> np.ndarray:
    """Plan times (s) as ns-3 ticks (ns) after ``time_offset``; ValueError before 0."""
    ticks = np.rint((np.asarray(t, dtype=np.float64) + time_offset) * TICKS_PER_SECOND)
    if ticks.size and ticks.min() < 0:
        k = int(np.argmin(ticks))
        raise ValueError(f"{what}: t = {np.ravel(t)[k]} s + time_offset {time_offset} s is "
                         "before ns-3's time 0; pass a larger time_offset")
    return ticks.astype(np.int64)


def _offset(time_offset) -> float:
    try:
        x = float(time_offset)
    except (TypeError, ValueError):
        raise ValueError(f"time_offset: expected a time in s, got {time_offset!r}") from None
    if not np.isfinite(x):
        raise ValueError(f"time_offset: expected a finite time in s, got {time_offset!r}")
    return x


def ns3_waypoints(plan: Plan, *, max_chord_error: float = DEFAULT_CHORD_ERROR,
                  time_offset: float = 0.0):
    """The waypoints :func:`install_plan` gives ns-3 (NumPy; no ns-3 needed).

    Args:
      plan: the plan.
      max_chord_error: m, > 0: the bound on the distance between the plan and the
        linear interpolation of the waypoints (:func:`llt_jax.plans.plan_waypoints`).
      time_offset: s, added to every plan time (ns-3 time starts at 0).

    Returns:
      (ticks, positions): N int64 arrays (K_i,) of ns-3 times in ns, strictly
      increasing (a jump is made over 1 ns), and N float64 arrays (K_i, 3), m.

    Raises:
      ValueError: a bad bound or offset, or a waypoint before ns-3's time 0.
    """
    off = _offset(time_offset)
    times, points = plan_waypoints(plan, max_chord_error=max_chord_error)
    ticks = []
    for i, t in enumerate(times):
        k = _ticks(t, off, f"plan: UAV {i}")
        # strictly increasing: a repeated tick (a jump) moves one ns later, and so on
        step = np.arange(k.shape[0], dtype=np.int64)
        ticks.append(np.maximum.accumulate(k - step) + step)
    return ticks, points


class Ns3Plan(NamedTuple):
    """A plan installed on ns-3 nodes (:func:`install_plan`).

    Attributes:
      nodes: the ``ns.NodeContainer``; ``nodes.Get(k)`` flies plan row k.
      ids: (N,) the plan's id of each row (the trace's node ids, else 0..N-1).
      node_ids: (N,) int64, ``Node::GetId()`` of row k (ns-3's ``NodeList`` index; equal
        to k when the nodes were the first ones created).
      node_of: dict, plan id -> ``Node::GetId()``.
      row_of: dict, plan id -> plan row (= index in ``nodes``).
      waypoints: (N,) int64 waypoints given to each node.
      max_chord_error: m, the bound on the distance to the plan.
      time_offset: s, ns-3 time = plan time + time_offset.
      t_start, t_end: s, the plan's window in plan time.
    """

    nodes: object
    ids: tuple
    node_ids: np.ndarray
    node_of: dict
    row_of: dict
    waypoints: np.ndarray
    max_chord_error: float
    time_offset: float
    t_start: float
    t_end: float


def _plan_and_ids(plan, ids):
    inner = getattr(plan, "plan", None)      # a TraceFile: its plan and node ids
    if isinstance(inner, Plan):
        ids = plan.ids if ids is None else ids
        plan = inner
    if not isinstance(plan, Plan):
        raise ValueError(f"plan: expected a llt_jax.Plan or a TraceFile, got "
                         f"{type(plan).__name__}")
    n = int(np.shape(plan.start)[0])
    ids = tuple(range(n)) if ids is None else tuple(ids)
    if len(ids) != n:
        raise ValueError(f"ids: expected {n} ids (one per plan row), got {len(ids)}")
    if len(set(ids)) != n:
        seen = set()
        dup = next(x for x in ids if x in seen or seen.add(x))
        raise ValueError(f"ids: expected distinct ids, {dup!r} appears more than once")
    return plan, ids


def install_plan(plan, nodes=None, *, ids=None, max_chord_error: float = DEFAULT_CHORD_ERROR,
                 time_offset: float = 0.0) -> Ns3Plan:
    """Fly a plan on ns-3 nodes: one ``WaypointMobilityModel`` per UAV (module doc).

    Call it before ``Simulator.Run()`` (or while stopped at a time no later than the
    plan's first waypoint).

    Args:
      plan: a :class:`~llt_jax.Plan`, or a :class:`~llt_jax.TraceFile` (its ids are used).
      nodes: an ``ns.NodeContainer`` of N nodes without a mobility model; default: N
        new nodes.
      ids: the plan's id of each row (default: the TraceFile's ids, else 0..N-1).
      max_chord_error: m, > 0; arcs are within this of the plan.
      time_offset: s; ns-3 time = plan time + time_offset (every waypoint must fall at
        ns-3 time >= now).

    Returns:
      :class:`Ns3Plan` (the nodes and the id maps).

    Raises:
      ImportError: ns-3 is not installed.
      ValueError: a bad plan, ids, bound or offset; a container of the wrong size; a
        node that already has a mobility model; waypoints before ns-3's current time.
    """
    plan, ids = _plan_and_ids(plan, ids)
    ns = import_ns()
    n = len(ids)
    ticks, points = ns3_waypoints(plan, max_chord_error=max_chord_error,
                                  time_offset=time_offset)
    now = int(ns.Simulator.Now().GetNanoSeconds())
    first = int(min(t[0] for t in ticks))
    if first < now:
        raise ValueError(f"time_offset: the plan's first waypoint would be at ns-3 time "
                         f"{first / TICKS_PER_SECOND} s, before now ({now / TICKS_PER_SECOND} "
                         "s); install plans before Simulator.Run() or shift them later")
    if nodes is None:
        nodes = ns.NodeContainer()
        nodes.Create(n)
    elif int(nodes.GetN()) != n:
        raise ValueError(f"nodes: expected a NodeContainer of {n} nodes (one per plan row), "
                         f"got {int(nodes.GetN())}")
    for k in range(n):
        if nodes.Get(k).GetObject[ns.MobilityModel]():
            raise ValueError(f"nodes: node {k} (id {ids[k]!r}) already has a mobility model")
    helpers = _compiled[0]
    for k in range(n):
        model = ns.CreateObject[ns.WaypointMobilityModel]()
        nodes.Get(k).AggregateObject(model)
        xyz = np.ascontiguousarray(points[k], dtype=np.float64).ravel()
        helpers.add_waypoints(model, np.ascontiguousarray(ticks[k]), xyz, ticks[k].shape[0])
    node_ids = np.array([int(nodes.Get(k).GetId()) for k in range(n)], np.int64)
    start = np.asarray(plan.start, dtype=np.float64)
    return Ns3Plan(nodes, ids, node_ids, dict(zip(ids, node_ids.tolist())),
                   {x: k for k, x in enumerate(ids)},
                   np.array([t.shape[0] for t in ticks], np.int64), float(max_chord_error),
                   _offset(time_offset), float(np.min(start[:, 0])), float(plan.end))


# --------------------------------------------------------------------------- link events

class LinkEvent(NamedTuple):
    """One link event, as a hook receives it.

    Attributes:
      time: s, plan time of the event.
      up: True for link-up (the pair comes within range), False for link-down.
      i, j: plan rows (i < j); ``Ns3Plan.ids`` gives their ids, ``nodes.Get(i)`` the node.
      censored: the window's edge, not a change: an up at t_start (already up there) or
        a down at t_end (still up there).
    """

    time: float
    up: bool
    i: int
    j: int
    censored: bool


class LinkEvents(NamedTuple):
    """Link events of a :class:`~llt_jax.LinkIntervals`, in the order ns-3 runs them: by
    time, downs before ups at one time, then by pair (i, j). Fields as :class:`LinkEvent`,
    as (E,) arrays."""

    time: np.ndarray
    up: np.ndarray
    i: np.ndarray
    j: np.ndarray
    censored: np.ndarray

    def event(self, k: int) -> LinkEvent:
        """Event k as a :class:`LinkEvent` (Python scalars)."""
        return LinkEvent(float(self.time[k]), bool(self.up[k]), int(self.i[k]),
                         int(self.j[k]), bool(self.censored[k]))


def link_events(intervals, *, censored: bool = True) -> LinkEvents:
    """Every link-up and link-down of a link timeline, in time order (no ns-3 needed).

    Args:
      intervals: :class:`~llt_jax.LinkIntervals` (:func:`llt_jax.link_intervals`).
      censored: keep the window's edges (an up at t_start for a link already up, a down
        at t_end for one still up), flagged ``censored``; False drops them.

    Returns:
      :class:`LinkEvents`, 2 events per interval (fewer without ``censored``).
    """
    for name in ("i", "j", "up", "down", "up_censored", "down_censored"):
        if not hasattr(intervals, name):
            raise ValueError(f"intervals: expected a llt_jax.LinkIntervals, got "
                             f"{type(intervals).__name__} (no field {name!r})")
    i = np.asarray(intervals.i, np.int64)
    j = np.asarray(intervals.j, np.int64)
    time = np.concatenate([np.asarray(intervals.up, np.float64),
                           np.asarray(intervals.down, np.float64)])
    up = np.repeat([True, False], i.shape[0])
    cens = np.concatenate([np.asarray(intervals.up_censored, bool),
                           np.asarray(intervals.down_censored, bool)])
    ii, jj = np.concatenate([i, i]), np.concatenate([j, j])
    keep = np.ones(time.shape[0], bool) if censored else ~cens
    order = np.lexsort((jj[keep], ii[keep], up[keep], time[keep]))
    return LinkEvents(*(a[keep][order] for a in (time, up, ii, jj, cens)))


def schedule_link_events(intervals, hook: Callable[[LinkEvent], None], *,
                         time_offset: float = 0.0, censored: bool = True) -> LinkEvents:
    """Schedule a plan's link-ups and link-downs in ns-3, each calling ``hook(event)``.

    Each event runs at ns-3 time event.time + ``time_offset`` (rounded to the ns), in the
    order of :func:`link_events`. Call it before ``Simulator.Run()`` (or while stopped).

    Args:
      intervals: :class:`~llt_jax.LinkIntervals` of the installed plan (same range as the
        channel model when it is to agree with it).
      hook: called as ``hook(LinkEvent)`` at each event; an exception it raises ends
        ``Simulator.Run()`` with that exception.
      time_offset: s, the same as given to :func:`install_plan`.
      censored: also the window's edges (:func:`link_events`).

    Returns:
      The :class:`LinkEvents` scheduled (event k ran k-th).

    Raises:
      ImportError: ns-3 is not installed.
      ValueError: bad intervals or offset, a hook that is not callable, or an event
        before ns-3's current time.
    """
    if not callable(hook):
        raise ValueError(f"hook: expected a callable taking a LinkEvent, got "
                         f"{type(hook).__name__}")
    events = link_events(intervals, censored=censored)
    ticks = _ticks(events.time, _offset(time_offset), "intervals")
    ns = import_ns()
    now = int(ns.Simulator.Now().GetNanoSeconds())
    if ticks.size and int(ticks[0]) < now:
        raise ValueError(f"intervals: the first event would be at ns-3 time "
                         f"{ticks[0] / TICKS_PER_SECOND} s, before now "
                         f"({now / TICKS_PER_SECOND} s); schedule before Simulator.Run()")
    if ticks.size:
        def dispatch(k):
            hook(events.event(int(k)))
        _dispatchers.append(dispatch)
        _compiled[0].schedule_indexed(np.ascontiguousarray(ticks), ticks.shape[0], dispatch)
    return events
