"""One operator across the pose tracker's tracks: a new track where the operator stood, soon
after they were last seen, is them found again; anything else is a new person."""

from __future__ import annotations

import numpy as np
import pytest

from services.pointer.operator import OperatorContinuity, shoulders_centre
from tests.helpers.pointer_scene import INTR, depth_with, person_at

HERE = np.array([0.0, -0.2, 1.6])


def test_the_first_track_names_the_operator_and_keeps_it() -> None:
    c = OperatorContinuity(max_move_m=0.4, max_gap_s=5.0)
    assert c.observe(None, HERE, 0.0) is None  # no track yet: no one
    assert c.observe(7, HERE, 1.0) == 7
    assert c.observe(7, HERE + 0.3, 2.0) == 7  # the same track, wherever it goes
    assert c.observe(None, None, 3.0) == 7  # a backend without tracks keeps who it was


def test_a_new_track_close_and_soon_is_the_operator_found_again() -> None:
    c = OperatorContinuity(max_move_m=0.4, max_gap_s=5.0)
    c.observe(7, HERE, 10.0)
    assert c.observe(8, HERE + np.array([0.2, 0.0, 0.2]), 14.0) == 7  # 0.28 m, 4 s later
    assert c.identity_of(8) == 7 and c.identity_of(7) == 7
    # found again from where the newer track was last seen, not the first
    assert c.observe(9, HERE + np.array([0.5, 0.0, 0.2]), 15.0) == 7
    assert c.identity_of(42) == 42  # a track never seen is its own


@pytest.mark.parametrize(
    ("where", "stamp", "why"),
    [
        (HERE + np.array([0.45, 0.0, 0.0]), 11.0, "farther than max_move_m"),
        (HERE, 15.5, "later than max_gap_s"),
        (None, 11.0, "where it stands is unknown"),
    ],
)
def test_any_other_new_track_is_a_new_operator(
    where: np.ndarray | None, stamp: float, why: str
) -> None:
    c = OperatorContinuity(max_move_m=0.4, max_gap_s=5.0)
    c.observe(7, HERE, 10.0)
    assert c.observe(8, where, stamp) == 8, why
    assert c.identity_of(7) == 7  # the old operator's tracks are no longer this one's


def test_a_new_operator_whose_place_is_unknown_is_not_placed_where_the_last_one_stood() -> None:
    c = OperatorContinuity(max_move_m=0.4, max_gap_s=5.0)
    c.observe(7, HERE, 10.0)
    assert c.observe(8, None, 11.0) == 8
    assert c.observe(9, HERE, 11.5) == 9  # nothing says 9 stands where 8 does


def test_the_last_sighting_counts_even_without_a_place() -> None:
    c = OperatorContinuity(max_move_m=0.4, max_gap_s=5.0)
    c.observe(7, HERE, 10.0)
    c.observe(7, None, 14.0)  # seen, shoulders in a depth hole: the place stays, the time moves
    assert c.observe(8, HERE, 18.0) == 7


def test_bounds_say_what_to_fix() -> None:
    with pytest.raises(ValueError, match="max_move_m"):
        OperatorContinuity(max_move_m=-1.0, max_gap_s=5.0)
    with pytest.raises(ValueError, match="max_gap_s"):
        OperatorContinuity(max_move_m=0.4, max_gap_s=float("nan"))


def test_shoulders_centre_is_the_mean_of_the_shoulders_that_deproject() -> None:
    both = {
        "left_shoulder": np.array([-0.2, -0.2, 0.9]),
        "right_shoulder": np.array([0.2, -0.2, 1.1]),
    }
    centre = shoulders_centre(person_at(both), INTR, depth_with(both), 0.001, 0.3, 5)
    assert centre is not None and np.allclose(centre, [0.0, -0.2, 1.0], atol=0.005)
    one = {"right_shoulder": both["right_shoulder"]}
    centre = shoulders_centre(person_at(one), INTR, depth_with(one), 0.001, 0.3, 5)
    assert centre is not None and np.allclose(centre, one["right_shoulder"], atol=0.005)
    faint = person_at(both, score=0.1)
    assert shoulders_centre(faint, INTR, depth_with(both), 0.001, 0.3, 5) is None
    nobody = person_at({"nose": np.array([0.0, -0.3, 1.0])})
    assert shoulders_centre(nobody, INTR, depth_with(both), 0.001, 0.3, 5) is None
