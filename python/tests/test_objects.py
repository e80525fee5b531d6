"""Gain sets and cases as objects: fields as numpy arrays and floats, the readers' validation
(ValueError naming the JSON path, the object unchanged), and round trips through JSON and files."""
import json
import math

import numpy as np
import pytest

from conftest import PAPER_CASE, PAPER_GAINS, PAPER_SPACE


def test_gain_fields_read_as_arrays_and_floats(fotune, paper):
    _, gains = paper
    shipped = json.loads(PAPER_GAINS.read_text())
    assert gains.n == 3
    for name in fotune.Gains.fields():
        value = getattr(gains, name)
        if isinstance(shipped.get(name), list):
            assert isinstance(value, np.ndarray) and value.dtype == np.float64
            assert value.tolist() == shipped[name], name
        elif name in shipped:
            assert isinstance(value, float) and value == shipped[name], name
    assert np.array_equal(gains.Q, np.eye(3))


def test_gain_writes_are_checked_and_kept(fotune, paper):
    _, gains = paper
    gains.r = np.array([6.0, 31.0, 61.0])
    assert gains.r.tolist() == [6.0, 31.0, 61.0]
    gains.b01 = 21
    assert gains.b01 == 21.0 and isinstance(gains.b01, float)
    gains.Q = np.diag([1.0, 2.0, 3.0])
    assert np.array_equal(gains.Q, np.diag([1.0, 2.0, 3.0]))
    gains.Q = "identity"
    assert np.array_equal(gains.Q, np.eye(3))
    before = gains.to_json()
    bad = [("r", [1.0, 2.0], "gains.r"),                  # wrong length
           ("r", np.array([1.0, math.nan, 3.0]), "gains.r[1]"),
           ("c", [2.0, -1.0, 2.0], "gains.c[1]"),        # must be > 0
           ("b01", 0.0, "gains.b01"),
           ("zeta", "abc", "gains.zeta"),
           ("Q", np.ones((2, 2)), "gains.Q"),
           ("fuzzy", {"centres": [], "width": 4}, "gains.fuzzy.centres"),
           ("r", object(), "gains.r")]
    for name, value, path in bad:
        with pytest.raises(ValueError, match=path.replace("[", r"\[").replace(".", r"\.")):
            setattr(gains, name, value)
        assert gains.to_json() == before, name  # nothing half-written
    with pytest.raises(AttributeError):
        gains.no_such_gain = 1.0
    # The arrays handed out are read-only copies: changing one in place is refused, not lost.
    for array in (gains.r, gains.Q):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 7.0
    assert gains.to_json() == before


def test_case_fields_and_checked_writes(fotune, paper):
    case, _ = paper
    assert (case.name, case.n, case.alpha) == ("paper_chua", 3, 0.98)
    assert isinstance(case.x0, np.ndarray) and case.x0.tolist() == [0.8, -2.0, 1.0]
    assert (case.horizon_s, case.step_s) == (20.0, 0.001)
    assert case.plant["kind"] == "chua-hartley"
    case.alpha = 0.9
    case.x0 = np.array([0.5, -1.0, 1.0])
    assert case.alpha == 0.9 and case.x0.tolist() == [0.5, -1.0, 1.0]
    with pytest.raises(ValueError, match="read-only"):
        case.x0[0] = 1.0
    before = case.to_json()
    for name, value, path in [("alpha", 1.5, "case.alpha"),
                              ("x0", [0.8, math.inf, 1.0], r"case.x0\[1\]"),
                              ("x0", [0.8], "case.x0: has 1 entries"),
                              ("horizon_s", -1.0, "case.horizon_s"),
                              ("plant", {"kind": "chua"}, "case.plant.kind"),
                              ("disturbances", [], "case.disturbances")]:
        with pytest.raises(ValueError, match=path):
            setattr(case, name, value)
        assert case.to_json() == before, name


def test_case_alpha_list_is_one_order_per_plant_state(fotune, paper):
    case, gains = paper
    case.alpha = [0.97, 0.95, 0.9]
    assert case.alpha == [0.97, 0.95, 0.9]
    assert "alpha=[0.97,0.95,0.9]" in repr(case)
    before = case.to_json()
    for value, path in [([0.97, 0.95, 1.2], r"case.alpha\[2\]: 1.2 is outside"),
                        ([0.97, 0.95], "case.alpha: has 2 entries")]:
        with pytest.raises(ValueError, match=path):
            case.alpha = value
        assert case.to_json() == before


def test_file_errors_name_the_file_and_the_path(fotune, tmp_path):
    shipped = json.loads(PAPER_GAINS.read_text())
    shipped["r"] = [5, 30]
    bad = tmp_path / "bad_gains.json"
    bad.write_text(json.dumps(shipped))
    with pytest.raises(ValueError, match=r"gain file '.*bad_gains.json': gains\.r"):
        fotune.load_gains(str(bad))
    case = json.loads(PAPER_CASE.read_text())
    case["typo"] = 1
    bad_case = tmp_path / "bad_case.json"
    bad_case.write_text(json.dumps(case))
    with pytest.raises(ValueError, match=r"case file '.*bad_case.json'.*typo"):
        fotune.load_case(str(bad_case))
    with pytest.raises(ValueError, match="missing.json"):
        fotune.load_gains(str(tmp_path / "missing.json"))


