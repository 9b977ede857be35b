"""A route study's records as a named table (:func:`llt_jax.route_study`), and the table
written to CSV or JSON (atomically, :mod:`llt_jax.io.atomic`).

One row per route used, the columns of :data:`RECORD_FIELDS` (name, unit, meaning).
The CSV has that header and one line per record (``route`` as UAV ids joined by ``-``;
``inf`` and ``nan`` as written by Python; booleans as 0 / 1). The JSON object holds
``fields`` (name: meaning), ``records`` (a list of row objects, +inf predictions as the
string ``"inf"``, NaN as null), ``flows`` (per flow: source, destination, the time no
route existed, the route searches of each policy) and the study's window and options.
Nodes (``source``, ``destination``, ``route``) are the plan's UAV rows; with ``ids`` (a
trace's, :func:`llt_jax.read_trace_file`) other than 0..N-1, the ids sidecar
``<file>.ids.csv`` (``node,id``, :mod:`llt_jax.io.sidecars`) maps every row to its id, as
for every other file llt_jax writes.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

__all__ = ["RECORD_FIELDS", "study_records", "write_records", "RECORD_SUFFIXES"]

#: (column, unit, meaning) of a record row.
RECORD_FIELDS = (
    ("policy", "", "routing policy (llt, let, hops, oracle, oracle_instant)"),
    ("flow", "", "row of the study's flows"),
    ("source", "", "UAV row the flow starts at"),
    ("destination", "", "UAV row the flow ends at"),
    ("time", "s", "when the route was picked (a Hello tick, or a trajectory change for an "
                  "on_change switch; any instant for oracle_instant)"),
    ("route", "", "UAV rows from source to destination"),
    ("hops", "", "links on the route"),
    ("predicted", "s", "predicted lifetime at selection (NaN for hops, inf beyond the "
                       "horizon; the true one for the oracles)"),
    ("actual", "s", "from selection to the first true break on the route (0: a link was "
                    "already down), or to t_end when censored"),
    ("censored", "", "the route was still up at t_end"),
    ("used", "s", "how long the flow used the route (= actual unless switched)"),
    ("switched", "", "replaced before it broke (reroute on_change)"),
    ("bound", "s", "paired bound: the true max-min route lifetime at the same instant (the "
                   "oracle's choice then), censored at t_end; actual <= bound"),
)
#: Suffixes :func:`write_records` knows.
RECORD_SUFFIXES = (".csv", ".json")


def study_records(study) -> dict:
    """The records of a :class:`llt_jax.RouteStudy` as ``{column: (R,) array}`` in the
    order of :data:`RECORD_FIELDS` (``route``: a list of int arrays of UAV rows)."""
    flows = np.asarray(study.flows)
    return {
        "policy": np.asarray(study.policy), "flow": np.asarray(study.flow),
        "source": flows[study.flow, 0], "destination": flows[study.flow, 1],
        "time": np.asarray(study.time),
        "route": [r[:h + 1] for r, h in zip(np.asarray(study.routes), study.hops)],
        "hops": np.asarray(study.hops), "predicted": np.asarray(study.predicted),
        "actual": np.asarray(study.actual), "censored": np.asarray(study.censored),
        "used": np.asarray(study.used), "switched": np.asarray(study.switched),
        "bound": np.asarray(study.bound)}


def _json_number(x: float):
    if math.isnan(x):
        return None
    return "inf" if math.isinf(x) else x


def _csv_text(cols: dict) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow([name for name, _, _ in RECORD_FIELDS])
    for q in range(len(cols["policy"])):
        row = []
        for name, _, _ in RECORD_FIELDS:
            v = cols[name][q]
            if name == "route":
                row.append("-".join(str(int(x)) for x in v))
            elif isinstance(v, (bool, np.bool_)):
                row.append(int(v))
            elif isinstance(v, (float, np.floating)):
                row.append(repr(float(v)))
            else:
                row.append(str(v))
        w.writerow(row)
    return out.getvalue()


def _json_text(study, cols: dict) -> str:
    records = []
    for q in range(len(cols["policy"])):
        row = {}
        for name, _, _ in RECORD_FIELDS:
            v = cols[name][q]
            if name == "route":
                row[name] = [int(x) for x in v]
            elif isinstance(v, (bool, np.bool_)):
                row[name] = bool(v)
            elif isinstance(v, (float, np.floating)):
                row[name] = _json_number(float(v))
            elif isinstance(v, (np.integer, int)):
                row[name] = int(v)
            else:
                row[name] = str(v)
        records.append(row)
    flows = [{"flow": f, "source": int(s), "destination": int(d),
              "no_route": float(study.no_route[f]),
              "searches": {p: int(study.searches[k, f]) for k, p in enumerate(study.policies)}}
             for f, (s, d) in enumerate(np.asarray(study.flows))]
    body = {"fields": {name: (f"{doc} ({unit})" if unit else doc)
                       for name, unit, doc in RECORD_FIELDS},
            "flow_fields": {"no_route": "time no route truly existed for the flow (s)",
                            "searches": "route searches per policy: decisions made without "
                                        "a route in use"},
            "t_start": study.t_start, "t_end": study.t_end,
            "hello_interval": study.hello_interval, "reroute": study.reroute,
            "n_uavs": study.n_uavs, "policies": list(study.policies),
            "records": records, "flows": flows}
    return json.dumps(body, allow_nan=False)


def write_records(study, path, *, ids=None) -> Path:
    """Write the records of a :class:`llt_jax.RouteStudy` to ``path`` (``.csv`` or
    ``.json``, module doc) atomically; returns the path.

    Args:
      study: the study.
      path: the output.
      ids: (N,) the UAV ids of the plan's rows (a trace's); other than 0..N-1 they go to
        the ids sidecar of ``path`` (module doc).

    Raises:
      ValueError: another suffix, a folder that does not exist, bad ids, or an ids
        sidecar that is not this file's own, naming the path.
    """
    from ..io.atomic import atomic_write
    from ..io.sidecars import claim_ids_sidecar
    from ..io.trace_write import native_ids

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in RECORD_SUFFIXES:
        raise ValueError(f"{path}: expected a records file ending {' or '.join(RECORD_SUFFIXES)}")
    write_side = claim_ids_sidecar(path, native_ids(ids, study.n_uavs, "records")[1])
    cols = study_records(study)
    text = _csv_text(cols) if suffix == ".csv" else _json_text(study, cols)
    write_side()     # the rows' ids first: a records file never stands without its map
    atomic_write(path, text.encode())
    return path
