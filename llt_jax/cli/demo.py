"""``llt-jax demo``: the built-in scenario, its LLT matrix, the best route and a picture."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .common import add_precision, positive, summary_line

__all__ = ["add_parser", "run", "run_demo"]


def add_parser(subparsers):
    """Add the ``demo`` subcommand; returns its parser."""
    q = subparsers.add_parser("demo", help="built-in scenario: summary and a PNG")
    q.add_argument("--range", type=positive, default=800.0, help="transmission range, m")
    q.add_argument("--horizon", type=positive, default=3600.0, help="s (default 3600)")
    add_precision(q)
    q.add_argument("--n", type=int, default=300, help="UAVs (default 300)")
    q.add_argument("--seed", type=int, default=7)
    q.add_argument("--png", default="llt_demo.png", help="output picture (default llt_demo.png)")
    q.set_defaults(func=run)
    return q


def run(args) -> int:
    """Run ``llt-jax demo``; returns the exit status (0)."""
    run_demo(n=args.n, seed=args.seed, comm_range=args.range, horizon=args.horizon,
             png=Path(args.png))
    return 0


def run_demo(n: int = 300, seed: int = 7, comm_range: float = 800.0, horizon: float = 3600.0,
             png: Path = Path("llt_demo.png")) -> np.ndarray:
    """Run the built-in scenario: print the summary and write the PNG; returns the matrix."""
    if n < 2:
        raise ValueError(f"--n: expected at least 2 UAVs, got {n}")
    from ..lifetimes import lifetime_matrix
    from ..plotting import plot_swarm
    from ..scenarios import standard_swarm

    swarm = standard_swarm(n, key=seed, comm_range=comm_range)
    lifetime_matrix(swarm, comm_range, horizon).block_until_ready()   # compile
    start = time.perf_counter()
    llt = lifetime_matrix(swarm, comm_range, horizon)
    llt.block_until_ready()
    seconds = time.perf_counter() - start
    print(f"demo swarm: {n} UAVs (seed {seed}), range {comm_range:g} m, horizon {horizon:g} s")
    print(summary_line(llt, seconds))
    route = _demo_route(swarm, np.asarray(llt))
    plot_swarm(swarm, llt, png, route=route)
    print(f"wrote {png}")
    return np.asarray(llt)


def _demo_route(swarm, llt):
    """Best route between the two UAVs farthest apart, with its lifetime against the
    shortest-hop route's."""
    from ..routing import paths as routes

    p = np.asarray(swarm.position)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    src, dst = np.unravel_index(np.argmax(d), d.shape)
    route, life = routes.widest_route(llt, int(src), int(dst))
    if len(route) == 0:
        print(f"no route between UAVs {src} and {dst}")
        return None
    hops = routes.fewest_hop_route(llt, int(src), int(dst))
    hop_life = routes.route_lifetime(hops, llt)
    print(f"best route {src} -> {dst}: {len(route) - 1} hops, lifetime {life:.3f} s; "
          f"shortest-hop route: {len(hops) - 1} hops, lifetime {hop_life:.3f} s")
    return route
