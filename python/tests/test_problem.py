"""fotune.Problem: evaluating points of a tuning problem for an optimiser written in Python."""
import csv

import numpy as np
import pytest

from conftest import PAPER_CASE, PAPER_GAINS, PAPER_SPACE, run_cli

T = 2.0


@pytest.fixture
def problem(fotune, paper):
    case, gains = paper
    return fotune.Problem(case, gains, str(PAPER_SPACE), conditions="ab,bb", T=T)


def points(problem, count, seed=7):
    lower, upper = problem.bounds
    rng = np.random.default_rng(seed)
    return lower + (upper - lower) * rng.random((count, problem.dimension))


def same(a, b):
    """Every number of two evaluation dicts compared with == (every metric, margin, part)."""
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            assert a[key].keys() == b[key].keys(), key
            for name in a[key]:
                va, vb = a[key][name], b[key][name]
                assert va == vb or (np.isnan(va) and np.isnan(vb)), (key, name, va, vb)
        else:
            assert a[key] == b[key], (key, a[key], b[key])


def test_bounds_labels_and_dimension(problem):
    lower, upper = problem.bounds
    assert problem.dimension == len(problem.labels) == lower.size == upper.size == 19
    assert problem.labels[:4] == ["c[0]", "c[1]", "c[2]", "observer_poles.real[0]"]
    assert problem.labels[-1] == "b01"
    assert np.all(lower < upper)
    # c is log-scaled over [0.5, 20]: its coordinate is ln c.
    assert lower[0] == np.log(0.5) and upper[0] == np.log(20.0)


def test_evaluate_many_row_by_row_equals_evaluate_bit_for_bit(problem):
    X = points(problem, 32)
    many = problem.evaluate_many(X, batch=False)
    assert len(many) == 32
    for row, e in zip(X, many):
        single = problem.evaluate(row)
        same(e, single)
        assert not e["batched"]
        assert e["x"] == list(row)
        assert list(e["margins"]) == ["ab1", "ab2", "ab3", "bb1", "bb2", "bb3"]
        assert "ise" in e["metrics"] and "tv_u" in e["metrics"]


def test_evaluate_many_batched_is_the_same_at_one_and_two_threads(fotune, paper, problem):
    case, gains = paper
    X = points(problem, 32, seed=11)
    one = fotune.Problem(case, gains, str(PAPER_SPACE), T=T, threads=1).evaluate_many(X)
    two = fotune.Problem(case, gains, str(PAPER_SPACE), T=T, threads=2).evaluate_many(X)
    for a, b in zip(one, two):
        same(a, b)
        assert a["batched"]  # four passes of 8
    # Each row row-by-row at 1 and 2 threads: evaluate's bits.
    r1 = fotune.Problem(case, gains, str(PAPER_SPACE), T=T, threads=1).evaluate_many(X, batch=False)
    r2 = fotune.Problem(case, gains, str(PAPER_SPACE), T=T, threads=2).evaluate_many(X, batch=False)
    for a, b in zip(r1, r2):
        same(a, b)
    # A batched lane differs from the row's own run by the batch's rounding only: the same
    # steps, and the condition margins (of the gains alone) the same bits.
    for a, b in zip(one, r1):
        assert not b["batched"]
        assert a["failed"] == b["failed"] and a["rhs_evals"] == b["rhs_evals"]
        assert a["margins"] == b["margins"]
    # A single row is a pass of one, which runs alone: evaluate's bits.
    p = fotune.Problem(case, gains, str(PAPER_SPACE), T=T, threads=2)
    alone = p.evaluate_many(X[:1])
    assert not alone[0]["batched"]
    same(alone[0], p.evaluate(X[0]))


def test_evaluate_at_the_base_point_is_the_start_of_a_tune_run(fotune, paper, problem, tmp_path):
    case, gains = paper
    lower, upper = problem.bounds
    x0 = np.clip(problem.x_of(gains), lower, upper)  # a tune run starts at the clamped base point
    start = fotune.tune(case, gains, str(PAPER_SPACE), conditions="ab,bb", max_evals=2,
                        T=T)["start"]
    mine = problem.evaluate(x0)
    same(mine, start)
    done = run_cli("tune", "--case", PAPER_CASE, "--gains", PAPER_GAINS, "--space", PAPER_SPACE,
                   "--conditions", "ab,bb", "--max-evals", 2, "--T", T, "--no-plot", "--out",
                   tmp_path)
    assert done.returncode == 1, done.stderr  # the bb conditions fail: exit 1, files written
    with open(tmp_path / "history.csv") as f:
        header, first = list(csv.reader(f))[:2]
    assert float(first[header.index("cost")]) == mine["cost"]


