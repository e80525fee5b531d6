"""A bounded, seeded fuzz of the module's entry points with hostile values: nesting of 10, 64, 65
and 30000 levels, wrong types, NaN/inf, huge ints, lone surrogates, bytes, numpy oddities. Every
call runs in-process: it may succeed or raise ValueError, TypeError, RuntimeError or OSError with
a message; a crash would end pytest, failing the run. FOTUNE_PY_FUZZ_CASES sets the number of
calls (default 3000), FOTUNE_PY_FUZZ_SEED the seed (default 20261225).
"""
import json
import math
import os
import random
from collections import Counter

import numpy as np
import pytest

from conftest import PAPER_CASE, PAPER_GAINS, PAPER_SPACE

CASES = int(os.environ.get("FOTUNE_PY_FUZZ_CASES", "3000"))
SEED = int(os.environ.get("FOTUNE_PY_FUZZ_SEED", "20261225"))
ALLOWED = (ValueError, TypeError, RuntimeError, OSError)


def nested(depth, kind):
    value = 1.0
    for _ in range(depth):
        value = [value] if kind == "list" else {"k": value}
    return value


class Float(float):
    pass


HOSTILE = [
    None, True, False, 0, -1, 3, 2**63, -2**63 - 1, 2**70, 10**400, math.nan, math.inf, -math.inf,
    1e308, -1e308, 5e-324, -0.0, Float(0.5), complex(1, 2), "", "x", "identity", "\ud800",
    "a\udfffb", "\x00", "é" * 1000, b"\xff\xfe", bytearray(b"ab"), [], {}, (), set(), [1, "2"],
    [math.nan] * 3, [math.inf, 1.0, 2.0], [2**70] * 3, {1: 2}, {"\ud800": 1}, {"c": "x"},
    object(), np.array([np.nan, 1.0, 2.0]), np.zeros((3, 3)), np.zeros((2, 2, 2)),
    np.array(["a", "b"]), np.array([1, 2, 3], dtype=np.int64), np.float64("nan"), np.int8(3),
    np.array([object()], dtype=object), np.array([]), nested(10, "list"), nested(10, "dict"),
    nested(64, "list"), nested(65, "list"), nested(64, "dict"), nested(65, "dict"),
    nested(30000, "list"), nested(30000, "dict"),
]
# Values a run would take as long ones (a huge horizon, budget or thread count) are left out of
# the run arguments: the fuzz is of values' shapes, not of run times.
RUN_SAFE = [v for v in HOSTILE if not (isinstance(v, (int, float)) and not isinstance(v, bool)
                                       and not (isinstance(v, float) and math.isnan(v))
                                       and 3 < v < math.inf)]


def short(value):
    """A bounded description of a value (repr of 30000 levels would recurse too deep)."""
    try:
        text = repr(value)
    except RecursionError:
        text = f"<{type(value).__name__} nested too deep to repr>"
    return text if len(text) < 200 else text[:200] + "..."


def check_raised(error, counts, where, bad):
    if not str(error):
        bad.append(f"{where}: {type(error).__name__} without a message")
    counts[type(error).__name__] += 1


def test_hostile_values_raise_python_exceptions_and_never_crash(fotune, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a hostile run_study out= is a relative directory
    rng = random.Random(SEED)
    case_dict = json.loads(PAPER_CASE.read_text())
    case_dict["horizon_s"] = 0.05
    gains_dict = json.loads(PAPER_GAINS.read_text())
    case = fotune.Case(case_dict)
    gains = fotune.Gains(gains_dict)
    gain_keys = list(fotune.Gains.fields()) + ["Q", "fuzzy", "provenance"]
    case_keys = ["name", "description", "alpha", "x0", "horizon_s", "step_s", "plant",
                 "disturbances", "reference", "solver"]
    study = tmp_path / "mc.json"
    study.write_text(json.dumps({
        "name": "mc", "kind": "montecarlo", "seed": 1, "case": str(PAPER_CASE),
        "gains": str(PAPER_GAINS), "horizon_s": 0.05, "montecarlo": {"samples": 2}}))

    picked = []

    def pick(values=HOSTILE):
        picked.append(values[rng.randrange(len(values))])
        return picked[-1]

    def with_key(base, keys):
        d = json.loads(json.dumps(base))
        key = rng.choice(keys + ["zz_unknown"])
        if rng.random() < 0.2:
            d.pop(key, None)
        else:
            d[key] = pick()
        return d

    calls = [
        ("Gains(value)", lambda: fotune.Gains(pick())),
        ("Gains(dict)", lambda: fotune.Gains(with_key(gains_dict, gain_keys))),
        ("Case(value)", lambda: fotune.Case(pick(), name=pick())),
        ("Case(dict)", lambda: fotune.Case(with_key(case_dict, case_keys))),
        ("Gains setter", lambda: setattr(gains.copy(), rng.choice(gain_keys), pick())),
        ("Case setter", lambda: setattr(case.copy(), rng.choice(case_keys), pick())),
        ("provenance", lambda: setattr(gains.copy(), "provenance", pick())),
        ("check", lambda: fotune.check(gains, Q=pick())),
        ("simulate", lambda: fotune.simulate(
            case, gains, **{rng.choice(["filter", "method", "history", "trace", "T", "h",
                                        "sample_dt"]): pick(RUN_SAFE)})),
        ("simulate args", lambda: fotune.simulate(pick(), pick())),
        ("tune", lambda: fotune.tune(
            case, gains, str(PAPER_SPACE), max_evals=2, T=0.05,
            **{rng.choice(["space", "objective", "optimizer", "conditions", "constraint_mode",
                           "penalty_weight", "filter", "seed", "local", "threads",
                           "step_check_tol", "algorithm_options", "max_time"]): pick(RUN_SAFE)})),
        ("run_study", lambda: fotune.run_study(
            **{"path": str(study), "out": str(tmp_path / "out"), "threads": 1, "quiet": True,
               rng.choice(["path", "out", "threads", "resume", "retry_failed", "quiet"]):
                   pick(RUN_SAFE)})),
    ]
    counts = Counter()
    bad = []
    for _ in range(CASES):
        name, call = calls[rng.randrange(len(calls))]
        counts[name] += 1
        picked.clear()
        try:
            call()
            counts["returned"] += 1
        except ALLOWED as error:
            check_raised(error, counts, f"{name} with {[short(v) for v in picked]}", bad)
    print(f"python fuzz: {CASES} calls, seed {SEED}: {dict(sorted(counts.items()))}")
    assert not bad, "\n".join(bad)
    # Both sides exercised: calls accepted and calls refused.
    assert counts["returned"] > CASES // 20
    assert counts["ValueError"] + counts["TypeError"] > CASES // 4


def test_messages_quoting_bytes_that_are_not_utf8_are_still_text(fotune, paper):
    """The classes the fuzz found: a ValueError without a message, as Python cannot raise one
    that is not UTF-8 (a JSON parse error quoting half a character, a bytes name)."""
    with pytest.raises(ValueError, match="gains: invalid JSON"):
        fotune.Gains("é" * 1000)
    case, gains = paper
    with pytest.raises(ValueError, match="filter"):
        fotune.simulate(case, gains, filter=b"\xff\xfe")
    with pytest.raises(ValueError, match="nested deeper than 64 levels"):
        fotune.Gains({"c": [[[1.0]]], "provenance": nested(65, "list")})
