"""The certified lifetime engine: candidate pairs, certified bounds, the one pair step,
the lane queue that batches it, and the implicit-function adjoint. Front ends live in
:mod:`llt_jax.lifetimes`."""
