"""Command line: ``llt-jax lifetimes | demo | routes | estimate``.

Errors exit with status 2 and one line on stderr; outputs are written atomically.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

__all__ = ["main", "setup_jax", "summary_line"]


def setup_jax(precision: str = "float64") -> None:
    """Precision for this process, and JAX's persistent compilation cache so repeated
    runs reuse compiled kernels (``LLT_JAX_CACHE`` sets the folder; empty disables)."""
    import jax

    jax.config.update("jax_enable_x64", precision == "float64")
    cache = os.environ.get("LLT_JAX_CACHE", str(Path.home() / ".cache" / "llt_jax" / "xla"))
    if cache:
        try:
            Path(cache).mkdir(parents=True, exist_ok=True)
            jax.config.update("jax_compilation_cache_dir", cache)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        except OSError:
            pass   # a read-only home only costs compile time


def summary_line(llt, seconds: float) -> str:
    """UAVs, linked pairs, shortest and median LLT of a lifetime matrix, and the time taken."""
    import numpy as np

    m = np.asarray(llt)
    n = m.shape[0]
    upper = m[np.triu_indices(n, 1)]
    linked = upper[upper > 0]
    finite = linked[np.isfinite(linked)]
    shortest = f"{finite.min():.3f} s" if finite.size else "none"
    median = f"{np.median(linked):.3f} s" if linked.size else "none"
    return (f"UAVs: {n}  linked pairs: {linked.size}  unbroken within horizon: "
            f"{linked.size - finite.size}  shortest LLT: {shortest}  median LLT: {median}  "
            f"time: {seconds:.3f} s")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _lifetimes(args) -> int:
    from .formats import read_swarm, save_array
    from .lifetimes import lifetime_matrix

    out = Path(args.out)
    if out.suffix.lower() not in (".npy", ".csv"):
        raise ValueError(f"--out: expected a .npy or .csv path, got {args.out!r}")
    swarm = read_swarm(args.swarm)
    start = time.perf_counter()
    llt = lifetime_matrix(swarm, args.range, args.horizon)
    llt.block_until_ready()
    seconds = time.perf_counter() - start
    save_array(out, llt)
    print(summary_line(llt, seconds))
    print(f"wrote {out}")
    return 0


def _demo(args) -> int:
    from .demo import run_demo

    run_demo(n=args.n, seed=args.seed, comm_range=args.range, horizon=args.horizon,
             png=Path(args.png))
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="llt-jax", description="Link lifetimes of UAV swarms.")
    sub = p.add_subparsers(dest="command", required=True)

    def common(q, default_range=None):
        q.add_argument("--range", type=_positive, default=default_range,
                       required=default_range is None, help="transmission range, m")
        q.add_argument("--horizon", type=_positive, default=3600.0, help="s (default 3600)")
        q.add_argument("--precision", choices=("float64", "float32"), default="float64")

    q = sub.add_parser("lifetimes", help="LLT matrix of a swarm CSV")
    q.add_argument("swarm", help="swarm CSV (id,x,y,z,state,cx,cy,radius,speed,heading_deg"
                                 "[,climb_rate])")
    common(q)
    q.add_argument("--out", required=True, help="output .npy (or .csv)")
    q.set_defaults(func=_lifetimes)

    q = sub.add_parser("demo", help="built-in scenario: summary and a PNG")
    common(q, default_range=800.0)
    q.add_argument("--n", type=int, default=300, help="UAVs (default 300)")
    q.add_argument("--seed", type=int, default=7)
    q.add_argument("--png", default="llt_demo.png", help="output picture (default llt_demo.png)")
    q.set_defaults(func=_demo)

    from . import estimate_cli, routes_cli

    estimate_cli.add_parser(sub)
    routes_cli.add_parser(sub)
    sub.choices["routes"].add_argument("--precision", choices=("float64", "float32"),
                                       default="float64")
    return p


def main(argv=None) -> int:
    """Entry point of the ``llt-jax`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    setup_jax(getattr(args, "precision", "float64"))
    try:
        return args.func(args)
    except (ValueError, OSError) as e:
        print(f"llt-jax {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
