"""The route study's ``reroute="on_change"`` decisions, batched over the decision instants
of a chunk of Hello ticks and over flows (:mod:`llt_jax.experiments.study`: the same
semantics, records and route searches as a simulation one Hello window at a time).

Under ``"on_change"`` a flow of ``"llt"``, ``"let"`` or ``"oracle"`` acts only at
*instants*: Hello ticks (decisions without a route) and trajectory changes (re-evaluating
the route in use, and deciding again at once after a switch); ``"hops"`` only at ticks
(it never switches: fewest hops over the links known then, the oracle's tick block).
What a policy reads at an instant x of the Hello window of tick k is a function of x
alone:

* ``"llt"``, ``"let"``: the links known at tick k weighed by their predicted residual
  lifetimes max(E - t_k, 0), where E is the tick's prediction re-made from both UAVs'
  states at the latest announcement by either end in (t_k, x]
  (:func:`~llt_jax.experiments.study_views.predict_at`); a route's value at x is its
  max-min weight minus (x - t_k);
* ``"oracle"``: the links truly up at x weighed by down - x (also the paired bound of a
  record picked at x).

So every instant of the chunk (its ticks and the distinct change instants) is one block
of N nodes, the blocks laid side by side as in :mod:`llt_jax.experiments.study_ticks`:
one maximum spanning forest per weighting (binary lifts) gives the max-min value of every
(flow, instant) at once, and each link's re-prediction is made once per (link,
announcement) in one batched call per chunk. A block's forest is built from a few links
that hold one of its maximum spanning forests (the max-min value does not depend on
which): a predicting policy's, the forest of its tick's links without the changing ones
and the links of the UAVs that announce in the tick's window; the oracle's, the forest
of the links up at the tick and those that came up since (:func:`_blocks`). The route
searches see every link of a block: one CSR adjacency per tick, copied into its blocks.
The flows then advance in rounds, each policy's as arrays: each flow runs its events
(breaks, changes on its route, switches, retries at later ticks) from the value
matrices until it needs a route, and every route needed in the round comes from one
batched search (:func:`~llt_jax.experiments.study_routes.block_routes`) and one
:func:`~llt_jax.experiments.study_views.route_truths`. Every value is the one a forest of
that instant alone gives (the max-min value does not depend on the forest's ties, and the
fewest-hop search only on the links and their weights). ``"hops"`` never switches, so
it gets on_break's decisions (:func:`~llt_jax.experiments.study_ticks.decide_chunk`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..batching import spans
from . import study_views as views
from ..routing.forest import (LinkAdjacency, adjacency_entries, lifted_lifetime_between,
                              link_lifts, maximum_forest, merge_order)
from .study_routes import block_locals, block_routes
from .study_ticks import TickFlows, decide_chunk, route_list

__all__ = ["CHANGE_POLICIES", "ChangeFlow", "change_flows", "decide_changes",
           "next_change", "tick_time"]

#: Policies whose on_change decisions run here (the instant oracle keeps its own window
#: loop). "hops" never switches: it decides at ticks only, fewest hops over the links
#: known then, as under on_break.
CHANGE_POLICIES = ("llt", "let", "hops", "oracle")


class ChangeFlow:
    """State of one flow under one policy between rounds: with ``route`` None it decides
    at ``t``; otherwise the route in use was last evaluated at ``t`` and breaks at
    ``death`` (its record is ``row``). ``searches``: decisions made without a route."""

    __slots__ = ("t", "route", "death", "row", "searches")

    def __init__(self, t):
        self.t, self.route, self.death, self.row, self.searches = t, None, math.inf, -1, 0


def change_flows(f: int, t_start: float) -> list:
    """The state of f flows before the first tick: all decide at t_start."""
    return [ChangeFlow(t_start) for _ in range(f)]


class _Blocks(NamedTuple):
    """The instants of a chunk and what each weighting gives there.

    Attributes:
      x: (B,) s, the instants (ticks and change instants), sorted, distinct.
      k: (B,) their tick (the latest t_k <= x).
      value: weighting -> (F, B) max-min value of each flow at each instant.
      adjacency: (LinkAdjacency, its block locals) of every searched weighting's blocks
        side by side, weighting g's block b as block g * B + b; slot: weighting -> g.
      e: "llt"/"let" -> (M,) absolute expiries of the known links of every block, block b
        at rows ``start[b]:start[b + 1]`` in the order of its tick's chunk rows.
      start: (B + 1,) block offsets into ``e``; first: (B,) chunk row of block b's first
        link; lookup: (R,) sorted keys k * N**2 + i * N + j of the chunk's link rows.
    """

    x: np.ndarray
    k: np.ndarray
    value: dict
    adjacency: tuple
    slot: dict
    e: dict
    start: np.ndarray
    first: np.ndarray
    lookup: np.ndarray


def _forest_rows(lo, hi, w, n: int) -> np.ndarray:
    """Rows of the maximum spanning forest of links (lo, hi) with lifetimes w (0: no
    link), sorted: the forest :func:`~llt_jax.routing.forest.link_lifts` roots (merge
    order, ties by row)."""
    keep = np.flatnonzero(w > 0)
    rank = merge_order(w[keep])
    return np.sort(keep[rank[maximum_forest(lo[keep][rank], hi[keep][rank], n)]])


def _tiled(rows_i, rows_j, col, col_lo, cols, wstart, w, n: int, width: int, shift: int):
    """CSR pieces of blocks that share the links of their column: column c's links are
    rows ``col_lo[c]`` .. of (rows_i, rows_j) (``col``: each row's column, sorted); block
    b holds column ``cols[b]``'s links with lifetimes ``w[wstart[b] + row - col_lo[c]]``,
    as nodes (shift + b) * n + local; ``width`` columns. The column CSR is sorted once
    and copied into each block (a search does not depend on the order of a row's
    entries).

    Returns ``(indptr[:-1], neighbour, lifetime)`` of the blocks, indptr from 0."""
    indptr, neighbour, link = adjacency_entries(rows_i + col * n, rows_j + col * n,
                                                width * n)
    node = (cols * n)[:, None] + np.arange(n)
    e_lo = indptr[cols * n]
    e_cnt = indptr[cols * n + n] - e_lo
    off = np.r_[0, np.cumsum(e_cnt)[:-1]].astype(np.int64)
    idx = spans(e_lo, e_cnt)
    b = np.repeat(np.arange(cols.size), e_cnt)
    nb = neighbour[idx] - (cols * n)[b] + (shift + b) * n
    life = w[wstart[b] + link[idx] - col_lo[cols][b]]
    return (indptr[node] - e_lo[:, None] + off[:, None]).reshape(-1), nb, life


def _side_by_side(parts, n: int):
    """(LinkAdjacency, block locals) of :func:`_tiled` pieces laid end to end."""
    sizes = np.cumsum([0] + [p[1].size for p in parts])
    indptr = np.concatenate([p[0] + o for p, o in zip(parts, sizes)] + [sizes[-1:]])
    adj = LinkAdjacency(indptr.astype(np.int64), np.concatenate([p[1] for p in parts]),
                        np.concatenate([p[2] for p in parts]))
    return adj, block_locals(adj, n)


def _announced(sim, x: np.ndarray, k: np.ndarray, i: np.ndarray, j: np.ndarray):
    """Per link row (block b's i, j), the latest announcement by either end in
    (t_k, x] (-inf when none): ``at`` of each row, blocks concatenated."""
    n = sim.truth.n
    out = []
    lo = np.searchsorted(sim.change_t, sim.ticks[k], side="right")
    hi = np.searchsorted(sim.change_t, x, side="right")
    for b in range(x.size):
        ib, jb = i[b], j[b]
        if hi[b] == lo[b]:
            out.append(np.full(ib.size, -np.inf))
            continue
        last = np.full(n, -np.inf)
        np.maximum.at(last, sim.change_u[lo[b]:hi[b]], sim.change_t[lo[b]:hi[b]])
        out.append(np.maximum(last[ib], last[jb]))
    return out


def _blocks(sim, links: views.ChunkLinks, k0: int, k1: int, policies) -> _Blocks:
    """Every instant of ticks k0 <= k < k1 and its values (module doc).

    Each block's max-min values come from a forest of a few links that holds a maximum
    spanning forest of the block (the max-min value does not depend on which): a
    predicting policy's block of tick k differs from the tick's links only in the links
    of the UAVs that announce in the tick's window, so the forest of the tick's other
    links (its unchanged links: a link outside it is the least of a cycle of those, in
    every block) and the changing links hold it; the oracle's block at x, the forest of
    the links up at the tick (by down time, ties by interval) and the links that came up
    since: a link that goes down is the least of all links up then (no link replaces it)
    and one that comes up can only replace a forest link. The route searches use every
    link of the block."""
    truth, ticks, n = sim.truth, sim.ticks, sim.truth.n
    width = k1 - k0
    t0, t1 = ticks[k0], tick_time(sim, k1)
    c = sim.change_t[(sim.change_t >= t0) & (sim.change_t < t1)]
    x = np.unique(np.r_[ticks[k0:k1], c])
    k = views.tick_of(ticks, x)
    col = k - k0                                       # each block's tick column
    row_lo = np.searchsorted(links.k, k, side="left")
    row_hi = np.searchsorted(links.k, k, side="right")
    count = row_hi - row_lo
    start = np.r_[0, np.cumsum(count)].astype(np.int64)
    rows = spans(row_lo, count)                       # chunk rows, block by block
    blk = np.repeat(np.arange(x.size), count)
    iv = links.iv[rows]
    i, j = truth.i[iv], truth.j[iv]
    ri, rj, rcol = truth.i[links.iv], truth.j[links.iv], links.k - k0
    tick_lo = np.searchsorted(links.k, k0 + np.arange(width + 1), side="left")
    value, parts, e = {}, {}, {}
    src = sim.flows[:, 0][:, None] + np.arange(x.size) * n
    dst = sim.flows[:, 1][:, None] + np.arange(x.size) * n
    # the predicting policies: the tick's rows, re-predicted at announcements
    wanted = [p for p in ("llt", "let") if p in policies]
    if wanted:
        at = np.concatenate(_announced(sim, x, k, np.split(i, start[1:-1]),
                                       np.split(j, start[1:-1]))) if x.size else np.zeros(0)
        redo = np.flatnonzero(at > -np.inf)
        # one prediction per (link row of the chunk, announcement)
        pair, inverse = np.unique(np.stack([rows[redo].astype(np.float64), at[redo]], 1),
                                  axis=0, return_inverse=True)
        pr = pair[:, 0].astype(np.int64)
        changing = np.zeros(links.k.size, bool)
        changing[pr] = True
        made = {p: views.predict_at(sim.plan, sim.ranges, truth.i[links.iv[pr]],
                                    truth.j[links.iv[pr]], pair[:, 1], p,
                                    horizon=sim.horizon, tol=sim.tol)
                for p in wanted} if pr.size else {}
        for p in wanted:
            tick_e = links.e_llt if p == "llt" else links.e_let
            eb = tick_e[rows].copy()
            if pr.size:
                eb[redo] = made[p][inverse.reshape(-1)]
            w = np.maximum(eb - ticks[k][blk], 0.0)
            # per block: the forest of its tick's unchanged links and the changing ones
            tick_w = np.where(changing, 0.0, np.maximum(tick_e - ticks[links.k], 0.0))
            keep = np.union1d(_forest_rows(ri + rcol * n, rj + rcol * n, tick_w,
                                           n * width), pr)
            kc = np.searchsorted(keep, tick_lo)
            got = spans(kc[col], kc[col + 1] - kc[col])
            sb = np.repeat(np.arange(x.size), kc[col + 1] - kc[col])
            at_b = start[sb] + keep[got] - row_lo[sb]
            value[p] = lifted_lifetime_between(
                link_lifts(i[at_b] + sb * n, j[at_b] + sb * n, w[at_b], n * x.size), src, dst)
            parts[p] = _tiled(ri, rj, rcol, tick_lo, col, start, w, n, width,
                              len(parts) * x.size)
            e[p] = eb
    # the oracle's: the links truly up at each instant, weighed by down - x
    tk = ticks[k0:k1]
    near = np.flatnonzero((truth.up < t1) & (truth.down > t0))   # the chunk's intervals
    came = near[truth.up[near] > t0]
    came = came[np.argsort(truth.up[came], kind="stable")]       # came up in the chunk
    up_came = truth.up[came]
    f_rows = _forest_rows(ri + rcol * n, rj + rcol * n, truth.down[links.iv], n * width)
    fc = np.searchsorted(f_rows, tick_lo)
    fb = np.repeat(np.arange(x.size), fc[col + 1] - fc[col])
    lo = np.searchsorted(up_came, ticks[k], side="right")
    hi = np.searchsorted(up_came, x, side="right")
    cb = np.repeat(np.arange(x.size), hi - lo)
    ob = np.r_[fb, cb]
    up = np.r_[links.iv[f_rows[spans(fc[col], fc[col + 1] - fc[col])]],
               came[spans(lo, hi - lo)]]
    alive = truth.down[up] > x[ob]
    ob, up = ob[alive], up[alive]
    value["oracle"] = lifted_lifetime_between(
        link_lifts(truth.i[up] + ob * n, truth.j[up] + ob * n, truth.down[up] - x[ob],
                   n * x.size), src, dst)
    if "oracle" in policies:
        # the searches': per tick the links up then and those that come up in its window
        ccol = np.searchsorted(tk, up_came, side="right") - 1
        inside = up_came > tk[ccol]
        sup_col = np.r_[rcol, ccol[inside]]
        order = np.argsort(sup_col, kind="stable")
        sup_iv, sup_col = np.r_[links.iv, came[inside]][order], sup_col[order]
        sup_lo = np.searchsorted(sup_col, np.arange(width + 1))
        scount = sup_lo[col + 1] - sup_lo[col]
        sstart = np.r_[0, np.cumsum(scount)].astype(np.int64)
        sb = np.repeat(np.arange(x.size), scount)
        siv = sup_iv[spans(sup_lo[col], scount)]
        ws = np.where((truth.up[siv] <= x[sb]) & (truth.down[siv] > x[sb]),
                      truth.down[siv] - x[sb], 0.0)
        parts["oracle"] = _tiled(truth.i[sup_iv], truth.j[sup_iv], sup_col, sup_lo, col,
                                 sstart, ws, n, width, len(parts) * x.size)
    lookup = links.k * (n * n) + truth.key[links.iv]
    slot = {p: g for g, p in enumerate(parts)}
    return _Blocks(x, k, value, _side_by_side(list(parts.values()), n), slot, e, start,
                   row_lo, lookup)


def _route_keys(routes: list, n: int):
    """(R, H) keys i * n + j (i < j) of the links of R routes, padded after each route's
    own (``valid``: (R, H) which are links)."""
    count = np.array([len(r) - 1 for r in routes], np.int64)
    nodes = np.concatenate(routes).astype(np.int64)
    head = spans(np.cumsum(count + 1) - (count + 1), count)  # each link's first node
    u, v = nodes[head], nodes[head + 1]
    valid = np.arange(int(count.max())) < count[:, None]
    keys = np.zeros(valid.shape, np.int64)
    keys[valid] = np.minimum(u, v) * n + np.maximum(u, v)
    return keys, valid


def _predicted_now(blocks: _Blocks, policy: str, b: np.ndarray, keys, valid,
                   t: np.ndarray, n: int) -> np.ndarray:
    """Predicted residual lifetimes at instants t (blocks b) of routes in use (their
    :func:`_route_keys` rows): each route's least expiry as the policy knows it then (a
    link not known at the tick: expired)."""
    key = blocks.k[b][:, None] * (n * n) + keys
    lk = blocks.lookup
    pos = np.minimum(np.searchsorted(lk, key), max(lk.size - 1, 0))
    known = (lk[pos] == key) & valid if lk.size else np.zeros(key.shape, bool)
    at = (blocks.start[b] - blocks.first[b])[:, None] + pos
    e = blocks.e[policy]
    now = np.where(known, e[np.where(known, at, 0)], np.where(valid, t[:, None], np.inf))
    return np.min(now, axis=1) - t


def next_change(sim, policy: str, route, t: float) -> float:
    """The next trajectory change after t that the policy re-evaluates at: of a UAV on its
    route; the oracles, any UAV's (their bound covers every decision instant)."""
    if policy in ("oracle", "oracle_instant"):
        k = int(np.searchsorted(sim.change_t, t, side="right"))
        return float(sim.change_t[k]) if k < sim.change_t.size else math.inf
    c = sim.change_pad[route]
    return float(np.min(np.where(c > t, c, math.inf)))


def tick_time(sim, k: int) -> float:
    """t_k, s, or t_end past the last tick (the end of the Hello window of tick k - 1)."""
    return float(sim.ticks[k]) if k < sim.ticks.size else sim.truth.t_end


class _Flows:
    """One policy's flows in a chunk as arrays (:class:`ChangeFlow`'s fields; ``has``: a
    route in use; ``onroute``: (F, N) the UAVs of each route in use)."""

    def __init__(self, flows: list, n: int):
        self.t = np.array([fl.t for fl in flows], np.float64)
        self.has = np.array([fl.route is not None for fl in flows], bool)
        self.death = np.array([fl.death for fl in flows], np.float64)
        self.row = np.array([fl.row for fl in flows], np.int64)
        self.searches = np.array([fl.searches for fl in flows], np.int64)
        self.route = [fl.route for fl in flows]
        self.onroute = np.zeros((len(flows), n), bool)
        for f in np.flatnonzero(self.has):
            self.onroute[f, self.route[f]] = True

    def store(self, flows: list) -> None:
        """Back into the :class:`ChangeFlow` list."""
        for f, fl in enumerate(flows):
            fl.t, fl.death, fl.row = float(self.t[f]), float(self.death[f]), int(self.row[f])
            fl.route = self.route[f] if self.has[f] else None
            fl.searches = int(self.searches[f])


def _evaluate(sim, blocks: _Blocks, policy: str, st: _Flows, a: np.ndarray, rows: list,
              t1: float, expiry_tol: float, changes) -> np.ndarray:
    """Re-evaluate the routes in use of flows ``a`` at all their instants before their
    break and t1 at once (the first that finds a better route switches: the flow decides
    again at once); a route that breaks first makes the flow decide at the first tick at
    or after its break. Returns the flows whose route is still in use at t1."""
    ct, cu, cb = changes
    value = blocks.value[policy]
    until = np.minimum(st.death[a], t1)
    # a route's instants: the trajectory changes of a UAV on it (the oracle: of any UAV)
    cand = (ct > st.t[a, None]) & (ct < until[:, None])
    if policy != "oracle":
        cand &= st.onroute[a][:, cu]
    v = value[a][:, cb]
    # "better" by more than expiry_tol: a route ending when the one in use ends (the same
    # bottleneck link, reached another way) is no better, whatever the rounding says
    if policy == "oracle":
        better = cand & (v > st.death[a, None] - ct + expiry_tol)
    else:
        best = v - (ct - sim.ticks[blocks.k[cb]])
        better = cand & (best > expiry_tol)
        some = np.flatnonzero(better.any(axis=1))
        if some.size:
            q, m = np.nonzero(better)                # rows of ``some``, in order
            keys, valid = _route_keys([st.route[f] for f in a[some]], sim.truth.n)
            row = np.searchsorted(some, q)
            better[q, m] = _predicted_now(blocks, policy, cb[m], keys[row], valid[row],
                                          ct[m], sim.truth.n) < best[q, m] - expiry_tol
    switch = better.any(axis=1)
    for q in np.flatnonzero(switch):
        f, t = a[q], float(ct[np.argmax(better[q])])
        rec = rows[st.row[f]]
        rec[6], rec[7] = t - rec[1], True
        st.t[f], st.has[f] = t, False
    held = ~switch & (st.death[a] >= t1)             # still in use at the chunk's end
    seen = held & cand.any(axis=1)
    if seen.any():
        st.t[a[seen]] = ct[ct.size - 1 - np.argmax(cand[seen][:, ::-1], axis=1)]
    broke = a[~switch & ~held]                       # the route breaks
    k = np.searchsorted(sim.ticks, st.death[broke], side="left")
    st.t[broke] = np.where(k < sim.ticks.size, sim.ticks[np.minimum(k, sim.ticks.size - 1)],
                           sim.truth.t_end)
    st.has[broke] = False
    return a[held]


def _decisions(sim, blocks: _Blocks, policy: str, st: _Flows, d: np.ndarray, k0: int,
               tick_block: np.ndarray, tick_ok: np.ndarray, expiry_tol: float):
    """Flows ``d`` (no route, deciding at st.t < t1) at their instant, then at each later
    tick of the chunk until one believes a route alive (each try a route search).
    Returns (flows, blocks, thresholds, predicted) of the decisions that need a route;
    the others reach the chunk's end."""
    value = blocks.value[policy]
    b = np.searchsorted(blocks.x, st.t[d])
    raw = value[d, b]
    k = blocks.k[b]
    if policy == "oracle":
        pred, ok = raw, raw > 0
    else:
        pred = raw - (st.t[d] - sim.ticks[k])
        ok = pred > expiry_tol
    st.searches[d] += 1
    # the retries, at the chunk's later ticks (there a prediction is its value)
    r, col = d[~ok], k[~ok] - k0
    later = tick_ok[r] & (np.arange(tick_ok.shape[1]) > col[:, None])
    found = later.any(axis=1)
    first = np.argmax(later, axis=1)
    st.searches[r] += np.where(found, first - col, tick_ok.shape[1] - 1 - col)
    st.t[r[~found]] = tick_time(sim, k0 + tick_ok.shape[1])
    rb = tick_block[first[found]]
    rr = r[found]
    rraw = value[rr, rb]
    rpred = rraw if policy == "oracle" else rraw - (blocks.x[rb] - sim.ticks[blocks.k[rb]])
    f = np.r_[d[ok], rr]
    b = np.r_[b[ok], rb]
    st.t[f] = blocks.x[b]
    return f, b, np.r_[raw[ok], rraw], np.r_[pred[ok], rpred]


def decide_changes(sim, links: views.ChunkLinks, k0: int, k1: int, policies, state: dict,
                   rows: dict, *, expiry_tol: float) -> None:
    """Every on_change decision of ``policies`` (some of :data:`CHANGE_POLICIES`) in the
    Hello windows of ticks k0 <= k < k1 (module doc).

    Args:
      sim: the study's simulation context (:class:`llt_jax.experiments.study._Sim`, with
        ``change_t``, ``change_u``: every trajectory change in the window and its UAV).
      links: :func:`~llt_jax.experiments.study_views.chunk_links` of the chunk.
      state: policy -> list of :class:`ChangeFlow`, advanced in place.
      rows: policy -> list of record rows ``[flow, time, route, predicted, actual,
        censored, used, switched, bound]``, appended to.
      expiry_tol: s, a predicted route value at or below it is believed expired.
    """
    if "hops" in policies:
        _decide_hops(sim, links, k0, k1, state["hops"], rows["hops"], expiry_tol)
        policies = [p for p in policies if p != "hops"]
        if not policies:
            return
    blocks = _blocks(sim, links, k0, k1, policies)
    truth, n = sim.truth, sim.truth.n
    t1 = tick_time(sim, k1)
    bound = blocks.value["oracle"]
    adj, locals_ = blocks.adjacency
    # the chunk's trajectory changes (time, UAV, block)
    lo, hi = np.searchsorted(sim.change_t, [blocks.x[0], t1], side="left")
    ct, cu = sim.change_t[lo:hi], sim.change_u[lo:hi]
    changes = (ct, cu, np.searchsorted(blocks.x, ct))
    tick_block = np.searchsorted(blocks.x, sim.ticks[k0:k1])
    flows = {p: _Flows(state[p], n) for p in policies}
    tick_ok = {p: blocks.value[p][:, tick_block] > (0.0 if p == "oracle" else expiry_tol)
               for p in policies}
    # rounds: every policy's flows up to their next search (a flow that reached t1 is
    # done with the chunk)
    going = {p: np.arange(len(state[p])) for p in policies}
    while True:
        due = []                                      # (policy, flows, blocks, b, pred)
        for p in policies:
            st, go = flows[p], going[p]
            a = go[st.has[go]]
            if a.size:
                _evaluate(sim, blocks, p, st, a, rows[p], t1, expiry_tol, changes)
            d = go[~st.has[go] & (st.t[go] < t1)]
            got = _decisions(sim, blocks, p, st, d, k0, tick_block, tick_ok[p], expiry_tol)
            going[p] = got[0]
            if got[0].size:
                due.append((p,) + got)
        if not due:
            break
        f = np.concatenate([x[1] for x in due])
        b = np.concatenate([x[2] for x in due])
        slot = np.concatenate([np.full(x[1].size, blocks.slot[x[0]]) for x in due])
        base = (slot * blocks.x.size + b) * n
        routes = block_routes(adj, sim.flows[f, 0] + base, sim.flows[f, 1] + base,
                              np.concatenate([x[3] for x in due]), base, n, locals_)
        routes = [r - o for r, o in zip(routes, base)]
        t = blocks.x[b]
        lives = views.route_truths(truth, routes, t)
        q = 0
        for p, fp, bp, _, pred in due:
            st = flows[p]
            for fq, bq, pq in zip(fp.tolist(), bp.tolist(), pred.tolist()):
                life, tq = float(lives[q]), float(t[q])
                censored = life > 0 and tq + life >= truth.t_end
                actual = truth.t_end - tq if censored else life
                rows[p].append([fq, tq, routes[q], pq, actual, censored, actual, False,
                                float(bound[fq, bq])])
                if life > 0:
                    st.route[fq], st.death[fq], st.row[fq] = routes[q], tq + life, \
                        len(rows[p]) - 1
                    st.has[fq] = True
                    st.onroute[fq] = False
                    st.onroute[fq, routes[q]] = True
                else:                                 # dead on arrival: wait for news
                    st.t[fq] = tick_time(sim, int(blocks.k[bq]) + 1)
                q += 1
    for p in policies:
        flows[p].store(state[p])


def _decide_hops(sim, links: views.ChunkLinks, k0: int, k1: int, flows: list, rows: list,
                 expiry_tol: float) -> None:
    """The "hops" decisions of ticks k0 <= k < k1: it never switches, so on_change gives
    it the decisions of on_break (at ticks only, the links known then), made by
    :func:`~llt_jax.experiments.study_ticks.decide_chunk` (its bit-mask fewest-hop
    search of every connected (flow, tick)). ``flows``: its :class:`ChangeFlow` list, each
    held between chunks as ``t`` = its next decision tick (no route kept: nothing is
    re-evaluated); ``rows`` appended to."""
    nxt = np.searchsorted(sim.ticks, [fl.t for fl in flows], side="left")
    state = {"hops": TickFlows(nxt, np.array([fl.searches for fl in flows], np.int64))}
    got = {"hops": []}
    decide_chunk(sim.truth, sim.ticks, sim.flows, links, k0, k1, ["hops"], state, got,
                 expiry_tol=expiry_tol)
    for fl, k, s in zip(flows, state["hops"].next_tick.tolist(),
                        state["hops"].searches.tolist()):
        fl.t, fl.searches = tick_time(sim, k), s
    for r in got["hops"]:
        rows.extend([f, t, route, p, a, c, u, sw, b] for f, t, route, p, a, c, u, sw, b in
                    zip(r.flow.tolist(), r.time.tolist(), route_list(r.routes),
                        r.predicted.tolist(), r.actual.tolist(), r.censored.tolist(),
                        r.used.tolist(),
                        r.switched.tolist(), r.bound.tolist()))
