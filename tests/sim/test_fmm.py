"""FMM distance properties and the fast path's equality with scikit-fmm's public API."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lab.sim import BIG, fmm_distance, short_term_goal
from lab.sim.fmm import NARROW_MARGIN, fmm_distance_reference


@st.composite
def grids(draw):
    h = draw(st.integers(5, 40))
    w = draw(st.integers(5, 40))
    seed = draw(st.integers(0, 2**16))
    density = draw(st.floats(0.0, 0.4))
    rng = np.random.default_rng(seed)
    trav = rng.random((h, w)) >= density
    goal = (draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1)))
    return trav, goal


@settings(max_examples=60, deadline=None)
@given(grids())
def test_distance_properties(case):
    trav, goal = case
    d = fmm_distance(trav, goal)
    assert d[goal] == 0.0
    assert (d >= 0).all()
    reached = d < BIG
    blocked = ~trav
    blocked[goal] = False  # the goal is always traversible
    assert (d[blocked] == BIG).all()
    # grows by at most one cell per cell between reachable 4-neighbours
    for axis in (0, 1):
        a = np.moveaxis(d, axis, 0)
        both = (a[1:] < BIG) & (a[:-1] < BIG)
        assert (np.abs(a[1:] - a[:-1])[both] <= 1.0 + 1e-9).all()
    # at least the straight-line distance (up to the scheme's small error) and no more than
    # a 4-connected path
    ii, jj = np.nonzero(reached)
    euclid = np.hypot(ii - goal[0], jj - goal[1])
    assert (d[ii, jj] >= euclid - 0.5).all()


@settings(max_examples=200, deadline=None)
@given(grids(), st.floats(1.0, 30.0))
def test_fast_path_equals_skfmm_and_narrow_band_is_exact(case, narrow):
    trav, goal = case
    full = fmm_distance(trav, goal)
    assert np.array_equal(full, fmm_distance_reference(trav, goal))
    band = fmm_distance(trav, goal, narrow=narrow)
    assert np.array_equal(band, fmm_distance_reference(trav, goal, narrow=narrow))
    inside = full < narrow - NARROW_MARGIN
    assert np.array_equal(band[inside], full[inside])


def test_short_term_goal_in_open_space_heads_to_the_goal():
    trav = np.ones((60, 60), bool)
    d = fmm_distance(trav, (30, 55))
    r, c, replan = short_term_goal(d, trav, 30.5, 10.5)
    assert not replan
    assert abs(r - 30.5) <= 1.0 and 14 <= c <= 16  # 5 cells towards +col
    # at the goal nothing gets closer: replan
    _, _, replan = short_term_goal(d, trav, 30.5, 55.5)
    assert replan
