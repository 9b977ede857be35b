"""The link-lifetime benchmark (benchmarks/llt_bench): its mpmath reference against closed
forms, the committed case file, the scorer, and llt_jax float64 on the cases.

The engine's test here is the benchmark's target: 0 late, 0 early, 0 wrong class, every
failure a status (NaN), never a number. The fast test runs a few cases of every family
in one call (one compile); the full file is ``slow``.
"""

import json
import math

import mpmath
import numpy as np
import pytest
from llt_bench import cases as bench_cases
from llt_bench import exact, families
from llt_bench import methods as bench_methods
from llt_bench import score as bench_score
from mpmath import mpf


@pytest.fixture(scope="module")
def committed():
    return bench_cases.load_cases()


def _bracket(ans):
    return mpf(str(ans.lo)), mpf(str(ans.hi))


def test_straight_pair_is_the_larger_root_of_its_quadratic():
    a = families.line_row(3.0, -2.0, 100.0, 0.3, 17.0, 1.5)
    b = families.line_row(-40.0, 25.0, 90.0, 2.1, 9.0, -0.5)
    r, horizon = 700.0, 600.0
    ans = exact.certify(a, b, r, horizon)
    with mpmath.workdps(40):
        d = [mpf(a[k]) - mpf(b[k]) for k in range(3)]
        w = [mpf(a[4]) * mpmath.cos(mpf(a[3])) - mpf(b[4]) * mpmath.cos(mpf(b[3])),
             mpf(a[4]) * mpmath.sin(mpf(a[3])) - mpf(b[4]) * mpmath.sin(mpf(b[3])),
             mpf(a[6]) - mpf(b[6])]
        qa = sum(x * x for x in w)
        qb = sum(x * y for x, y in zip(d, w))
        qc = sum(x * x for x in d) - mpf(r) ** 2
        root = (-qb + mpmath.sqrt(qb * qb - qa * qc)) / qa
        lo, hi = ans.lo, ans.hi
        assert ans.cls == "finite" and lo < root <= hi and hi - lo <= mpf("1e-12")
    assert 0 < float(root) < horizon


def test_circle_around_a_hovering_uav_breaks_by_the_climb_alone():
    # centre p + (1/kappa) (-sin h, cos h) = (0, -128) + 128 (0, 1) = (0, 0) exactly
    # (kappa = 2^-7 is exact in binary); the horizontal distance stays 128 m, so
    # d(t)^2 = 128^2 + (0.25 t)^2 = 160^2 at t = 96 / 0.25 = 384 s.
    circling = [0.0, -128.0, 0.0, 0.0, 20.0, 2.0 ** -7, 0.25, 0.0, 0.0, 0.0]
    hovering = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    ans = exact.certify(circling, hovering, 160.0, 1000.0)
    with mpmath.workdps(40):
        assert ans.cls == "finite" and ans.lo < 384 <= ans.hi
    level = list(circling)
    level[6] = 0.0
    calm = exact.certify(level, hovering, 160.0, 1000.0, margin=1.0)
    assert calm.cls == "inf" and calm.margin == 1.0


def test_range_exactly_reached_is_not_linked():
    a = families.line_row(0.0, 0.0, 0.0, 0.0, 0.0)
    b = families.line_row(3.0, 4.0, 0.0, math.atan2(4.0, 3.0), 10.0)     # flying away
    assert exact.certify(a, b, 5.0, 60.0).cls == "zero"
    inside = exact.certify(a, b, math.nextafter(5.0, 6.0), 60.0)
    assert inside.cls == "finite" and inside.lo < mpf("1e-12")


def test_ellipse_track_flies_the_arc_length_at_speed_along_its_heading():
    row = families.ellipse_row(10.0, -20.0, 50.0, 300.0, 120.0, 0.4, 1.0, -1, 20.0)
    a, b = mpf(300), mpf(120)
    with mpmath.workdps(40):
        track = exact._Track(row)
        t = mpf("7.3")
        e = track.anomaly(t)

        def w(x):
            return mpmath.sqrt((a * mpmath.sin(x)) ** 2 + (b * mpmath.cos(x)) ** 2)

        flown = mpmath.quad(w, [e, track.e0])      # clockwise: E decreases
        assert abs(flown - 20 * t) < mpf("1e-20")
        perimeter = 4 * a * mpmath.ellipe(1 - (b / a) ** 2)
        assert abs(track.table[-1] - perimeter) < mpf("1e-25")
        dx, dy, z, vx, vy = track.at(t)
        assert abs(mpmath.hypot(vx, vy) - 20) < mpf("1e-25") and z == 50
        # leaving along the row's heading (the flight direction, CW here)
        dx, dy, _, _, _ = track.at(mpf("1e-6"))
        assert abs(mpmath.atan2(dy, dx) - mpf(row[3])) < mpf("1e-6")
    assert exact._ellipse_quadrature_bound(300.0, 120.0) < 1e-30


