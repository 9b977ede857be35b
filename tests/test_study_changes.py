"""on_change's per-instant max-min values (llt_jax.experiments.study_changes._blocks):
each block's forest is built from a few links only (its tick's forest and the changing
links), so every value is checked against a forest of all the block's links built here
(the oracle's: the links truly up at the instant, found from the intervals by the
test), and the block adjacencies the searches read against the block's own links."""

import numpy as np
import pytest

import llt_jax
from llt_jax.experiments import study_changes
from llt_jax.intervals import link_intervals
from llt_jax.routing.forest import route_forest, route_lifetime_between
from llt_jax.scenarios import area_side

R = 800.0


@pytest.fixture(scope="module")
def chunks():
    side = area_side(30, R, 9.0)
    model = llt_jax.SmoothTurn(area=(0.0, 0.0, side, side), min_wait=5.0, max_wait=15.0)
    plan = llt_jax.smooth_turn_plan(4, 30, 140.0, model)
    li = link_intervals(plan, R)
    seen = []
    real = study_changes._blocks

    def spy(sim, links, k0, k1, policies):
        got = real(sim, links, k0, k1, policies)
        seen.append((sim, links, k0, k1, got))
        return got

    study_changes._blocks = spy
    try:
        llt_jax.route_study(plan, R, 10, key=2, reroute="on_change", intervals=li,
                            policies=("llt", "let", "oracle"))
    finally:
        study_changes._blocks = real
    return li, seen


def _values(pairs, w, n, flows):
    if not pairs.shape[0]:
        return np.zeros(len(flows))
    forest = route_forest(pairs, w, n)
    return np.asarray(route_lifetime_between(forest, flows[:, 0], flows[:, 1])).reshape(-1)


def test_block_values_match_a_forest_of_every_link(chunks):
    li, seen = chunks
    i, j = np.asarray(li.i), np.asarray(li.j)
    up, down = np.asarray(li.up), np.asarray(li.down)
    checked = changed = 0
    for sim, links, k0, k1, blocks in seen:
        n, flows = sim.truth.n, sim.flows
        for b, x in enumerate(blocks.x):
            # the oracle: every interval up at x, from the intervals themselves
            m = (up <= x) & (down > x)
            ref = _values(np.c_[i[m], j[m]], down[m] - x, n, flows)
            np.testing.assert_array_equal(blocks.value["oracle"][:, b], ref)
            rows = np.arange(blocks.start[b], blocks.start[b + 1])
            chunk_rows = blocks.first[b] + rows - blocks.start[b]
            iv = links.iv[chunk_rows]
            t_k = sim.ticks[blocks.k[b]]
            for p in ("llt", "let"):
                e = blocks.e[p][rows]
                tick_e = (links.e_llt if p == "llt" else links.e_let)[chunk_rows]
                changed += int(np.count_nonzero(e != tick_e))
                w = np.maximum(e - t_k, 0.0)
                ref = _values(np.c_[sim.truth.i[iv], sim.truth.j[iv]][w > 0], w[w > 0], n,
                              flows)
                np.testing.assert_array_equal(blocks.value[p][:, b], ref)
            checked += 1
    # many instants, and re-predictions that moved some of the blocks' links
    assert checked > 200 and changed > 50


def test_block_adjacency_holds_each_blocks_links(chunks):
    # the searches' adjacency: weighting g's block b holds every link of the block with
    # its lifetime (the oracle's: positive exactly for the links up at x)
    li, seen = chunks
    sim, links, k0, k1, blocks = seen[0]
    adj, _ = blocks.adjacency
    n, nb = sim.truth.n, blocks.x.size
    up, down = np.asarray(li.up), np.asarray(li.down)
    for p, g in blocks.slot.items():
        for b in range(0, nb, 7):
            lo, hi = (g * nb + b) * n, (g * nb + b + 1) * n
            node = np.repeat(np.arange(lo, hi), np.diff(adj.indptr[lo:hi + 1]))
            ent = np.arange(adj.indptr[lo], adj.indptr[hi])
            other = adj.neighbour[ent]
            assert np.all((other >= lo) & (other < hi))
            life = adj.lifetime[ent]
            got = {(min(u, v) - lo, max(u, v) - lo): w
                   for u, v, w in zip(node.tolist(), other.tolist(), life.tolist()) if w > 0}
            x = blocks.x[b]
            if p == "oracle":
                m = (up <= x) & (down > x)
                want = {(a, c): d - x for a, c, d in zip(np.asarray(li.i)[m].tolist(),
                                                          np.asarray(li.j)[m].tolist(),
                                                          down[m].tolist())}
            else:
                rows = np.arange(blocks.start[b], blocks.start[b + 1])
                iv = links.iv[blocks.first[b] + rows - blocks.start[b]]
                w = np.maximum(blocks.e[p][rows] - sim.ticks[blocks.k[b]], 0.0)
                want = {(a, c): v for a, c, v in zip(sim.truth.i[iv].tolist(),
                                                      sim.truth.j[iv].tolist(), w.tolist())
                        if v > 0}
            assert got == want
