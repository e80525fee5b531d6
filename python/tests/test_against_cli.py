"""The module against the command line on the paper's case: the same numbers to the last bit."""
import csv
import json
import math

import numpy as np
import pytest

from conftest import PAPER_CASE, PAPER_GAINS, PAPER_SPACE, run_cli

# Wall time differs between any two runs; every other field must match exactly.
NOT_COMPARED = {"wall_time_s"}


def same(a, b):
    """Equal bit for bit (NaN equal to NaN; lists and dicts element by element)."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) ==
                                                     math.copysign(1, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) == type(b) and a == b


@pytest.mark.parametrize("extra", [
    {},  # the paper's case as shipped: T = 20 s, h = 1e-3, pece, soe
    {"filter": "linear", "T": 4.0, "h": 2e-3, "method": "pi1-explicit", "history": "direct"},
])
def test_simulate_gives_the_metrics_and_trace_of_fotune_simulate(fotune, paper, tmp_path, extra):
    case, gains = paper
    args = ["simulate", "--case", PAPER_CASE, "--gains", PAPER_GAINS, "--out", tmp_path]
    for key, flag in [("filter", "--filter"), ("T", "--T"), ("h", "--h"), ("method", "--method"),
                      ("history", "--history")]:
        if key in extra:
            args += [flag, repr(extra[key]) if isinstance(extra[key], float) else extra[key]]
    assert run_cli(*args).returncode == 0
    cli_metrics = json.loads((tmp_path / "metrics.json").read_text())

    run = fotune.simulate(case, gains, **extra)
    metrics = run["metrics"]
    assert metrics.keys() == cli_metrics.keys()
    differ = [k for k in metrics if k not in NOT_COMPARED and not same(metrics[k], cli_metrics[k])]
    assert differ == [], {k: (metrics[k], cli_metrics[k]) for k in differ}
    assert metrics["status"] == "ok" and metrics["ise"] > 0

    with open(tmp_path / "trace.csv") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    trace = run["trace"]
    assert list(trace.keys()) == header == fotune.trace_columns(case.n)
    for c, name in enumerate(header):
        assert trace[name].dtype == np.float64 and trace[name].shape == (len(values),)
        assert np.array_equal(trace[name], values[:, c]), name  # shortest round-trip text


def test_check_gives_the_json_of_fotune_check(fotune, paper):
    _, gains = paper
    done = run_cli("check", "--gains", PAPER_GAINS, "--json")
    assert done.returncode == 1  # the paper's gains fail bb (docs/model.md section 7)
    cli = json.loads(done.stdout)
    report = fotune.check(gains)
    assert same(report, cli)
    assert report["all_hold"] is False
    # Q given three ways gives the same report.
    diag = fotune.check(gains, Q="diag:1,2,3")
    assert same(diag, json.loads(run_cli("check", "--gains", PAPER_GAINS, "--Q", "diag:1,2,3",
                                         "--json").stdout))
    assert same(fotune.check(gains, Q=np.diag([1.0, 2.0, 3.0])), diag)


def test_tune_gives_the_gains_and_history_of_fotune_tune(fotune, paper, tmp_path):
    case, gains = paper
    done = run_cli("tune", "--case", PAPER_CASE, "--gains", PAPER_GAINS, "--space", PAPER_SPACE,
                   "--optimizer", "nlopt:LN_COBYLA", "--max-evals", 6, "--T", 2, "--no-plot",
                   "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    result = fotune.tune(case, gains, str(PAPER_SPACE), optimizer="nlopt:LN_COBYLA",
                         max_evals=6, T=2.0)
    cli_gains = json.loads((tmp_path / "best_gains.json").read_text())
    mine = json.loads(result["gains"].to_json())
    prov, cli_prov = mine.pop("provenance"), cli_gains.pop("provenance")
    assert same(mine, cli_gains)
    for key in ["verdict", "objective", "margins", "evaluations", "seed", "optimizer",
                "step_check"]:
        assert same(prov[key], cli_prov[key]), key

    with open(tmp_path / "history.csv") as f:
        rows = list(csv.reader(f))
    history = result["history"]
    assert list(history.keys()) == rows[0]
    for c, name in enumerate(rows[0]):
        column = np.array([float(r[c]) for r in rows[1:]])
        if name.startswith("margin_"):  # history.csv rounds margins to 10 digits
            assert np.allclose(history[name], column, rtol=1e-9, atol=0), name
        else:
            assert np.array_equal(history[name], column, equal_nan=True), name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert result["verdict"] == summary["verdict"]
    assert same(result["summary"]["best_cost"], summary["best_cost"])
    assert same(result["evaluation"]["cost"], summary["best_cost"])