def test_run_arguments_are_checked(fotune, paper):
    case, gains = paper
    for kwargs, message in [({"filter": "both"}, "filter"), ({"h": -1.0}, "h: -1"),
                            ({"T": 0.0}, "T: 0"), ({"method": "rk4"}, "method"),
                            ({"history": "x"}, "history"), ({"sample_dt": 0.0015}, "sample_dt")]:
        with pytest.raises(ValueError, match=message):
            fotune.simulate(case, gains, **kwargs)
    small = fotune.Gains(dict(c=[2, 2], a=[1, 2], r=[5, 30], zeta=[0.1], zeta1=[1], zetab1=[1],
                              eta=[1e-3, 1e-3], etab=[1, 1], b01=20, b02=0.25, b1=[20, 20],
                              b2=[20, 20], b3=[20, 20], b4=[10, 1], b15=3, b16=2))
    with pytest.raises(ValueError, match="n = 2, the case has n = 3"):
        fotune.simulate(case, small)
    with pytest.raises(ValueError, match="Q"):
        fotune.check(gains, Q=np.eye(2))
    with pytest.raises(ValueError, match="optimizer"):
        fotune.tune(case, gains, str(PAPER_SPACE), optimizer="nlopt:NOPE")
    with pytest.raises(ValueError, match="space file 'no_such_space.json'"):
        fotune.tune(case, gains, "no_such_space.json")
    with pytest.raises(ValueError, match="space"):
        fotune.tune(case, gains, 42)
    with pytest.raises(ValueError, match=r"space\.parameters\[0\]"):
        fotune.tune(case, gains, {"parameters": [{"name": "nope", "lower": 1, "upper": 2}]})
    with pytest.raises(ValueError, match="seed"):  # Ceres takes no seed: no silent no-op
        fotune.tune(case, gains, {"parameters": [{"name": "b01", "lower": 1, "upper": 100}]},
                    optimizer="ceres", seed=3)
    with pytest.raises(ValueError):
        fotune.run_study("no_such_study.json", "out")


def test_gains_round_trip_bit_for_bit(fotune, paper, tmp_path):
    _, gains = paper
    gains.r = np.array([5.0, 30.0, 60.0]) / 3.0  # digits that need all 17
    gains.provenance = {"tool": "test", "n": 1}
    again = fotune.Gains(gains.to_json())
    assert again == gains and again.provenance == {"tool": "test", "n": 1}
    for name in fotune.Gains.fields():
        assert np.array_equal(getattr(again, name), getattr(gains, name)), name
    gains.save(str(tmp_path / "g.json"))
    loaded = fotune.load_gains(str(tmp_path / "g.json"))
    assert loaded == gains and loaded.r.tolist() == gains.r.tolist()
    assert fotune.Gains(gains.to_dict()) == gains
    copy = gains.copy()
    copy.b02 = 0.5
    assert gains.b02 == 0.25
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError):  # a folder that is a file: nothing written
        gains.save(str(tmp_path / "file" / "g.json"))
    assert (tmp_path / "file").read_text() == "x"


def test_case_round_trip(fotune, paper, tmp_path):
    case, gains = paper
    case.x0 = np.array([1.0, 2.0, 3.0]) / 7.0
    case.save(str(tmp_path / "c.json"))
    loaded = fotune.load_case(str(tmp_path / "c.json"))
    assert loaded.to_json() == case.to_json()
    assert loaded.x0.tolist() == case.x0.tolist()
    assert fotune.Case(case.to_json(), name="paper_chua") == case
    # The same case, the same run (T short).
    a = fotune.simulate(case, gains, T=0.5, trace=False)["metrics"]
    b = fotune.simulate(loaded, gains, T=0.5, trace=False)["metrics"]
    assert a["ise"] == b["ise"] and a["max_abs_u"] == b["max_abs_u"]


def test_nesting_text_and_comparison_are_bounded_and_plain(fotune, paper):
    """Dicts deeper than the 64 levels of input files are refused before they can exhaust the
    stack; a str without a UTF-8 form is refused naming its path; == with another type is False."""
    case, gains = paper

    def deep(levels):
        top = {}
        node = top
        for _ in range(levels):
            node["a"] = {}
            node = node["a"]
        return top

    gains.provenance = deep(10)
    for levels in (70, 30000):
        with pytest.raises(ValueError, match="nested deeper than 64 levels"):
            gains.provenance = deep(levels)
    with pytest.raises(ValueError, match=r"provenance\.note: not valid text"):
        gains.provenance = {"note": "\udc80"}
    assert (gains == 5) is False and (gains != "x") is True
    assert (case == None) is False  # noqa: E711
