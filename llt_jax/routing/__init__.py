"""Max-min routes on link lifetimes: checks, the dense all-pairs solver, routes between
given UAVs, and route lifetimes with gradients."""
