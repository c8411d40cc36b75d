"""The comparison of time-domain verdicts with the continuation, on hand-made documents whose
answers are known: the unstable intervals of a branch, and the boundary between branches."""

from __future__ import annotations

import math

import pytest

from harness.hopf_region import interval_edges, unstable_intervals
from harness.verify import compare


def branch(level: float, ps: list[float], stable: list[bool], labels: dict[int, str]) -> dict:
    return {"fixed": {"c": level}, "points": [{"p": p, "stable": s, "label": labels.get(i)}
                                               for i, (p, s) in enumerate(zip(ps, stable))]}


# c = 4: HB at 2 and 6 (stored as points of their own, stable=True as the continuation marks
# them); c = 8: HB at 4 and 10, unstable up to the branch's end 12 after a point at 11.
LOW = branch(4.0, [0, 2, 3, 5, 6, 8], [True, True, False, False, True, True], {1: "HB", 4: "HB"})
HIGH = branch(8.0, [0, 4, 6, 10, 11, 12], [True, True, False, True, False, False], {1: "HB", 3: "HB"})
SWEEP = {"parameter": "V", "across": "c", "branches": [HIGH, LOW]}


def test_unstable_intervals_end_at_the_bifurcations_and_the_branch_end() -> None:
    assert unstable_intervals(LOW) == [(2, 6)]
    # HIGH: unstable from the HB at 4 to the HB at 10, and again from there to the end at 12
    assert unstable_intervals(HIGH) == [(4, 10), (10, 12)]
    assert interval_edges(HIGH) == [(4, 10, True, True), (10, 12, True, False)]


def run(v: float, c: float, verdict: str) -> dict:
    return {"V": v, "c": c, "verdict": verdict}


def test_runs_on_a_branch_and_between_branches() -> None:
    verify = {"axes": ["V", "c"], "runs": [run(4.0, 4.0, "u"), run(7.0, 4.0, "s"), run(2.1, 4.0, "u"),
                                           run(3.5, 6.0, "u"), run(2.5, 6.0, "s")]}
    # at c = 6 the two branches have different numbers of intervals: the nearer (a tie goes
    # to the upper one) decides, so [4, 10] and [10, 12]
    c = compare(verify, SWEEP)
    assert [x.predicted_stable for x in c] == [False, True, False, True, True]
    assert [x.agrees for x in c] == [True, True, True, False, True]
    assert c[0].distance == pytest.approx(min(2 / 2, 2 / 6))
    assert c[2].distance == pytest.approx(0.05)  # 2.1 is 5 % from the HB at 2
    assert c[3].distance == pytest.approx(0.5 / 4)


def test_interpolated_boundary_between_branches_with_equal_intervals() -> None:
    other = branch(8.0, [0, 4, 6, 10, 12], [True, True, False, True, True], {1: "HB", 3: "HB"})
    sweep = {"parameter": "V", "across": "c", "branches": [LOW, other]}
    # at c = 5 (a quarter of the way): the interval [2 + 0.25 * 2, 6 + 0.25 * 4] = [2.5, 7]
    c = compare({"axes": ["V", "c"], "runs": [run(2.4, 5.0, "s"), run(6.9, 5.0, "u")]}, sweep)
    assert [x.predicted_stable for x in c] == [True, False]
    assert c[0].distance == pytest.approx(0.1 / 2.5) and c[1].distance == pytest.approx(0.1 / 7)
    assert all(x.agrees for x in c)


def test_a_grid_without_the_sweeps_parameters_is_refused() -> None:
    with pytest.raises(ValueError, match="lacks"):
        compare({"axes": ["V", "Fz"], "runs": []}, SWEEP)
    assert math.isinf(compare({"axes": ["V", "c"], "runs": [run(1.0, 4.0, "s")]},
                              {**SWEEP, "branches": [branch(4.0, [0, 1], [True, True], {})]})[0].distance)
