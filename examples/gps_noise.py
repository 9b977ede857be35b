"""How much do GPS errors blur a swarm's link lifetimes? Linearised vs Monte Carlo.

A standard random swarm (80 UAVs, 800 m range, about 10 neighbours each).
Every UAV's reported state is perturbed by independent Gaussian errors: GPS
position (sigma per axis), speed and heading. For every linked pair we compare

* the linearised standard deviation of its LLT, from the exact gradient
  (implicit-function JVP): Var ~= sum_u,f (sigma_f dLLT/df_u)^2;
* a Monte-Carlo estimate: ``n`` noisy swarms drawn with ``jax.vmap``, solved
  in batched engine calls, sample standard deviation of the lifetimes.

They agree to first order in sigma. Where they do not, the lifetime is not
smooth at the scale of the noise: a grazing crossing (large dLLT/dr =
1/d'(t*)), a shallow excursion beyond the range that the noise can remove, or
a near miss before t* that the noise can turn into an earlier break. Two noise
levels are run: a small one (agreement) and a realistic GPS one.

    python examples/gps_noise.py [--n 80] [--samples 300] [--png PATH]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np

from llt_jax.plotting import save_figure
from llt_jax.scenarios import standard_swarm
from llt_jax.sensitivity import lifetime_uncertainty

RANGE, HORIZON = 800.0, 600.0
LEVELS = {   # name: (position m, speed m/s, heading rad)
    "small (0.1 m, 0.01 m/s, 0.1 mrad)": (0.1, 0.01, 1e-4),
    "GPS (3 m, 0.3 m/s, 10 mrad)": (3.0, 0.3, 1e-2),
}


def study(n: int = 80, samples: int = 300, seed: int = 0):
    """Run both noise levels; returns {level: (LifetimeUncertainty, seconds)}."""
    swarm = standard_swarm(n, key=seed, comm_range=RANGE)
    out = {}
    for k, (name, (ps, vs, hs)) in enumerate(LEVELS.items()):
        start = time.perf_counter()
        u = lifetime_uncertainty(swarm, RANGE, HORIZON, position_sigma=ps, speed_sigma=vs,
                                 heading_sigma=hs,
                                 n_samples=samples, key=seed + k)
        u = jax.tree_util.tree_map(np.asarray, u)
        out[name] = (u, time.perf_counter() - start)
    return out


def summary(u, samples: int) -> dict:
    """Agreement statistics over pairs that break within the horizon in every sample."""
    full = (u.mc_count == samples) & (u.linear_std > 0)
    ratio = u.mc_std[full] / u.linear_std[full]
    return dict(pairs=int(len(u.lifetime)), compared=int(full.sum()),
                median_ratio=float(np.median(ratio)),
                within_10=float(np.mean(np.abs(ratio - 1) <= 0.10)),
                within_25=float(np.mean(np.abs(ratio - 1) <= 0.25)),
                median_std=float(np.median(u.linear_std[full])),
                worst=float(ratio.max()) if ratio.size else float("nan"))


def plot(results, samples: int, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, len(results) + 1, figsize=(5 * (len(results) + 1), 4.4))
    for a, (name, (u, _)) in zip(ax, results.items()):
        full = (u.mc_count == samples) & (u.linear_std > 0)
        x, y = u.linear_std[full], u.mc_std[full]
        graze = np.abs(u.range_gradient[full])
        sc = a.scatter(x, y, c=np.log10(graze + 1e-3), s=9, cmap="viridis")
        lo, hi = min(x.min(), y.min()), max(x.max(), y.max())
        line = np.geomspace(lo, hi, 10)
        a.plot(line, line, "k-", lw=0.8)
        a.fill_between(line, 0.9 * line, 1.1 * line, color="k", alpha=0.12, label="+-10 %")
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlabel("linearised std of LLT, s")
        a.set_ylabel(f"Monte-Carlo std ({samples} samples), s")
        a.set_title(name, fontsize=10)
        a.legend(fontsize=8, loc="upper left")
        fig.colorbar(sc, ax=a, label="log10 |dLLT/dr| (s/m) = -log10 d'(t*)")
    last = ax[-1]
    bins = np.linspace(-0.2, 1.8, 81)
    for name, (u, _) in results.items():
        full = (u.mc_count == samples) & (u.linear_std > 0)
        last.hist(np.log10(u.mc_std[full] / u.linear_std[full]), bins=bins, histtype="step",
                  label=name)
    last.set_yscale("log")
    last.axvline(0, color="k", lw=0.8)
    last.set_xlabel("log10(MC std / linearised std)")
    last.set_ylabel("pairs")
    last.legend(fontsize=8)
    last.set_title("agreement per pair")
    save_figure(fig, png)


def main(argv=None) -> None:
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=80)
    p.add_argument("--samples", type=int, default=300)
    p.add_argument("--png", type=Path, default=Path(__file__).with_suffix(".png"))
    args = p.parse_args(argv)
    results = study(args.n, args.samples)
    print(f"{args.n} UAVs, range {RANGE:.0f} m, horizon {HORIZON:.0f} s, "
          f"{args.samples} Monte-Carlo samples")
    print(f"{'noise level':36s} {'pairs':>5s} {'cmp':>5s} {'med std s':>9s} "
          f"{'MC/lin':>7s} {'<=10%':>6s} {'<=25%':>6s} {'worst':>7s} {'time s':>6s}")
    for name, (u, secs) in results.items():
        s = summary(u, args.samples)
        print(f"{name:36s} {s['pairs']:5d} {s['compared']:5d} {s['median_std']:9.4f} "
              f"{s['median_ratio']:7.3f} {s['within_10']:6.1%} {s['within_25']:6.1%} "
              f"{s['worst']:7.1f} {secs:6.1f}")
    u = results[list(LEVELS)[-1]][0]
    full = (u.mc_count == args.samples) & (u.linear_std > 0)
    ratio = np.where(full, u.mc_std / np.where(u.linear_std > 0, u.linear_std, 1), np.nan)
    worst = np.argsort(-np.nan_to_num(ratio, nan=-1))[:3]
    print("largest MC/linearised ratios at GPS noise (pair, LLT s, lin std s, MC std s, "
          "MC mean s, dLLT/dr s/m):")
    for k in worst:
        i, j = u.pairs[k]
        print(f"  ({i:2d},{j:2d})  {u.lifetime[k]:8.2f}  {u.linear_std[k]:7.3f}  "
              f"{u.mc_std[k]:7.3f}  {u.mc_mean[k]:8.2f}  {u.range_gradient[k]:7.3f}")
    plot(results, args.samples, args.png)
    print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
