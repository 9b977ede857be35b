"""llt_jax: exact, certified, differentiable link lifetimes for UAV swarms.

Public surface:

* :class:`Swarm` - per-UAV state (constant-curvature motion), ``Swarm.from_hello``.
* :func:`positions`, :func:`velocities`, :func:`turn_centers` - motion.
* :func:`lifetime_matrix`, :func:`lifetime_links` (COO), :func:`lifetime_pairs`,
  :func:`pair_lifetime`, :func:`linked_pairs`, :func:`lifetime_pairs_sharded` (multi-device)
  - link lifetimes.
* :func:`route_lifetimes`, :func:`widest_route`, :func:`widest_routes_from`,
  :func:`route_lifetime` - max-min routes.
* :func:`smooth_turn_plan`, :func:`plan_lifetimes`, :func:`recompute_lifetimes` -
  smooth-turn mobility, ground truth along plans, recomputation at changes.
* :func:`estimate_swarm` - trajectories from three GPS fixes.
* :func:`pair_gradients`, :func:`lifetime_uncertainty`,
  :func:`differentiable_route_lifetimes` - sensitivity studies (gradients flow
  through :func:`lifetime_matrix` and friends by a custom JVP).
* :func:`read_swarm`, :func:`write_swarm`, :func:`save_array`, :func:`load_array` - files.
"""

from .estimation import estimate_swarm
from .formats import load_array, read_swarm, save_array, write_swarm
from .lifetimes import (DEFAULT_HORIZON, DEFAULT_TOL, lifetime_links, lifetime_matrix,
                        lifetime_pairs, linked_pairs, pair_lifetime)
from .mobility import (Plan, SmoothTurn, advance_swarm, plan_positions, plan_state,
                       segment_counts, smooth_turn_plan)
from .motion import positions, turn_centers, velocities
from .plan_lifetimes import plan_lifetimes
from .recompute import (Links, Predictions, format_recomputation_table, plan_links,
                        recompute_lifetimes, recomputation_table)
from .routes import (SourceRoutes, fewest_hop_route, route_from_predecessors, route_lifetime,
                     route_lifetimes, validate_llt, widest_route, widest_routes_from)
from .scenarios import standard_swarm
from .sensitivity import (LifetimeUncertainty, PairGradients, best_route_lifetime,
                          bottleneck_links, differentiable_route_lifetime,
                          differentiable_route_lifetimes, lifetime_uncertainty, pair_gradients)
from .sharding import lifetime_pairs_sharded
from .swarm import Swarm, parse_state, validate_swarm

__all__ = [
    "Swarm", "parse_state", "validate_swarm",
    "positions", "velocities", "turn_centers",
    "lifetime_matrix", "lifetime_links", "lifetime_pairs", "pair_lifetime", "linked_pairs",
    "lifetime_pairs_sharded",
    "DEFAULT_HORIZON", "DEFAULT_TOL",
    "route_lifetimes", "widest_route", "fewest_hop_route", "widest_routes_from", "SourceRoutes",
    "route_from_predecessors", "route_lifetime", "validate_llt",
    "read_swarm", "write_swarm", "save_array", "load_array",
    "standard_swarm",
    "SmoothTurn", "Plan", "smooth_turn_plan", "plan_positions", "plan_state", "advance_swarm",
    "segment_counts", "plan_lifetimes",
    "Links", "Predictions", "plan_links", "recompute_lifetimes", "recomputation_table",
    "format_recomputation_table",
    "estimate_swarm",
    "PairGradients", "pair_gradients", "LifetimeUncertainty", "lifetime_uncertainty",
    "bottleneck_links", "differentiable_route_lifetimes", "differentiable_route_lifetime",
    "best_route_lifetime",
]
__version__ = "0.1.0"
