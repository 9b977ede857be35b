"""Files: swarm CSV, GPS fixes, arrays, atomic writes (and, in time, traces)."""
