"""The benchmark's case file: reading, checking and writing ``cases.json``.

Format (JSON, one object): ``format`` ("llt_bench/1"), ``row`` (the field names of a
UAV row, :data:`llt_bench.exact.ROW`), ``certificate`` (how the answers were proven)
and ``cases``, a list of objects:

* ``id`` (str, ``family/k``), ``family``, ``seed`` (the generator's seed list),
  ``params`` (the family's knobs as drawn);
* ``a``, ``b``: the two UAV rows (floats, exact: the answer is of these numbers);
* ``range`` m, ``horizon`` s;
* ``answer``: ``class`` ("zero", "inf" or "finite"), ``t`` (the LLT as float64: 0.0,
  null for +inf, or the bracket's midpoint), ``lo`` / ``hi`` (decimal strings, the
  certified bracket (lo, hi], finite only), ``margin`` m (inf: d <= r - margin on
  [0, horizon]; zero: d(0) - r), ``depth`` m (finite: the first excursion proven to
  reach r + depth), ``evaluations`` (mpmath distance evaluations used).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mpmath
import numpy as np

from .exact import ROW

FORMAT = "llt_bench/1"
HERE = Path(__file__).resolve().parent
CASES = HERE / "cases.json"
CLASSES = ("zero", "inf", "finite")


def answer_record(ans) -> dict:
    """The JSON form of a :class:`llt_bench.exact.Answer`."""
    out = {"class": ans.cls, "t": None if ans.cls == "inf" else ans.t,
           "margin": float(f"{ans.margin:.6g}"), "depth": float(f"{ans.depth:.6g}"),
           "evaluations": ans.steps}
    if ans.cls == "finite":
        out["lo"], out["hi"] = (mpmath.nstr(x, 25, min_fixed=-1, max_fixed=30)
                                for x in (ans.lo, ans.hi))
    return out


def _width(lo: str, hi: str) -> float:
    """hi - lo of two decimal strings, exactly enough (40 digits)."""
    with mpmath.workdps(40):
        return float(mpmath.mpf(hi) - mpmath.mpf(lo))


def _fail(where: str, what: str):
    raise ValueError(f"{where}: {what}")


def check_case(c, k: int) -> None:
    """Raise ValueError naming case k and the field if ``c`` is not a valid case."""
    where = f"case {k} ({c.get('id', '?') if isinstance(c, dict) else '?'})"
    if not isinstance(c, dict):
        _fail(where, f"expected an object, got {type(c).__name__}")
    for key in ("id", "family", "a", "b", "range", "horizon", "answer"):
        if key not in c:
            _fail(where, f"missing field {key!r}")
    for side in ("a", "b"):
        row = c[side]
        if not (isinstance(row, list) and len(row) == len(ROW)
                and all(isinstance(x, (int, float)) and math.isfinite(x) for x in row)):
            _fail(where, f"{side}: expected {len(ROW)} finite numbers {ROW}, got {row!r}")
        if row[4] < 0:
            _fail(where, f"{side}: speed must be >= 0, got {row[4]}")
        if row[7] > 0 and not 0 < row[8] <= row[7]:
            _fail(where, f"{side}: ellipse axes need 0 < semi_minor <= semi_major, got "
                         f"{row[7]}, {row[8]}")
    if not (isinstance(c["range"], (int, float)) and c["range"] > 0):
        _fail(where, f"range: expected a number > 0 m, got {c['range']!r}")
    if not (isinstance(c["horizon"], (int, float)) and c["horizon"] > 0):
        _fail(where, f"horizon: expected a number > 0 s, got {c['horizon']!r}")
    ans = c["answer"]
    if not isinstance(ans, dict) or ans.get("class") not in CLASSES:
        _fail(where, f"answer.class: expected one of {CLASSES}, got {ans!r}")
    if ans["class"] == "finite":
        for key in ("lo", "hi", "t"):
            if key not in ans:
                _fail(where, f"answer.{key}: missing for a finite answer")
        lo, hi = float(ans["lo"]), float(ans["hi"])      # t: the float64 midpoint
        if not (math.nextafter(lo, -math.inf) <= ans["t"] <= math.nextafter(hi, math.inf)
                and _width(ans["lo"], ans["hi"]) <= 1e-12):
            _fail(where, f"answer.t = {ans['t']} outside (lo, hi] = ({ans['lo']}, "
                         f"{ans['hi']}]")


def load_cases(path=CASES) -> list:
    """The checked list of cases in ``path`` (default: the committed file).

    Raises:
      ValueError: not a case file of this format, or a bad case (named).
    """
    path = Path(path)
    try:
        body = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    if not isinstance(body, dict) or body.get("format") != FORMAT:
        raise ValueError(f"{path}: expected format {FORMAT!r}, got "
                         f"{body.get('format') if isinstance(body, dict) else body!r}")
    if list(body.get("row", [])) != list(ROW):
        raise ValueError(f"{path}: row fields {body.get('row')} differ from {list(ROW)}")
    for k, c in enumerate(body["cases"]):
        check_case(c, k)
    return body["cases"]


def save_cases(path, cases: list, certificate: dict) -> Path:
    """Write the case file atomically (compact JSON, one case per line)."""
    from llt_jax.io.atomic import atomic_write

    lines = ",\n".join(json.dumps(c, separators=(",", ":")) for c in cases)
    head = json.dumps({"format": FORMAT, "row": list(ROW), "certificate": certificate})
    text = head[:-1] + ', "cases": [\n' + lines + "\n]}\n"
    path = Path(path)
    atomic_write(path, text.encode())
    return path


def arrays(cases: list):
    """(A, B, r, H, t, cls): rows (P, 10), ranges (P,), horizons (P,), exact lifetimes
    (P,) float64 with +inf, classes (P,) as strings."""
    a = np.array([c["a"] for c in cases], float).reshape(-1, len(ROW))
    b = np.array([c["b"] for c in cases], float).reshape(-1, len(ROW))
    r = np.array([c["range"] for c in cases], float)
    h = np.array([c["horizon"] for c in cases], float)
    t = np.array([math.inf if c["answer"]["t"] is None else c["answer"]["t"]
                  for c in cases], float)
    cls = np.array([c["answer"]["class"] for c in cases])
    return a, b, r, h, t, cls
