"""Place a loitering relay to keep two diverging UAVs connected, with optax.

UAV A flies west at 12 m/s, UAV B east-north-east at 18 m/s on a gentle turn,
climbing; they start 700 m apart with an 800 m radio range, so their direct
link breaks after 3.5 s. A relay flies counter-clockwise at 20 m/s on a
loiter circle (centre (cx, cy), radius R >= 60 m, starting at the bottom of
the circle). We choose (cx, cy, R) to maximise the lifetime of the best route
A -> B, B_AB = max(LLT_AB, min(LLT_A,relay, LLT_relay,B)), with adam on the
exact gradient (implicit-function JVP of the certified solver, through the
bottleneck link of the best route: a subgradient where the two relay links
tie, which is where the optimum sits). The radius is R = 60 + softplus(rho).

Prints the route lifetime before and after, the exact (certified) value at
the optimum found with its bottleneck link, and a brute-force grid search for
comparison; saves a plot (trajectories, objective per step, link distances).

    python examples/relay_placement.py [--steps 300] [--png PATH]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from llt_jax import Swarm, lifetime_matrix, lifetime_pairs, positions
from llt_jax.plotting import save_figure
from llt_jax import best_route_lifetime, bottleneck_links

RANGE = 800.0      # m
HORIZON = 600.0    # s
R_MIN = 60.0       # m, tightest loiter circle the relay can fly
RELAY_SPEED = 20.0  # m/s
RELAY_ALT = 155.0  # m
PHASE = -math.pi / 2   # relay starts at the bottom of its circle
INITIAL = (150.0, -250.0, 200.0)   # (cx, cy, R), m

# The two end UAVs (engine fields): position, heading, speed, curvature, climb rate.
ENDS = dict(position=[[-350.0, 0.0, 150.0], [350.0, 0.0, 160.0]], heading=[math.pi, 0.35],
            speed=[12.0, 18.0], curvature=[0.0, 1 / 1500.0], climb_rate=[0.0, 0.5])


def relay_swarm(cx, cy, radius) -> Swarm:
    """Swarm [A, B, relay] for a relay loitering CCW on the circle (cx, cy, radius).

    The relay starts at centre + R (cos PHASE, sin PHASE), heading PHASE + pi/2,
    curvature 1/R. Differentiable in (cx, cy, radius).
    """
    cx, cy, radius = (jnp.asarray(x, float) for x in (cx, cy, radius))
    relay = jnp.stack([cx + radius * math.cos(PHASE), cy + radius * math.sin(PHASE),
                       jnp.full_like(cx, RELAY_ALT)])
    e = {k: jnp.asarray(v, float) for k, v in ENDS.items()}
    return Swarm(jnp.concatenate([e["position"], relay[None]], 0),
                 jnp.append(e["heading"], PHASE + math.pi / 2),
                 jnp.append(e["speed"], RELAY_SPEED),
                 jnp.concatenate([e["curvature"], (1.0 / radius)[None]]),
                 jnp.append(e["climb_rate"], 0.0))


def circle(params):
    """(cx, cy, R) from the unconstrained optimiser parameters (cx, cy, rho)."""
    return params[0], params[1], R_MIN + jax.nn.softplus(params[2])


def route_lifetime(cx, cy, radius) -> jax.Array:
    """The objective: lifetime of the best route A -> B, s (certified engine value)."""
    return best_route_lifetime(relay_swarm(cx, cy, radius), RANGE, 0, 1, HORIZON)


class RelayResult(NamedTuple):
    initial: float            # route lifetime at INITIAL, s
    best: tuple               # (cx, cy, R) of the best step, m
    best_value: float         # its route lifetime, s
    history: np.ndarray       # objective per step, s
    path: np.ndarray          # (steps, 3) circle per step


def optimise_relay(steps: int = 300, lr: float = 25.0, initial=INITIAL) -> RelayResult:
    """Maximise the route lifetime over the loiter circle with adam (cosine-decayed rate).

    Args:
      steps: optimiser steps (each one jitted value-and-gradient).
      lr: initial step size, m (adam normalises the gradient).
      initial: starting (cx, cy, R), m.

    Returns:
      :class:`RelayResult`; ``best`` is the best step seen (the objective is
      piecewise smooth with kinks where the two relay links tie).
    """
    rho = math.log(math.expm1(initial[2] - R_MIN))
    params = jnp.array([initial[0], initial[1], rho], float)
    value_grad = jax.jit(jax.value_and_grad(lambda p: route_lifetime(*circle(p))))
    opt = optax.adam(optax.cosine_decay_schedule(lr, steps, alpha=0.02))
    state = opt.init(params)
    history, path = [], []
    for _ in range(steps):
        value, grad = value_grad(params)
        history.append(float(value))
        path.append([float(x) for x in circle(params)])
        updates, state = opt.update(-grad, state, params)     # ascent
        params = optax.apply_updates(params, updates)
    history = np.array(history)
    k = int(np.argmax(history))
    return RelayResult(history[0], tuple(path[k]), float(history[k]), history, np.array(path))


def grid_search(n: int = 41, radii=(60, 100, 150, 200, 250, 300, 400, 600), half: float = 400.0):
    """Brute force over centres on an n x n grid in [-half, half]^2 and the given radii.

    All candidate relays are solved in one ``lifetime_pairs`` call (3 UAVs per
    candidate, the two relay links). Returns ((cx, cy, R), route lifetime s).
    """
    g = np.linspace(-half, half, n)
    cand = np.array(np.meshgrid(g, g, np.asarray(radii, float), indexing="ij")).reshape(3, -1).T
    m = cand.shape[0]
    ends = {k: np.asarray(v, float) for k, v in ENDS.items()}
    rows = {k: np.repeat(v[None], m, 0) for k, v in ends.items()}
    relay_p = np.c_[cand[:, 0] + cand[:, 2] * math.cos(PHASE),
                    cand[:, 1] + cand[:, 2] * math.sin(PHASE), np.full(m, RELAY_ALT)]
    pos = np.concatenate([rows["position"], relay_p[:, None]], 1).reshape(-1, 3)

    def col(name, relay_value):
        return np.c_[rows[name], relay_value].reshape(-1)

    swarm = Swarm.create(pos, col("heading", np.full(m, PHASE + math.pi / 2)),
                         col("speed", np.full(m, RELAY_SPEED)), col("curvature", 1 / cand[:, 2]),
                         col("climb_rate", np.zeros(m)))
    base = 3 * np.arange(m)
    pairs = np.concatenate([np.c_[base, base + 2], np.c_[base + 1, base + 2],
                            np.c_[base, base + 1]])
    llt = np.asarray(lifetime_pairs(swarm, pairs, RANGE, HORIZON)).reshape(3, m)
    route = np.maximum(np.minimum(llt[0], llt[1]), llt[2])
    k = int(np.argmax(route))
    return tuple(float(x) for x in cand[k]), float(route[k])


def plot(res: RelayResult, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.linspace(0.0, max(1.2 * res.best_value, 10.0), 400)
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6))
    for label, c, style in (("initial", INITIAL, ":"), ("optimised", res.best, "-")):
        xyz = np.asarray(positions(relay_swarm(*c), t))
        if label == "optimised":
            for u, name in ((0, "A"), (1, "B")):
                ax[0].plot(xyz[:, u, 0], xyz[:, u, 1], lw=2, label=f"UAV {name}")
        th = np.linspace(0, 2 * np.pi, 200)
        ax[0].plot(c[0] + c[2] * np.cos(th), c[1] + c[2] * np.sin(th), "k" + style, lw=1,
                   label=f"relay circle ({label})")
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("x, m")
    ax[0].set_ylabel("y, m")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"trajectories over {t[-1]:.0f} s")
    ax[1].plot(res.history)
    ax[1].set_xlabel("adam step")
    ax[1].set_ylabel("route lifetime A -> B, s")
    ax[1].set_title("objective (certified value per step)")
    xyz = np.asarray(positions(relay_swarm(*res.best), t))
    for (i, j), name in (((0, 2), "A-relay"), ((1, 2), "B-relay"), ((0, 1), "A-B")):
        ax[2].plot(t, np.linalg.norm(xyz[:, i] - xyz[:, j], axis=1), label=name)
    ax[2].axhline(RANGE, color="k", lw=0.8, ls="--", label="range")
    ax[2].axvline(res.best_value, color="r", lw=0.8, label="route breaks")
    ax[2].set_xlabel("t, s")
    ax[2].set_ylabel("distance, m")
    ax[2].legend(fontsize=8)
    ax[2].set_title("link distances at the optimum")
    save_figure(fig, png)


def main(argv=None) -> None:
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--png", type=Path, default=Path(__file__).with_suffix(".png"))
    args = p.parse_args(argv)

    start = time.perf_counter()
    res = optimise_relay(args.steps)
    t_opt = time.perf_counter() - start
    llt = lifetime_matrix(relay_swarm(*res.best), RANGE, HORIZON)
    exact = float(route_lifetime(*res.best))
    k, l = (int(x) for x in bottleneck_links(llt)[0, 1])
    names = {0: "A", 1: "B", 2: "relay"}
    start = time.perf_counter()
    grid_c, grid_v = grid_search()
    t_grid = time.perf_counter() - start

    print(f"direct link A-B lifetime:          {float(llt[0, 1]):8.3f} s")
    print(f"route lifetime before (initial):   {res.initial:8.3f} s   circle c=({INITIAL[0]:.0f}, "
          f"{INITIAL[1]:.0f}) m, R={INITIAL[2]:.0f} m")
    print(f"route lifetime after {args.steps} adam steps: {res.best_value:8.3f} s   circle "
          f"c=({res.best[0]:.1f}, {res.best[1]:.1f}) m, R={res.best[2]:.1f} m  [{t_opt:.1f} s]")
    print(f"exact value at the optimum found:  {exact:.6f} s (certified solve; bottleneck "
          f"link {names[k]}-{names[l]}; LLT A-relay {float(llt[0, 2]):.6f} s, "
          f"B-relay {float(llt[1, 2]):.6f} s)")
    print(f"grid search (41 x 41 centres x 8 radii): {grid_v:8.3f} s at c=({grid_c[0]:.0f}, "
          f"{grid_c[1]:.0f}) m, R={grid_c[2]:.0f} m  [{t_grid:.1f} s]")
    plot(res, args.png)
    print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
