"""The experiments built on the engine: the route-maintenance study (``study*``:
options, views of the truth, tick batching, routes, records, replicates, report) and
the LLT recomputation at trajectory changes (``recompute``)."""
