"""Link intervals as a time-varying networkx graph (networkx is optional: imported here,
on use).

* :func:`contact_multigraph`: one ``networkx.MultiGraph`` for the whole window; node k
  is the UAV id ``ids[k]`` (default: the row k), one edge per link interval with the
  attributes ``up``, ``down`` (s), ``up_censored``, ``down_censored`` (bool). Edge keys
  are 0, 1, ... per pair in time order.
* :func:`graph_at`: the ``networkx.Graph`` of the links up at one time t: the pairs with
  up < t < down (d_ij(t) < r_ij there), plus a censored end: t == up == t_start of a
  link already up at the window start, t == down == t_end of one still up at its end.
  At an uncensored up or down the distance equals the range, so the link is not up.

For the ION contact plan of the same intervals see :mod:`llt_jax.io.contacts`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["contact_multigraph", "graph_at"]


def _networkx():
    try:
        import networkx
    except ImportError:
        raise ImportError("llt_jax.contacts needs networkx: pip install networkx (or "
                          '"llt_jax[graph]")') from None
    return networkx


def _prepared(intervals, n_uavs, ids):
    from .link_stats import check_intervals

    i, j, up, down, t_s, t_e = check_intervals(intervals, n_uavs)
    ids = list(range(n_uavs)) if ids is None else list(ids)
    if len(ids) != n_uavs or len(set(ids)) != n_uavs:
        raise ValueError(f"ids: expected {n_uavs} distinct ids (one per UAV), got "
                         f"{len(ids)} ({len(set(ids))} distinct)")
    return i, j, up, down, t_s, t_e, ids


def contact_multigraph(intervals, n_uavs: int, ids=None):
    """Every link interval as an edge of a ``networkx.MultiGraph`` (module doc).

    Args:
      intervals: a :class:`~llt_jax.LinkIntervals`.
      n_uavs: N (every UAV is a node, linked or not).
      ids: node names in row order (default 0..N-1), distinct and hashable.

    Returns:
      The MultiGraph; ``graph.graph`` holds ``t_start`` and ``t_end`` (s).

    Raises:
      ImportError: networkx is not installed. ValueError: bad intervals or ids.
    """
    nx = _networkx()
    i, j, up, down, t_s, t_e, ids = _prepared(intervals, n_uavs, ids)
    g = nx.MultiGraph(t_start=t_s, t_end=t_e)
    g.add_nodes_from(ids)
    order = np.lexsort((up, j, i))
    for a, b, u, d in zip(i[order].tolist(), j[order].tolist(), up[order].tolist(),
                          down[order].tolist()):
        g.add_edge(ids[a], ids[b], up=u, down=d, up_censored=u == t_s, down_censored=d == t_e)
    return g


def graph_at(intervals, n_uavs: int, t, ids=None):
    """The ``networkx.Graph`` of the links up at time t (module doc for the ends).

    Args:
      intervals, n_uavs, ids: as :func:`contact_multigraph`.
      t: s, within the window [t_start, t_end].

    Returns:
      A Graph on every UAV; each edge carries the ``up`` and ``down`` of its interval.

    Raises:
      ImportError: networkx is not installed. ValueError: bad intervals or ids, or t
        outside the window.
    """
    nx = _networkx()
    i, j, up, down, t_s, t_e, ids = _prepared(intervals, n_uavs, ids)
    t = float(t)
    if not t_s <= t <= t_e:
        raise ValueError(f"t: expected a time in the window [{t_s}, {t_e}] s, got {t}")
    on = ((up < t) & (t < down)) | ((t == up) & (up == t_s)) | ((t == down) & (down == t_e))
    g = nx.Graph(t=t)
    g.add_nodes_from(ids)
    for a, b, u, d in zip(i[on].tolist(), j[on].tolist(), up[on].tolist(), down[on].tolist()):
        g.add_edge(ids[a], ids[b], up=u, down=d)
    return g
