"""Link intervals as an ION contact plan (``ionadmin`` commands) for delay-tolerant routing.

Every link interval [up, down] of a pair (i, j) becomes four lines, both directions::

    a contact +START +STOP FROM TO RATE
    a contact +START +STOP TO FROM RATE
    a range +START +STOP FROM TO OWLT
    a range +START +STOP TO FROM OWLT

* **Times** are ION relative times (``+ss``, whole seconds after ionadmin's reference
  time): START = ceil(up - epoch), STOP = floor(down - epoch), rounded inward so that
  the plan never announces a contact while the link is down; an interval that rounds
  to less than one second is left out (and counted). ``epoch`` (s, trace time) defaults
  to the window start, so ``+0`` is the window start; set ionadmin's reference time
  (its ``@`` command) to the wall-clock time of that epoch.
* **RATE** is the transmission rate in bytes/s (a positive whole number; ION takes
  integers), the same for every contact.
* **OWLT** (one-way light time, whole seconds as ION takes it) is a constant you give,
  or by default ceil(r_max / c) from the transmission range, the largest light time any
  link within range can have: 1 s for any range up to 299,792 km (c = 299,792,458 m/s).
* **Nodes.** ION node numbers are positive integers; UAV row k is node
  ``first_node + k`` (default 1 + k), and the header lists every node's number and the
  trace's id (``# node NUMBER ID``). :func:`node_map_csv` gives the same map as CSV.

The lines are sorted by START, then FROM, TO. Lines starting with ``#`` are comments
for ionadmin. Files are written atomically (:mod:`llt_jax.io.atomic`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .atomic import atomic_write

__all__ = ["ContactPlan", "ion_contact_plan", "write_ion_contact_plan", "node_map_csv",
           "LIGHT_SPEED"]

#: m/s, the speed of light in vacuum.
LIGHT_SPEED = 299_792_458.0


class ContactPlan(NamedTuple):
    """An ION contact plan as text.

    Attributes:
      text: the ionadmin commands (header comments, then the ``a contact`` / ``a range``
        lines).
      contacts: link intervals written (each as two contacts and two ranges).
      dropped: link intervals left out because they round to less than 1 s.
      owlt: s, the one-way light time written.
      nodes: ION node number of each UAV row.
    """

    text: str
    contacts: int
    dropped: int
    owlt: int
    nodes: np.ndarray


def _whole(name: str, value, minimum: int) -> int:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {value!r}") \
            from None
    if isinstance(value, (bool, np.bool_)) or not math.isfinite(x) or x != int(x) \
            or x < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {value!r}")
    return int(x)


def _owlt(owlt, comm_range) -> int:
    if owlt is not None:
        return _whole("owlt", owlt, 0)
    if comm_range is None:
        raise ValueError("owlt: give a one-way light time in s, or comm_range (m) to "
                         "derive it from the range")
    r = np.asarray(comm_range, float)
    if r.size == 0 or not np.all(np.isfinite(r) & (r > 0)):
        raise ValueError(f"comm_range: expected finite ranges > 0 in m, got {comm_range!r}")
    return int(math.ceil(float(r.max()) / LIGHT_SPEED))


def ion_contact_plan(intervals, n_uavs: int, rate, *, ids=None, owlt=None, comm_range=None,
                     epoch=None, first_node: int = 1) -> ContactPlan:
    """The ION contact plan of a set of link intervals (module doc).

    Args:
      intervals: a :class:`~llt_jax.LinkIntervals` (rows i < j of the plan).
      n_uavs: N, the number of UAVs (every one gets a node number).
      rate: bytes/s, a whole number >= 1.
      ids: the trace's UAV ids in row order (default: the rows 0..N-1), for the map.
      owlt: s, a whole number >= 0; default ceil(max(comm_range) / c).
      comm_range: m, the range(s) the intervals were computed with (for the default owlt).
      epoch: s, the trace time written as ``+0`` (default ``intervals.t_start``); at or
        before every interval's start.
      first_node: ION node number of row 0 (>= 1).

    Returns:
      :class:`ContactPlan`.

    Raises:
      ValueError: bad intervals, rate, owlt, range, epoch, ids or first node, naming it.
      SolveError: the intervals list failed pairs (their contacts would be missing).
    """
    from ..link_stats import check_intervals

    i, j, up, down, t_s, t_e = check_intervals(intervals, n_uavs)
    rate = _whole("rate", rate, 1)
    first_node = _whole("first_node", first_node, 1)
    owlt = _owlt(owlt, comm_range)
    epoch = t_s if epoch is None else float(epoch)
    if not math.isfinite(epoch):
        raise ValueError(f"epoch: expected a finite time in s, got {epoch}")
    if up.size and epoch > float(up.min()):
        raise ValueError(f"epoch: {epoch} s is after the first link's start {up.min()} s; "
                         "ION relative times cannot be negative")
    ids = list(range(n_uavs)) if ids is None else list(ids)
    if len(ids) != n_uavs:
        raise ValueError(f"ids: expected {n_uavs} ids (one per UAV), got {len(ids)}")
    text_ids = [str(x) for x in ids]
    bad = [k for k, x in enumerate(text_ids) if not x or any(c in x for c in "\r\n")]
    if bad:
        raise ValueError(f"ids: UAV {bad[0]}: id {ids[bad[0]]!r} cannot be written on one "
                         "comment line")
    nodes = first_node + np.arange(n_uavs, dtype=np.int64)

    start = np.ceil(up - epoch).astype(np.int64)
    stop = np.floor(down - epoch).astype(np.int64)
    keep = stop > start
    order = np.lexsort((j[keep], i[keep], start[keep]))
    a, b = nodes[i[keep][order]], nodes[j[keep][order]]
    s0, s1 = start[keep][order], stop[keep][order]
    lines = [f"# ION contact plan: {int(keep.sum())} link intervals of {n_uavs} UAVs "
             f"(llt_jax), both directions",
             f"# times: whole seconds after the epoch t = {epoch!r} s of the trace "
             f"(window [{t_s!r}, {t_e!r}] s), rounded inward; "
             f"{int((~keep).sum())} intervals under 1 s left out",
             f"# rate {rate} bytes/s; owlt {owlt} s",
             "# node NUMBER ID: ION node number of each UAV id"]
    lines += [f"# node {n} {x}" for n, x in zip(nodes.tolist(), text_ids)]
    for p, q, u, d in zip(a.tolist(), b.tolist(), s0.tolist(), s1.tolist()):
        lines += [f"a contact +{u} +{d} {p} {q} {rate}", f"a contact +{u} +{d} {q} {p} {rate}",
                  f"a range +{u} +{d} {p} {q} {owlt}", f"a range +{u} +{d} {q} {p} {owlt}"]
    return ContactPlan("\n".join(lines) + "\n", int(keep.sum()), int((~keep).sum()), owlt,
                       nodes)


def write_ion_contact_plan(path, intervals, n_uavs: int, rate, **options) -> ContactPlan:
    """Write :func:`ion_contact_plan` to ``path`` atomically; returns the plan (its
    ``text`` is what was written). Options as :func:`ion_contact_plan`."""
    plan = ion_contact_plan(intervals, n_uavs, rate, **options)
    atomic_write(path, plan.text.encode())
    return plan


def node_map_csv(ids, first_node: int = 1) -> str:
    """The node map as CSV text, header ``node,id``: ION node number, trace id."""
    import csv
    import io

    first_node = _whole("first_node", first_node, 1)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["node", "id"])
    for k, x in enumerate(ids):
        writer.writerow([first_node + k, x])
    return buf.getvalue()
