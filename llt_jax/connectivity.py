"""Connected components of a graph whose edges come and go: exact at every event.

Events are processed in time order (at one instant, removals before insertions, so that
the state after an instant is the one that holds until the next). The graph is kept as
adjacency sets and a component label per node, with each component's member list:

* **insertion** (u, v): if the labels differ, the smaller component takes the larger
  one's label (relabelling the smaller side: O(N log N) over any sequence of merges);
* **removal** (u, v): if u and v still share a neighbour the link closed a triangle and
  nothing changes; else a bidirectional breadth-first search from u and from v, always
  growing the side that has found fewer nodes, stops when the two meet (not a bridge:
  nothing changes) or when one side runs out: it is the whole split-off component,
  found in O(its edges), and takes a fresh label.

No event recomputes the components from scratch. Per event the caller gets what happened
(nothing, merge or split) and the two component sizes involved, from which the component
count and the sum of squared sizes after every event follow exactly.

**Pairs ever connected.** Each component keeps its members as a bit set (a Python int);
at a merge every node of the smaller side ORs the larger side's set into its own row, so
a pair (a, b) was ever in one component iff bit b of row a or bit a of row b is set.

This is a host loop in plain Python: it does a few set operations per event, and a
compiled JAX loop was measured slower here (XLA's per-operation cost inside nested
loops on CPU, several microseconds per event, exceeds the work itself).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["ComponentEvents", "component_events", "component_labels", "NOTHING", "MERGE",
           "SPLIT"]

NOTHING, MERGE, SPLIT = 0, 1, 2


class ComponentEvents(NamedTuple):
    """What each event did to the components (NumPy).

    Attributes:
      change: (E,) int8: NOTHING, MERGE (two components joined) or SPLIT (one fell in two).
      a, b: (E,) int64 sizes of the two components joined, or of the two parts.
      connected_pairs: number of pairs {a, b} that were in one component at some time.
    """

    change: np.ndarray
    a: np.ndarray
    b: np.ndarray
    connected_pairs: int


def _search(adj, u, v):
    """Bidirectional breadth-first search after removing (u, v): (met, side, found) with
    ``found`` the nodes of the side that ran out (when not met)."""
    seen = ({u}, {v})
    queue = ([u], [v])
    head = [0, 0]
    while head[0] < len(queue[0]) and head[1] < len(queue[1]):
        s = 0 if len(seen[0]) <= len(seen[1]) else 1
        mine, other = seen[s], seen[1 - s]
        x = queue[s][head[s]]
        head[s] += 1
        for y in adj[x]:
            if y in other:
                return True, s, mine
            if y not in mine:
                mine.add(y)
                queue[s].append(y)
    s = 0 if head[0] >= len(queue[0]) else 1
    return False, s, seen[s]


def _bits(nodes) -> int:
    out = 0
    for x in nodes:
        out |= 1 << x
    return out


def component_events(n: int, insert, u, v) -> ComponentEvents:
    """Components after each of E edge events on N nodes (module doc).

    Args:
      n: number of nodes.
      insert: (E,) bool, True for an edge insertion, False for a removal.
      u, v: (E,) node indices of each event's edge (u != v), in processing order: a
        removal follows its edge's insertion; no edge is inserted twice in a row.

    Returns:
      :class:`ComponentEvents`.
    """
    insert = np.asarray(insert, bool).tolist()
    us = np.asarray(u, np.int64).tolist()
    vs = np.asarray(v, np.int64).tolist()
    e = len(insert)
    change = np.zeros(e, np.int8)
    sa = np.zeros(e, np.int64)
    sb = np.zeros(e, np.int64)
    adj = [set() for _ in range(n)]
    comp = list(range(n))                       # label: a member of the component
    members = [[x] for x in range(n)]
    bits = [1 << x for x in range(n)]
    ever = [0] * n
    for k in range(e):
        a, b = us[k], vs[k]
        if insert[k]:
            adj[a].add(b)
            adj[b].add(a)
            ca, cb = comp[a], comp[b]
            if ca == cb:
                continue
            big, small = (ca, cb) if len(members[ca]) >= len(members[cb]) else (cb, ca)
            into, moved = members[big], members[small]
            big_bits = bits[big]
            for x in moved:
                comp[x] = big
                ever[x] |= big_bits
            change[k], sa[k], sb[k] = MERGE, len(moved), len(into)
            into.extend(moved)
            bits[big] = big_bits | bits[small]
            members[small] = []
            continue
        adj[a].discard(b)
        adj[b].discard(a)
        if not adj[a].isdisjoint(adj[b]):
            continue                            # a triangle: still connected
        met, s, part = _search(adj, a, b)
        if met:
            continue
        label = comp[a]
        old = members[label]
        rest = [x for x in old if x not in part]
        if label in part:                       # the label must stay a member
            moved, new_label = rest, (b if s == 0 else a)
            kept = list(part)
        else:
            moved, new_label = list(part), (a if s == 0 else b)
            kept = rest
        for x in moved:
            comp[x] = new_label
        members[label], members[new_label] = kept, moved
        moved_bits = _bits(moved)
        bits[new_label] = moved_bits
        bits[label] ^= moved_bits
        change[k], sa[k], sb[k] = SPLIT, len(part), len(old) - len(part)
    return ComponentEvents(change, sa, sb, _pairs_ever(ever, n))


def _unpacked(rows, width: int, n: int) -> np.ndarray:
    data = np.frombuffer(b"".join(r.to_bytes(width, "little") for r in rows), np.uint8)
    return np.unpackbits(data.reshape(len(rows), width), axis=1,
                         bitorder="little")[:, :n].astype(bool)


def _pairs_ever(ever, n: int, block: int = 1024) -> int:
    """Pairs {a, b} with bit b in row a or bit a in row b, a block of rows at a time
    (O(block N) memory; a row's bits for the block's columns come by shifting)."""
    total = 0
    for x0 in range(0, n, block):
        x1 = min(n, x0 + block)
        mine = _unpacked(ever[x0:x1], (n + 7) // 8, n)                     # (B, N)
        mask = (1 << (x1 - x0)) - 1
        theirs = _unpacked([(r >> x0) & mask for r in ever], (x1 - x0 + 7) // 8, x1 - x0)
        both = mine | theirs.T                                              # (B, N)
        above = np.arange(n)[None, :] > np.arange(x0, x1)[:, None]
        total += int(np.count_nonzero(both & above))
    return total


def component_labels(i, j, n: int) -> np.ndarray:
    """(N,) connected-component label of every node of the graph with links (i, j): the
    lowest node id of its component. Min-label hooking with pointer jumping: every
    round each label takes the lowest label across its links, then jumps once; stable
    only when each component is one star, O(log N) rounds on typical graphs."""
    lab = np.arange(n)
    while True:
        li, lj = lab[i], lab[j]
        new = lab.copy()
        np.minimum.at(new, li, lj)
        np.minimum.at(new, lj, li)
        new = new[new]
        if np.array_equal(new, lab):
            return lab
        lab = new
