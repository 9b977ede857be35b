"""llt_jax: exact, certified, differentiable link lifetimes for UAV swarms.

Public surface:

* :class:`Swarm` - per-UAV state (constant-curvature motion), ``Swarm.from_hello``.
* :func:`positions`, :func:`velocities`, :func:`turn_centers` - motion.
* :func:`lifetime_matrix`, :func:`lifetime_links` (COO), :func:`lifetime_pairs`, :func:`pair_lifetime` - link lifetimes.
* :func:`read_swarm`, :func:`write_swarm`, :func:`save_array`, :func:`load_array` - files.
"""

from .swarm import Swarm, parse_state, validate_swarm
from .motion import positions, velocities, turn_centers
from .lifetimes import (DEFAULT_HORIZON, DEFAULT_TOL, lifetime_links, lifetime_matrix,
                        lifetime_pairs,
                        pair_lifetime)

__all__ = ["Swarm", "parse_state", "validate_swarm", "positions", "velocities",
           "turn_centers", "lifetime_matrix", "lifetime_links", "lifetime_pairs", "pair_lifetime",
           "DEFAULT_HORIZON", "DEFAULT_TOL"]
__version__ = "0.1.0"