def test_gains_round_trip(fotune, paper, problem):
    # Space::FromGains and ToGains invert each other up to rounding (exp(ln v), the observer
    # poles' roots and back): the paper's gains differ in r, eta and b01 by < 1e-14 relative.
    _, gains = paper
    back = problem.gains_of(problem.x_of(gains))
    assert isinstance(back, fotune.Gains)
    for field in fotune.Gains.fields():
        np.testing.assert_allclose(getattr(back, field), getattr(gains, field), rtol=1e-14,
                                   atol=0, err_msg=field)
    x = points(problem, 1, seed=3)[0]
    np.testing.assert_allclose(problem.x_of(problem.gains_of(x)), x, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match=r"^gains: the gain set is for n = 2"):
        problem.x_of(fotune.Gains(dict(c=[2, 2], a=[1, 2], r=[5, 30], zeta=[0.1], zeta1=[1],
                                       zetab1=[1], eta=[1e-3, 1e-3], etab=[1, 1], b01=20,
                                       b02=0.25, b1=[20, 20], b2=[20, 20], b3=[20, 20],
                                       b4=[10, 1], b15=3, b16=2)))


def test_bad_input_raises_value_error_naming_the_argument(fotune, paper, problem):
    case, gains = paper
    lower, upper = problem.bounds
    x = (lower + upper) / 2
    with pytest.raises(ValueError, match=r"^x: must be a 1-D array of 19 entries"):
        problem.evaluate(x[:5])
    bad = x.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match=r"^x\[2\]: must be finite"):
        problem.evaluate(bad)
    bad[2] = upper[2] + 1
    with pytest.raises(ValueError, match=r"^x\[2\] \(.*\): must be in \["):
        problem.evaluate(bad)
    with pytest.raises(ValueError, match=r"^X: must be a 2-D array of shape \(N, 19\)"):
        problem.evaluate_many(x)
    with pytest.raises(ValueError, match=r"^X\[1, 2\] \(.*\): must be in"):
        problem.evaluate_many(np.stack([x, bad]))
    with pytest.raises(ValueError, match=r"^x: must be an array of numbers"):
        problem.evaluate("abc")
    with pytest.raises(ValueError, match=r"^x\[0\]: must be finite"):
        problem.gains_of(np.full(problem.dimension, np.inf))
    for threads in (0, -1, 5000):
        with pytest.raises(ValueError, match=r"^threads: "):
            fotune.Problem(case, gains, str(PAPER_SPACE), threads=threads)
    with pytest.raises(ValueError, match=r"^constraint_mode: "):
        fotune.Problem(case, gains, str(PAPER_SPACE), constraint_mode="soft")
    with pytest.raises(ValueError, match=r"^space: must be a file path"):
        fotune.Problem(case, gains, 3)
    assert problem.evaluate_many(np.empty((0, problem.dimension))) == []


def test_the_random_search_of_the_docs_runs(problem, tmp_path):
    # docs/python.md's example, with a tiny budget: its best point's gains, saved and reloaded,
    # give its evaluation back.
    import fotune
    p = problem
    lower, upper = p.bounds
    rng = np.random.default_rng(1)
    X = lower + (upper - lower) * rng.random((8, p.dimension))
    runs = p.evaluate_many(X, batch=False)
    best = min(range(len(X)), key=lambda k: (not runs[k]["feasible"], runs[k]["cost"]))
    p.gains_of(X[best]).save(str(tmp_path / "random.json"))
    again = fotune.load_gains(str(tmp_path / "random.json"))
    assert again == p.gains_of(X[best])
    np.testing.assert_array_equal(p.x_of(again), p.x_of(p.gains_of(X[best])))


def test_a_robust_objective_gives_its_yield_the_same_at_any_thread_count(fotune, paper):
    case, gains = paper
    objective = str(PAPER_SPACE.parents[1] / "objectives" / "robust_ise.json")
    one, two = (fotune.Problem(case, gains, str(PAPER_SPACE), objective=objective, T=1.0,
                               threads=t) for t in (1, 2))
    X = points(one, 3, seed=5)
    many = one.evaluate_many(X)  # a robust objective evaluates point by point (Evaluate)
    for row, e in zip(X, many):
        assert e["scenarios"] == 33 and 0 <= e["yield"] <= 1
        assert 0 <= e["failed_scenarios"] <= 33
        same(e, one.evaluate(row))
        same(e, two.evaluate(row))
    for a, b in zip(many, two.evaluate_many(X)):
        same(a, b)


def test_ctrl_c_stops_evaluate_many_and_the_problem_stays_usable(fotune, paper):
    import os
    import signal
    import threading
    case, gains = paper
    p = fotune.Problem(case, gains, str(PAPER_SPACE), T=20.0, threads=2)
    X = points(p, 256)  # 256 runs of T = 20: tens of seconds if not stopped
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            p.evaluate_many(X)
    finally:
        timer.cancel()
    # The problem is usable afterwards and gives the bits of a fresh one.
    x = X[0]
    fresh = fotune.Problem(case, gains, str(PAPER_SPACE), T=20.0, threads=2)
    same(p.evaluate(x), fresh.evaluate(x))
