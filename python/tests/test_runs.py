"""A short tuning, a small study, and Ctrl-C during long calls."""
import json
import os
import signal
import threading

import numpy as np
import pytest

from conftest import PAPER_CASE, PAPER_GAINS, PAPER_SPACE, run_cli


def test_a_short_tuning_improves_on_its_start(fotune, paper):
    case, gains = paper
    result = fotune.tune(case, gains, str(PAPER_SPACE), optimizer="nlopt:LN_COBYLA",
                         max_evals=8, T=2.0)
    history = result["history"]
    n = result["summary"]["evaluations"]
    assert n == len(history["cost"]) and history["evaluation"].tolist() == list(range(1, n + 1))
    best, start = result["evaluation"], result["start"]
    assert start["cost"] == history["cost"][0]
    assert best["cost"] == history["cost"].min() and best["cost"] <= start["cost"]
    assert result["verdict"].split(",")[0] == "unconstrained"
    tuned = result["gains"]
    assert isinstance(tuned, fotune.Gains) and tuned.provenance["optimizer"]["name"] == \
        "nlopt:LN_COBYLA"
    # The best gains simulate to the best evaluation's ISE (the objective: ISE over [0, T]).
    again = fotune.simulate(case, tuned, T=2.0, trace=False)["metrics"]
    assert again["ise"] == best["objective"]


def test_a_pagmo_tuning_takes_its_settings_and_refuses_them_elsewhere(fotune, paper):
    case, gains = paper
    result = fotune.tune(case, gains, str(PAPER_SPACE), optimizer="pagmo:cmaes", max_evals=24,
                         population=8, algorithm_options={"sigma0": 0.3}, seed=3, T=2.0)
    assert result["summary"]["evaluations"] == 1 + 8 * 3  # the start, 8, 2 generations of 8
    settings = result["gains"].provenance["optimizer"]["settings"]
    assert settings["population"] == 8 and settings["generations"] == 2
    assert settings["algorithm_options"]["sigma0"] == 0.3 and settings["seed"] == 3
    assert result["evaluation"]["cost"] < result["start"]["cost"]
    with pytest.raises(ValueError, match="population: nlopt:LN_COBYLA does not use it"):
        fotune.tune(case, gains, str(PAPER_SPACE), population=8, max_evals=4, T=1.0)
    with pytest.raises(ValueError, match=r"algorithm_options.eta1: pagmo:cmaes has no such"):
        fotune.tune(case, gains, str(PAPER_SPACE), optimizer="pagmo:cmaes",
                    algorithm_options={"eta1": 1.0}, T=1.0)


def test_tuning_with_conditions_dict_inputs(fotune, paper):
    case, gains = paper
    space = json.loads(PAPER_SPACE.read_text())
    objective = {"terms": [{"metric": "ise", "weight": 1}]}
    result = fotune.tune(case, gains, space, objective=objective, conditions="ab,bb",
                         max_evals=4, T=1.0)
    names = ["ab1", "ab2", "ab3", "bb1", "bb2", "bb3"]
    assert list(result["evaluation"]["margins"]) == names
    assert [c for c in result["history"] if c.startswith("margin_")] == \
        ["margin_" + n for n in names]
    # Feasible exactly when every chosen margin is positive at the best point.
    feasible = all(v > 0 for v in result["evaluation"]["margins"].values())
    assert result["verdict"].split(",")[0] == ("feasible" if feasible else "infeasible")
    assert result["evaluation"]["feasible"] == feasible


def small_study(tmp_path):
    study = {"name": "py_small", "kind": "sweep", "seed": 1,
             "case": str(PAPER_CASE), "gains": str(PAPER_GAINS), "space": str(PAPER_SPACE),
             "horizon_s": 0.5,
             "sweep": {"axes": [{"coordinate": "c[0]", "points": 3}]}}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(study))
    return path


