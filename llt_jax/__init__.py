"""llt_jax: exact, certified, differentiable link lifetimes for UAV swarms.

The public surface is flat: every name below is ``llt_jax.<name>``. Submodules load
on first use (so ``import llt_jax`` and the command line start without importing
JAX); ``from llt_jax import X`` and static type checkers see the same names.

* State and motion: :class:`Swarm`, :func:`positions`, :func:`velocities`,
  :func:`turn_centers`, :func:`advance_swarm`.
* Link lifetimes: :func:`lifetime_matrix`, :func:`lifetime_links` (COO),
  :func:`lifetime_pairs`, :func:`pair_lifetime`, :func:`linked_pairs`,
  :func:`lifetime_pairs_sharded` (multi-device), :func:`lifetime_links_distributed`
  (multi-process, ``jax.distributed``).
* Routes: :func:`route_lifetimes`, :func:`widest_route`, :func:`widest_routes_from`,
  :func:`fewest_hop_route`, :func:`route_lifetime`, and the differentiable forms.
* Plans and mobility: :class:`Plan`, :func:`smooth_turn_plan`, :func:`plan_positions`,
  :func:`plan_state`, :func:`plan_lifetimes` (ground truth), :func:`recompute_lifetimes`.
* Beyond circles: UAVs on ellipses at constant ground speed in the same swarm and the
  same solve (``Swarm.ellipse``, :class:`EllipseAxes`; :func:`ellipse_swarm` from
  :class:`Ellipse` orbits; the series :func:`ellipse_coefficients`,
  :func:`ellipse_position_velocity`, ...) and loiter patterns as plans
  (:func:`circle_orbit`, :func:`racetrack`, :func:`figure_eight`, :func:`ellipse_orbit`).
* Estimation from GPS fixes: :func:`fit_swarm` (least squares over a window, straight
  vs arc tested against the GPS noise), :func:`estimate_swarm` (three fixes).
* Sensitivity: :func:`pair_gradients`, :func:`lifetime_uncertainty`,
  :func:`best_route_lifetime`.
* Files: :func:`read_swarm`, :func:`read_swarm_file` (with ids and per-UAV ranges),
  :func:`write_swarm`, :func:`save_array`, :func:`load_array`; lifetime files with ids:
  :func:`write_matrix`, :func:`write_pairs` (pair lists), :func:`read_lifetimes`;
  mobility traces (BonnMotion, ns-2, CSV) as plans: :func:`read_trace`,
  :func:`read_trace_file`, :func:`write_trace`.
* Compile cache: JAX's persistent compilation cache is on by default (``LLT_JAX_CACHE``
  moves it, empty turns it off; :func:`enable_compile_cache`).
* Link timelines of a plan or trace: :func:`link_intervals` (every up/down interval of
  every pair), :func:`link_statistics` (BonnMotion's link metrics, exact connectivity).
* Route maintenance: :func:`route_study` (how long the routes of LLT, straight-line LET,
  fewest-hop and oracle routing really last), :func:`study_summary`; straight-line link
  expiration times :func:`let_matrix`, :func:`let_pairs`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .cache import enable_compile_cache

__version__ = "0.2.0"

enable_compile_cache()   # JAX's persistent compile cache, unless configured (see llt_jax.cache)

# public name -> the module that defines it
_EXPORTS = {
    "swarm": ["Swarm", "EllipseAxes", "parse_state", "validate_swarm"],
    "motion": ["positions", "velocities", "turn_centers", "advance_swarm"],
    "lifetimes": ["lifetime_matrix", "lifetime_links", "lifetime_pairs", "pair_lifetime",
                  "linked_pairs"],
    "engine.options": ["DEFAULT_HORIZON", "DEFAULT_TOL"],
    "sharding": ["lifetime_pairs_sharded"],
    "distributed": ["lifetime_links_distributed"],
    "status": ["Status", "SolveError"],
    "routing.checks": ["validate_llt"],
    "routing.dense": ["route_lifetimes"],
    "routing.paths": ["widest_route", "fewest_hop_route", "widest_routes_from", "SourceRoutes",
                      "route_from_predecessors", "route_lifetime"],
    "routing.forest": ["RouteForest", "LinkAdjacency", "route_forest", "route_lifetime_between",
                       "route_lifetimes_from", "forest_route"],
    "experiments.study": ["RouteStudy", "route_study", "study_summary"],
    "routing.let": ["let_matrix", "let_pairs"],
    "routing.gradients": ["bottleneck_links", "differentiable_route_lifetimes",
                          "differentiable_route_lifetime"],
    "plans": ["Plan", "plan_positions", "plan_state", "segment_counts", "plan_from_waypoints",
              "plan_from_segments", "plan_waypoints"],
    "mobility": ["SmoothTurn", "smooth_turn_plan"],
    "ground_truth": ["plan_lifetimes"],
    "experiments.recompute": ["Links", "Predictions", "plan_links", "recompute_lifetimes",
                  "recomputation_table", "format_recomputation_table"],
    "estimation": ["estimate_swarm", "fit_swarm", "TrackFit"],
    "sensitivity": ["PairGradients", "pair_gradients", "LifetimeUncertainty",
                    "lifetime_uncertainty", "best_route_lifetime"],
    "io.swarm_csv": ["read_swarm", "read_swarm_file", "SwarmFile", "write_swarm"],
    "io.arrays": ["save_array", "load_array"],
    "io.traces": ["read_trace", "read_trace_file", "write_trace", "TraceFile"],
    "io.links": ["write_matrix", "write_pairs", "read_lifetimes", "LifetimeFile"],
    "cache": ["enable_compile_cache"],
    "intervals": ["LinkIntervals", "link_intervals"],
    "link_stats": ["LinkStatistics", "link_statistics", "format_link_statistics"],
    "mobility_stats": ["MobilityStatistics", "mobility_statistics"],
    "contacts": ["contact_multigraph", "graph_at"],
    "io.contacts": ["ContactPlan", "ion_contact_plan", "write_ion_contact_plan"],
    "scenarios": ["standard_swarm"],
    "ellipse": ["Ellipse", "EllipseSeries", "ellipse_coefficients", "ellipse_terms",
                "ellipse_error_bound", "ellipse_position_velocity", "ellipse_positions",
                "ellipse_state", "ellipse_perimeter", "ellipse_max_curvature", "ellipse_phase",
                "ellipse_swarm", "swarm_orbits", "swarm_terms"],
    "loiter": ["circle_orbit", "racetrack", "figure_eight", "ellipse_orbit", "loiter_period",
               "join_plans"],
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'llt_jax' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value      # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:   # the same names, for type checkers and IDEs
    from .cache import enable_compile_cache  # noqa: F401
    from .ellipse import (Ellipse, EllipseSeries, ellipse_coefficients,  # noqa: F401
                          ellipse_error_bound, ellipse_max_curvature, ellipse_perimeter,
                          ellipse_phase, ellipse_position_velocity, ellipse_positions,
                          ellipse_state, ellipse_swarm, ellipse_terms, swarm_orbits,
                          swarm_terms)
    from .estimation import TrackFit, estimate_swarm, fit_swarm  # noqa: F401
    from .ground_truth import plan_lifetimes  # noqa: F401
    from .io.arrays import load_array, save_array  # noqa: F401
    from .io.links import LifetimeFile, read_lifetimes, write_matrix, write_pairs  # noqa: F401
    from .io.swarm_csv import SwarmFile, read_swarm, read_swarm_file, write_swarm  # noqa: F401
    from .intervals import LinkIntervals, link_intervals  # noqa: F401
    from .io.traces import TraceFile, read_trace, read_trace_file, write_trace  # noqa: F401
    from .link_stats import LinkStatistics, format_link_statistics, link_statistics  # noqa: F401
    from .mobility_stats import MobilityStatistics, mobility_statistics  # noqa: F401
    from .contacts import contact_multigraph, graph_at  # noqa: F401
    from .io.contacts import ContactPlan, ion_contact_plan, write_ion_contact_plan  # noqa: F401
    from .loiter import (circle_orbit, ellipse_orbit, figure_eight, join_plans,  # noqa: F401
                         loiter_period, racetrack)
    from .engine.options import DEFAULT_HORIZON, DEFAULT_TOL  # noqa: F401
    from .lifetimes import (lifetime_links, lifetime_matrix, lifetime_pairs,  # noqa: F401
                            linked_pairs, pair_lifetime)
    from .mobility import SmoothTurn, smooth_turn_plan  # noqa: F401
    from .motion import advance_swarm, positions, turn_centers, velocities  # noqa: F401
    from .plans import (Plan, plan_from_segments, plan_from_waypoints,  # noqa: F401
                        plan_positions, plan_state, plan_waypoints, segment_counts)
    from .experiments.recompute import (Links, Predictions, format_recomputation_table,  # noqa: F401
                            plan_links, recomputation_table, recompute_lifetimes)
    from .routing.checks import validate_llt  # noqa: F401
    from .routing.dense import route_lifetimes  # noqa: F401
    from .routing.forest import (LinkAdjacency, RouteForest, forest_route,  # noqa: F401
                                 route_forest, route_lifetime_between, route_lifetimes_from)
    from .routing.let import let_matrix, let_pairs  # noqa: F401
    from .experiments.study import RouteStudy, route_study, study_summary  # noqa: F401
    from .routing.gradients import (bottleneck_links, differentiable_route_lifetime,  # noqa: F401
                                    differentiable_route_lifetimes)
    from .routing.paths import (SourceRoutes, fewest_hop_route,  # noqa: F401
                                route_from_predecessors, route_lifetime, widest_route,
                                widest_routes_from)
    from .scenarios import standard_swarm  # noqa: F401
    from .sensitivity import (LifetimeUncertainty, PairGradients,  # noqa: F401
                              best_route_lifetime, lifetime_uncertainty, pair_gradients)
    from .sharding import lifetime_pairs_sharded  # noqa: F401
    from .distributed import lifetime_links_distributed  # noqa: F401
    from .status import SolveError, Status  # noqa: F401
    from .swarm import EllipseAxes, Swarm, parse_state, validate_swarm  # noqa: F401
