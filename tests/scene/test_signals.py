import numpy as np
import pytest

from bayes_casnsc.scene import SignalState, SignalTimeline

R, G, Y, U = (int(s) for s in SignalState)


def test_piecewise_constant_vectorised_queries():
    tl = SignalTimeline({"P1": [(0, "green"), (10, "yellow"), (13, "red"), (30, "green")]},
                        t_end=40)
    t = np.array([-1, 0, 5, 10, 12.9, 13, 29.99, 30, 40, 40.1])
    np.testing.assert_array_equal(tl.state("P1", t), [U, G, G, Y, Y, R, R, G, G, U])
    assert tl.states(["P1", "P1"], [5.0]).shape == (1, 2)


def test_repeated_rows_collapse_and_conflicts_fail():
    tl = SignalTimeline({"a": [(0, 0), (0, 0), (5, 0), (7, 1)]})
    np.testing.assert_array_equal(tl.change_times("a"), [0, 7])
    with pytest.raises(ValueError, match="two different states"):
        SignalTimeline({"a": [(0, 0), (0, 1)]})
    with pytest.raises(ValueError, match="unknown signal state"):
        SignalTimeline({"a": [(0, "purple")]})
    with pytest.raises(KeyError, match="'b' is not in the timeline"):
        tl.state("b", 0.0)


def test_dict_round_trip():
    tl = SignalTimeline({"a": [(0, "red"), (3, "green")], "b": [(1, "yellow")]}, t_end=9)
    back = SignalTimeline.from_dict(tl.to_dict())
    t = np.linspace(-1, 10, 50)
    for s in ("a", "b"):
        np.testing.assert_array_equal(back.state(s, t), tl.state(s, t))