def test_run_study_writes_what_fotune_study_writes(fotune, tmp_path):
    path = small_study(tmp_path)
    result = fotune.run_study(str(path), str(tmp_path / "py"), threads=2)
    assert (result["ran"], result["failed"], result["missing"]) == (3, 0, 0)
    assert result["summary"]["result"] is not None and result["failure"] == ""
    done = run_cli("study", path, "--out", tmp_path / "cli", "--threads", 1, "--quiet",
                   "--no-plot")
    assert done.returncode == 0, done.stderr
    for name in ["summary.json", "trials.csv"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    again = fotune.run_study(str(path), str(tmp_path / "py"), resume=True)
    assert (again["ran"], again["skipped"]) == (0, 3)
    with pytest.raises(ValueError, match="journal"):  # no resume: an existing journal is refused
        fotune.run_study(str(path), str(tmp_path / "py"))
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        fotune.run_study(str(path), str(tmp_path / "file"))


def test_run_study_draws_per_parameter_plant_uncertainty(fotune, tmp_path):
    # The uncertainty object reaches the C++ reader as written: p1 within its range, p0 nominal.
    study = {"name": "py_mc", "kind": "montecarlo", "seed": 3,
             "case": str(PAPER_CASE), "gains": str(PAPER_GAINS), "horizon_s": 0.2,
             "montecarlo": {"samples": 4,
                            "uncertainty": {"plant_parameters": {"p1": {"range": [9, 11]}}}}}
    path = tmp_path / "mc.json"
    path.write_text(json.dumps(study))
    result = fotune.run_study(str(path), str(tmp_path / "mc"), threads=1)
    assert (result["ran"], result["failed"]) == (4, 0)
    records = [json.loads(line) for line in
               (tmp_path / "mc" / "trials.jsonl").read_text().splitlines()[1:]]
    drawn = [r["result"]["sample"]["plant_parameters"] for r in records]
    assert all(9 <= p[1] <= 11 and p[0] == 10 / 7 for p in drawn) and len(drawn) == 4
    study["montecarlo"]["uncertainty"]["plant_parameters"] = {"p9": {"pct": 5}}
    path.write_text(json.dumps(study))
    with pytest.raises(ValueError, match=r"plant_parameters\.p9: unknown plant parameter"):
        fotune.run_study(str(path), str(tmp_path / "bad"))
    assert not (tmp_path / "bad").exists()


def interrupt_after(seconds):
    """Sends this process SIGINT (Ctrl-C) from another thread after `seconds`."""
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_ctrl_c_stops_a_long_simulation(fotune, paper):
    case, gains = paper
    timer = interrupt_after(0.3)
    try:
        with pytest.raises(KeyboardInterrupt):
            # 2e6 steps: about 3 s if not stopped, of which about 0.7 s of setup that is not
            # interruptible (the weights and history kernels of T/h steps).
            fotune.simulate(case, gains, T=2000.0, h=1e-3, trace=False)
    finally:
        timer.cancel()
    # The module is usable afterwards.
    assert fotune.simulate(case, gains, T=0.2, trace=False)["metrics"]["status"] == "ok"


def test_ctrl_c_stops_a_tuning(fotune, paper):
    case, gains = paper
    timer = interrupt_after(0.3)
    try:
        with pytest.raises(KeyboardInterrupt):
            fotune.tune(case, gains, str(PAPER_SPACE), max_evals=100000, T=20.0)
    finally:
        timer.cancel()


def test_two_python_threads_simulate_at_once(fotune, paper):
    # Each call releases the GIL while it runs: two Python threads simulate side by side, and
    # each gets the bits of a run alone.
    case, gains = paper
    alone = fotune.simulate(case, gains, T=2.0, trace=False)["metrics"]["ise"]
    results = []
    threads = [threading.Thread(target=lambda: results.append(
        fotune.simulate(case, gains, T=2.0, trace=False)["metrics"]["ise"])) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [alone, alone]


def test_ctrl_c_during_a_study_keeps_whole_trials_and_resume_finishes_it(fotune, tmp_path):
    # 64 runs of the paper's case (T = 20 s, about 0.035 s each), interrupted after 0.15 s.
    study = {"name": "py_interrupted", "kind": "sweep", "seed": 1, "case": str(PAPER_CASE),
             "gains": str(PAPER_GAINS), "space": str(PAPER_SPACE),
             "sweep": {"axes": [{"coordinate": "c[0]", "points": 64}]}}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(study))
    timer = interrupt_after(0.15)
    try:
        with pytest.raises(KeyboardInterrupt):
            fotune.run_study(str(path), str(tmp_path / "py"), threads=2)
    finally:
        timer.cancel()
    assert not (tmp_path / "py" / "summary.json").exists()  # no summary of a partial run
    journal = (tmp_path / "py" / "trials.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in journal[1:]]
    assert 0 < len(records) < 64 and all(r["ok"] for r in records)
    again = fotune.run_study(str(path), str(tmp_path / "py"), threads=2, resume=True)
    assert (again["skipped"], again["ran"], again["missing"]) == (len(records), 64 - len(records), 0)
    # The resumed study is the uninterrupted one, byte for byte.
    assert run_cli("study", path, "--out", tmp_path / "cli", "--threads", 2, "--quiet",
                   "--no-plot").returncode == 0
    for name in ["summary.json", "trials.csv"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
