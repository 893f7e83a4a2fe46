"""How the feature ends round a hole are matched into edges (`tvfill_rs.curves`)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support.strategies import motion, offsets, seeds
from tvfill_rs.curves import _FeatureEnd, _matched_ends


def end(position, tangent) -> _FeatureEnd:
    position, tangent = np.asarray(position, float), np.asarray(tangent, float)
    tangent = tangent / np.linalg.norm(tangent)
    return _FeatureEnd(position, tangent, position[None])


def in_void(place) -> bool:
    return True


def on_surface(place) -> bool:
    return False


def turned(angle: float) -> np.ndarray:
    """The unit vector at `angle` degrees from x in the xy plane."""
    return np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle)), 0.0])


@settings(max_examples=40, deadline=None)
@given(
    seed=seeds,
    offset=offsets,
    lateral=st.floats(3.5, 5.0),
    twist=st.floats(-25.0, 25.0),
    order=st.permutations(range(4)),
)
def test_the_last_two_ends_are_each_others(seed, offset, lateral, twist, order):
    """Two edges cross a hole of 15 d (d = 1): one straight across its middle, its ends exact;
    one along its rim, 12 d long, its second end 3.5-5 d off the first's line and its tangent
    up to 25° off (a scan's rows 2-3 d apart where the edge meets the rim). Four ends are paired
    only within 30° and 2 d or a quarter of their distance aside, which the second edge's are
    not; with the other two paired, they can only be each other's: both edges are rebuilt,
    whatever the ends' order, moved and rotated."""
    rotation, translation = motion(seed, offset)
    first = [end([-15, -3, 0], [1, 0, 0]), end([15, -3, 0], [-1, 0, 0])]
    second = [end([-6, 13, 0], [1, 0, 0]), end([6, 13 + lateral, 0], -turned(twist))]
    ends = [(first + second)[i] for i in order]
    moved = [end(e.position @ rotation.T + translation, e.tangent @ rotation.T) for e in ends]
    matches = {frozenset((order[i], order[j])) for i, j in _matched_ends(moved, 1.0, on_surface)}
    assert matches == {frozenset((0, 1)), frozenset((2, 3))}


def test_ends_that_turn_away_stay_unpaired():
    """The last two ends are paired only as two ends alone would be, and only where the edge
    between them turns at most 45° or crosses the hole's void: an edge that would turn more
    than 120° between them (ends pointing away from each other) is none."""
    first = [end([-15, -3, 0], [1, 0, 0]), end([15, -3, 0], [-1, 0, 0])]
    away = [end([-6, 13, 0], turned(80)), end([6, 13, 0], turned(100))]
    assert _matched_ends(first + away, 1.0, in_void) == [(0, 1)]
    # Nor are two edges that leave a corner beside the hole (at x = -16): between their ends
    # an edge would turn 90° on the surface, though each tangent is 45° from the chord; across
    # the void it would be one.
    corner = [end([-16, 1, 0], [0, -1, 0]), end([-16, 0, 1], [0, 0, -1])]
    assert _matched_ends(first + corner, 1.0, on_surface) == [(0, 1)]
    assert _matched_ends(first + corner, 1.0, in_void) == [(0, 1), (2, 3)]
    # Alone, the strict test still pairs ends that meet it, and pairs nothing else.
    assert _matched_ends(first, 1.0, in_void) == [(0, 1)]
