"""The declaration vocabulary (leaderlab/_declare.py): constraints accept exactly what they say."""

import math

import numpy as np
import pytest

from leaderlab import LeaderlabError
from leaderlab._declare import (STATUSES, ArrayLike, Boolean, Interval, Numbers, Objective, Observable,
                                Options, check_status, describe, validate_option, validate_options)


@pytest.mark.parametrize("value, ok", [
    (1, True), (10, True), (0, False), (11, False), (np.int64(3), True), (True, False),
    (3.0, False), (1e9, False), ("3", False), (None, False),
])
def test_integer_interval(value, ok):
    assert Interval(int, 1, 10).accepts(value) is ok


@pytest.mark.parametrize("value, ok", [
    (0.5, True), (1, True), (0.0, False), (math.inf, True), (-math.inf, False), (math.nan, False),
    (True, False), ("0.5", False), (np.float32(2.0), True),
])
def test_float_interval_open_left_inf_allowed(value, ok):
    assert Interval(float, 0, math.inf, closed="right", inf=True).accepts(value) is ok


def test_inf_refused_unless_declared():
    c = Interval(float, 0, None, closed="neither")
    assert c.accepts(1e300) and not c.accepts(math.inf)
    assert not Interval(float, 0, 1e3).accepts(math.inf)
    assert Interval(float, 0, 1e3).accepts(1e3) and not Interval(float, 0, 1e3, closed="left").accepts(1e3)


def test_normalised_types():
    assert type(validate_option("a", np.int64(4), [Interval(int, 1, 9)], owner="x")) is int
    assert type(validate_option("a", 4, [Interval(float, 0, 9)], owner="x")) is float
    assert validate_option("a", [1, 2.5], [Numbers(2)], owner="x") == (1.0, 2.5)
    assert validate_option("a", np.bool_(True), [Boolean()], owner="x") is True


def test_options_compare_type_and_value():
    c = Options({"lowest", "lookahead"})
    assert c.accepts("lowest") and not c.accepts("bogus") and not c.accepts(3)
    assert not Options({1, 2}).accepts(True)


def test_booleans_are_only_bools():
    assert Boolean().accepts(False) and not Boolean().accepts(1) and not Boolean().accepts("yes")


def test_numbers_and_arrays():
    assert Numbers(4).accepts((0, 0, 1, 1)) and not Numbers(4).accepts("0011")
    assert not Numbers(4).accepts([0, 0, 1, math.nan]) and not Numbers(4).accepts([0, 0, 1])
    assert ArrayLike(1).accepts([0.1, 2.0]) and not ArrayLike(1).accepts("north")
    assert not ArrayLike(1).accepts([[1.0]]) and not ArrayLike(1).accepts([1.0, math.inf])
    assert not ArrayLike(1).accepts(3.0)


def test_none_in_a_list_admits_none():
    assert validate_option("arena", None, [None, Numbers(4)], owner="model 'physical'") is None
    assert describe([None, Numbers(4)]) == "None or 4 finite numbers"


def test_one_line_message_names_option_owner_value_and_rule():
    with pytest.raises(LeaderlabError) as exc:
        validate_options({"tie": [Options({"lowest", "lookahead"})]}, {"tie": "bogus"},
                         owner="method 'greedy'")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg == "method 'greedy' option tie == 'bogus': must be one of 'lookahead', 'lowest'"


def test_unknown_option_lists_valid_ones():
    with pytest.raises(LeaderlabError, match=r"unknown option 'foo' for method 'm'; its options are: a, b"):
        validate_options({"a": [None], "b": [None]}, {"foo": 1}, owner="method 'm'")


def test_huge_values_are_shown_short():
    with pytest.raises(LeaderlabError) as exc:
        validate_option("x", "y" * 10_000, [Interval(int, 1, 2)], owner="m")
    assert len(str(exc.value)) < 200


def test_describe_bounds():
    assert Interval(int, 1, 2**31 - 1).text() == "an integer in [1, 2147483647]"
    assert Interval(int, 1, 10**7).text() == "an integer in [1, 10**7]"
    assert Interval(float, 0, math.inf, closed="right", inf=True).text() == "a number in (0, inf]"
    assert Interval(float, 0, None, closed="neither").text() == "a number > 0"


def test_observable_and_objective_declarations_checked():
    ob = Observable("settle_time", "s", "lower", "time to come to rest", time=True)
    assert ob.to_dict()["time"] is True
    with pytest.raises(TypeError):
        Observable("contacts", "", "fewer", "pairs")
    with pytest.raises(TypeError):
        Observable("not a name", "m", "lower", "x")
    with pytest.raises(TypeError):
        Observable("dist", "m", "lower", "x", time=True)  # a time is in seconds
    obj = Objective("rate", "1/s", "higher", "lambda_min(L_FF)", score=lambda net, leaders: 0.0)
    assert obj.to_dict() == {"name": "rate", "unit": "1/s", "better": "higher", "description": "lambda_min(L_FF)"}
    with pytest.raises(TypeError):
        Objective("rate", "1/s", "none", "x", score=len)


def test_statuses_fixed():
    assert check_status("converged") == "converged"
    assert {"converged", "max_steps", "leaderless", "diverged", "infeasible"} <= set(STATUSES)
    with pytest.raises(TypeError):
        check_status("nearly")


def test_tables_and_growing_names():
    from leaderlab._declare import Names, Table

    assert Table().accepts({"n_init": 4}) and not Table().accepts("x") and not Table().accepts({1: 2})
    registry = {"a": 1}
    c = Names(registry, what="a method", exclude={"b"})
    assert c.accepts("a") and not c.accepts("z")
    registry["z"] = 2
    registry["b"] = 3
    assert c.accepts("z") and not c.accepts("b")  # looked up when checked
    assert c.text() == "a method: a, z"


def test_infinity_round_trips_through_json():
    import json

    from leaderlab._declare import decode_json_options, json_safe

    declared = {"v_max": [Interval(float, 0, math.inf, closed="right", inf=True)],
                "tie": [Options({"lowest", "inf"})], "tol": [Interval(float, 0, 1)]}
    given = {"v_max": math.inf, "tie": "inf", "tol": 0.5, "nested": {"a": (-math.inf, np.float64(2.0))}}
    text = json.dumps(json_safe(given), allow_nan=False)  # strict JSON holds it
    assert json.loads(text)["v_max"] == "inf" and json.loads(text)["nested"]["a"] == ["-inf", 2.0]
    back = decode_json_options(declared, json.loads(text))
    assert back["v_max"] == math.inf and back["tie"] == "inf" and back["tol"] == 0.5
    # Only where the declaration admits infinity: elsewhere the string stays and is then refused.
    assert decode_json_options(declared, {"tol": "inf"})["tol"] == "inf"
    assert decode_json_options(declared, {"v_max": "Infinity"})["v_max"] == math.inf
    assert json_safe({"a": [1, 2.5, True, "x"]}) == {"a": [1, 2.5, True, "x"]}
    assert json_safe(math.nan) == "nan"


def test_objective_tie_tolerance_is_callable_or_none():
    assert Objective("o", "", "lower", "x", score=len).tie_tol is None
    with pytest.raises(TypeError):
        Objective("o", "", "lower", "x", score=len, tie_tol=0.1)


def test_unchecked_passes_any_value_through_unchanged():
    from leaderlab._declare import Unchecked, validate_options

    marker = object()
    out = validate_options({"x": [Unchecked()]}, {"x": marker}, owner="method 'm'")
    assert out["x"] is marker and Unchecked().text() == "any value"