def test_committed_file_meets_the_targets(committed):
    fam = {c["family"] for c in committed}
    assert len(committed) >= 2000 and len(fam) >= 10
    for c in committed:
        ans = c["answer"]
        margin = families.FAMILIES[c["family"]][2]
        if ans["class"] == "finite":
            assert ans["depth"] >= families.MIN_DEPTH, c["id"]
        elif ans["class"] == "inf":
            assert ans["margin"] >= margin, c["id"]
    counts = {k: sum(c["answer"]["class"] == k for c in committed) for k in bench_cases.CLASSES}
    assert min(counts.values()) >= 20, counts


def test_a_sample_of_committed_answers_recertifies(committed):
    picked = []
    for cls in bench_cases.CLASSES:      # two cheap cases of each class, from two families
        used = set()
        for c in committed:
            if (c["answer"]["class"] == cls and c["answer"]["evaluations"] <= 40
                    and c["family"] not in used and len(used) < 2):
                used.add(c["family"])
                picked.append(c)
    assert len(picked) == 6
    for c in picked:
        margin = families.FAMILIES[c["family"]][2]
        again = bench_cases.answer_record(exact.certify(c["a"], c["b"], c["range"],
                                                        c["horizon"], margin=margin))
        assert again == c["answer"], c["id"]


def test_bad_case_file_names_the_case_and_field(tmp_path, committed):
    body = {"format": bench_cases.FORMAT, "row": list(exact.ROW), "cases": [committed[0]]}
    bad = json.loads(json.dumps(body))
    bad["cases"][0]["b"] = bad["cases"][0]["b"][:9]
    path = tmp_path / "cases.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=r"case 0 .*b: expected 10 finite numbers"):
        bench_cases.load_cases(path)
    body["format"] = "other/1"
    path.write_text(json.dumps(body))
    with pytest.raises(ValueError, match="expected format"):
        bench_cases.load_cases(path)


def test_outcomes_sort_late_early_class_and_failed():
    exact_t = np.array([10.0, 10.0, 10.0, 10.0, np.inf, 0.0, 10.0, 10.0])
    cls = np.array(["finite"] * 4 + ["inf", "zero", "finite", "finite"])
    got = np.array([10.0 + 5e-7, 11.0, 9.0, np.inf, 3.0, 0.0, np.nan, 10.0])
    failed = np.array([False] * 7 + [True])
    assert list(bench_score.outcomes(got, failed, exact_t, cls)) == [
        "exact", "late", "early", "class", "class", "exact", "failed", "failed"]


def test_straight_line_let_is_exact_on_straight_pairs(committed):
    # LET's closed form (another reference) agrees with the mpmath stepper on every
    # straight/straight pair
    straight = [c for c in committed if c["family"] == "straight"]
    a, b, r, h, t, cls = bench_cases.arrays(straight)
    got, failed = bench_methods.straight_let(a, b, r, h)
    assert set(bench_score.outcomes(got, failed, t, cls)) == {"exact"}


def _engine_outcomes(subset, pad):
    a, b, r, h, t, cls = bench_cases.arrays(subset)
    got, failed = bench_methods.llt_jax_method("float64", pad=pad, split_ellipses=False)(
        a, b, r, h)
    assert np.all(np.isnan(got[failed])), "a failed pair must be NaN, never a number"
    return bench_score.outcomes(got, failed, t, cls)


def test_llt_jax_float64_on_a_few_cases_of_every_family(committed):
    subset, seen = [], {}
    for c in committed:
        if seen.get(c["family"], 0) < 4:
            seen[c["family"]] = seen.get(c["family"], 0) + 1
            subset.append(c)
    o = _engine_outcomes(subset, pad=64)
    assert not {"late", "early", "class"} & set(o), [
        (c["id"], k) for c, k in zip(subset, o) if k != "exact"]


@pytest.mark.slow
def test_llt_jax_float64_on_every_committed_case(committed):
    o = _engine_outcomes(committed, pad=bench_methods.PAD)
    assert not {"late", "early", "class"} & set(o), [
        (c["id"], k) for c, k in zip(committed, o) if k not in ("exact", "failed")]


def test_generator_redraws_committed_cases_from_their_seeds(committed):
    from llt_bench import generate

    names = list(families.FAMILIES)
    for name in ("straight", "boundary", "first_turn"):
        c = next(c for c in committed if c["family"] == name)
        k = int(c["id"].split("/")[1])
        again, _, _ = generate.one_case((names.index(name), name, k))
        assert again == c, c["id"]
