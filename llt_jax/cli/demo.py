"""``llt-jax demo``: the built-in scenario, its LLT, the best route and a picture.

The picture's folder, its ``.png`` suffix and matplotlib are checked before any work.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from ..engine.options import DEFAULT_HORIZON
from .common import (add_precision, at_least, output_path, positive, progress, setup_jax,
                     solve_links, summary_line)

__all__ = ["add_parser", "run", "run_demo"]


def add_parser(subparsers):
    """Add the ``demo`` subcommand; returns its parser."""
    q = subparsers.add_parser("demo", help="built-in scenario: summary and a PNG")
    q.add_argument("--range", type=positive, default=800.0, help="transmission range, m")
    q.add_argument("--horizon", type=positive, default=DEFAULT_HORIZON,
                   help=f"s (default {DEFAULT_HORIZON:g})")
    add_precision(q)
    q.add_argument("--n", type=at_least(2, "UAVs"), default=300, help="UAVs (default 300)")
    q.add_argument("--seed", type=int, default=7)
    q.add_argument("--png", default="llt_demo.png", help="output picture (default llt_demo.png)")
    q.set_defaults(func=run)
    return q


def run(args) -> int:
    """Run ``llt-jax demo``; returns the exit status (0)."""
    run_demo(n=args.n, seed=args.seed, comm_range=args.range, horizon=args.horizon,
             png=args.png, precision=args.precision)
    return 0


def run_demo(n: int = 300, seed: int = 7, comm_range: float = 800.0,
             horizon: float = DEFAULT_HORIZON, png="llt_demo.png",
             precision: str = "float64") -> np.ndarray:
    """Run the built-in scenario: print the summary and write the PNG; returns the matrix.

    Raises:
      ValueError: fewer than 2 UAVs, a PNG path without ``.png`` or whose folder is
        missing, or no matplotlib, before anything is computed.
    """
    if n < 2:
        raise ValueError(f"--n: expected at least 2 UAVs, got {n}")
    png = output_path(str(png), "--png", (".png",))
    if importlib.util.find_spec("matplotlib") is None:
        raise ValueError("--png: the demo picture needs matplotlib: pip install "
                         "'llt_jax[plot]'")
    from ..io.swarm_csv import SwarmFile

    with progress("demo") as stage:
        setup_jax(precision)
        from ..plotting import plot_swarm
        from ..scenarios import standard_swarm

        stage(f"solving {n} UAVs")
        swarm = standard_swarm(n, key=seed, comm_range=comm_range)
        parsed = SwarmFile(swarm, tuple(str(k) for k in range(n)), None)
        clock, _, life, llt = solve_links(parsed, comm_range, horizon, dense=True)
        print(f"demo swarm: {n} UAVs (seed {seed}), range {comm_range:g} m, horizon "
              f"{horizon:g} s")
        print(summary_line(n, life, clock))
        stage("routes")
        routes = _demo_routes(swarm, llt, parsed.ids)
        stage("drawing")
        plot_swarm(swarm, llt, Path(png), routes=routes, ids=parsed.ids, horizon=horizon,
                   title=f"{n} UAVs, seed {seed}, range {comm_range:g} m: links by lifetime, "
                         f"tracks 60 s ahead")
    print(f"wrote {png}")
    return llt


def _demo_routes(swarm, llt, ids):
    """Best (max-min) route between the two UAVs farthest apart and the fewest-hop route,
    printed with their lifetimes; returns them as drawings (none if unconnected)."""
    from ..plotting import RouteDrawing
    from ..routing.paths import fewest_hop_route, route_lifetime, widest_route

    p = np.asarray(swarm.position)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    src, dst = (int(k) for k in np.unravel_index(np.argmax(d), d.shape))
    route, life = widest_route(llt, src, dst)
    if len(route) == 0:
        print(f"no route between UAVs {ids[src]} and {ids[dst]}")
        return []
    hops = fewest_hop_route(llt, src, dst)
    hop_life = route_lifetime(hops, llt)
    print(f"best route {ids[src]} -> {ids[dst]}: {len(route) - 1} hops, lifetime "
          f"{life:.3f} s; shortest-hop route: {len(hops) - 1} hops, lifetime {hop_life:.3f} s")
    return [RouteDrawing(route, f"best route: {len(route) - 1} hops, lives {life:.1f} s"),
            RouteDrawing(hops, f"fewest hops: {len(hops) - 1} hops, lives {hop_life:.1f} s")]
