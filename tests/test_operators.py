"""What the tuner does when someone else sets a parameter it tunes
(esc_tuner_node.operators), without ROS."""

import pytest

from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.operators import Overrides, Value
from esc_tuner_node.tuners import make_tuner


def overrides(policy="hold"):
    params = [TunedParameter("planner_node", "gamma", 0.0, 20.0, 8.0, 0.0007)]
    return Overrides(policy, make_tuner("esc", params, EscSettings(warmup_s=0.0, nominal_windows=1)))


def test_the_tuners_own_values_are_not_an_operators():
    o = overrides()
    o.sent([Value("planner_node", "gamma", 7.5)])
    assert o.changed("planner_node", "gamma", 7.5) is None
    assert o.changed("planner_node", "alpha", 3.0) is None  # not tuned here
    assert not o.held_by and o.put_back() == []


def test_an_operators_value_holds_until_resumed():
    o = overrides()
    o.sent([Value("planner_node", "gamma", 7.5)])
    said = o.changed("planner_node", "gamma", 4.25)
    assert said is not None and "holding" in said and o.held_by
    assert o.resume()[0] and not o.held_by
    assert o.resume() == (False, "not held")


def test_the_tuners_set_landing_after_the_operators_is_put_back():
    """The tuner sent 7.5, the operator set 4.25, then the tuner's 7.5 landed
    (in flight, or sent again): 4.25 is to be set again, once."""
    o = overrides()
    o.sent([Value("planner_node", "gamma", 7.5)])
    o.changed("planner_node", "gamma", 4.25)
    said = o.changed("planner_node", "gamma", 7.5)
    assert said is not None and "putting 4.25 back" in said
    assert o.put_back() == [Value("planner_node", "gamma", 4.25)]
    assert o.put_back() == []
    assert o.changed("planner_node", "gamma", 4.25) is None and o.held_by  # the put-back lands


def test_an_operators_later_sets_are_theirs_after_a_put_back():
    """After a put-back the operator sets 9, then 4.25 again: both are
    operators' values, nothing is put back, and the hold stays; after resume
    the operator's 4.25 holds again."""
    o = overrides()
    o.sent([Value("planner_node", "gamma", 7.5)])
    o.changed("planner_node", "gamma", 4.25)
    o.changed("planner_node", "gamma", 7.5)
    o.put_back()
    o.changed("planner_node", "gamma", 4.25)
    for value in (9.0, 4.25):
        said = o.changed("planner_node", "gamma", value)
        assert said is not None and "holding" in said and o.put_back() == []
    o.resume()
    said = o.changed("planner_node", "gamma", 4.25)
    assert said is not None and "holding" in said


def test_a_value_of_the_tuner_seen_already_is_not_a_late_set():
    """The tuner's 7.5 landed before the hold; an operator setting 8 and then
    7.5 again (copied from ``ros2 param get``) gets no put-back of 8."""
    o = overrides()
    o.sent([Value("planner_node", "gamma", 7.5)])
    assert o.changed("planner_node", "gamma", 7.5) is None
    o.changed("planner_node", "gamma", 8.0)
    o.changed("planner_node", "gamma", 7.5)
    assert o.put_back() == []


@pytest.mark.parametrize("policy", ["ignore", "recenter"])
def test_only_a_hold_puts_the_operators_value_back(policy):
    o = overrides(policy)
    o.sent([Value("planner_node", "gamma", 7.5)])
    assert o.changed("planner_node", "gamma", 4.25) is not None
    assert o.changed("planner_node", "gamma", 7.5) is None and o.put_back() == []


def test_after_resume_the_tuners_values_stand():
    o = overrides()
    o.sent([Value("planner_node", "gamma", 7.5)])
    o.changed("planner_node", "gamma", 4.25)
    o.resume()
    assert o.changed("planner_node", "gamma", 7.5) is None and o.put_back() == []
