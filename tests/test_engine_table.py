"""The solver table's choice of Fourier terms K (llt_jax.engine.table.ellipse_terms_of), which
remembers its last answers: a remembered K must be the one the proven series bound gives
for exactly these axes and this tolerance, and a K that is too small must be refused every
time it is asked. No solve here (host NumPy and the series bound only)."""

import numpy as np
import pytest

from llt_jax.ellipse import ellipse_error_bound, position_tol, swarm_orbits, swarm_terms
from llt_jax.engine import table
from llt_jax.scenarios import standard_swarm


def mixed(n=60, key=4):
    return standard_swarm(n, key=key, ellipse_fraction=1 / 3)


def bound_met(swarm, k, tol):
    """The proven position error of K terms on every ellipse row is within the allowed one
    (the bound computed directly, not through swarm_terms or the table)."""
    on = np.asarray(swarm.ellipse.semi_major) > 0
    orbits = swarm_orbits(swarm)
    sub = type(orbits)(*(np.asarray(f)[on] for f in orbits))
    return bool(np.all(ellipse_error_bound(sub, k) <= position_tol(swarm, tol)))


def test_remembered_terms_follow_tol_and_axes():
    table._TERMS_SEEN.clear()
    swarm = mixed()
    loose, tight = table.ellipse_terms_of(swarm, None, 1e-2)[0], \
        table.ellipse_terms_of(swarm, None, 1e-10)[0]
    assert tight > loose                           # a finer tol needs more terms
    for tol, k in ((1e-2, loose), (1e-10, tight)):
        for _ in range(2):                          # asked again: the remembered answer
            assert table.ellipse_terms_of(swarm, None, tol)[0] == k == swarm_terms(swarm, tol)
        assert bound_met(swarm, k, tol) and (k == 8 or not bound_met(swarm, k - 8, tol))
    # thinner axes in a new swarm with otherwise equal fields: a new question
    ax = swarm.ellipse
    row = int(np.flatnonzero(np.asarray(ax.semi_major) > 0)[0])
    thin = swarm._replace(ellipse=ax._replace(
        semi_minor=ax.semi_minor.at[row].set(0.2 * ax.semi_major[row])))
    k_thin = table.ellipse_terms_of(thin, None, 1e-2)[0]
    assert k_thin > loose and bound_met(thin, k_thin, 1e-2)
    assert table.ellipse_terms_of(swarm, None, 1e-2)[0] == loose


def test_too_few_terms_refused_every_time_and_memory_bounded():
    table._TERMS_SEEN.clear()
    swarm = mixed()
    k = swarm_terms(swarm, 1e-2)
    for _ in range(2):
        with pytest.raises(ValueError, match="ellipse_terms: K = 1 terms"):
            table.ellipse_terms_of(swarm, 1, 1e-2)
    assert table.ellipse_terms_of(swarm, k, 1e-2)[0] == k
    for t in np.geomspace(1e-3, 1e-1, 2 * table._TERMS_KEEP):
        table.ellipse_terms_of(swarm, None, float(t))
    assert len(table._TERMS_SEEN) == table._TERMS_KEEP
