"""The certified lifetime engine: candidate pairs, certified bounds, the one pair step,
the lane queue that batches it, and the implicit-function adjoint; the defaults and
option checks every front end shares (:mod:`~llt_jax.engine.options`), the solver's UAV
table (:mod:`~llt_jax.engine.table`) and the solve entry points
(:mod:`~llt_jax.engine.solve`). Public front ends live in :mod:`llt_jax.lifetimes`."""
