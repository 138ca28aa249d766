"""docs/results/diagnostics/reading_budget.py: the scripted expert with misread place targets.

Its table only means something if the expert with no reading error still succeeds, and if an
error in the reading moves the cup by that much: a misread just inside COVER_TOL still covers,
one just outside it does not, and the stack's error is measured from the covering cup.
"""

from __future__ import annotations

import numpy as np
import pytest

import hamlet_sim
from hamlet_sim.world import COVER_TOL, STACK_TOL


@pytest.fixture(scope="module")
def budget(diagnostic):
    return diagnostic("reading_budget")


@pytest.fixture()
def env():
    return hamlet_sim.make("CoverAndStack")


def test_no_reading_error_covers_and_stacks(budget, env) -> None:
    for seed in range(50000, 50003):
        assert budget.run_episode(env, seed, np.zeros((2, 2))) == (True, True), f"seed {seed}"


def test_a_misread_cover_lands_where_it_was_aimed(budget, env) -> None:
    inside = np.array([[COVER_TOL - 0.005, 0.0], [0.0, 0.0]])
    outside = np.array([[0.0, -(COVER_TOL + 0.005)], [0.0, 0.0]])
    assert budget.run_episode(env, 50000, inside) == (True, True)
    assert budget.run_episode(env, 50000, outside) == (False, False)


def test_the_stack_error_is_measured_from_the_covering_cup(budget, env) -> None:
    # the cover misread by 0.02 and the stack aimed 0.02 further: 0.02 from the cup it stacks
    # on (inside STACK_TOL) though 0.04 from the cube
    errors = np.array([[0.02, 0.0], [0.02, 0.0]])
    assert budget.run_episode(env, 50001, errors) == (True, True)
    missed = np.array([[0.0, 0.0], [STACK_TOL + 0.005, 0.0]])
    assert budget.run_episode(env, 50001, missed) == (True, False)


def test_errors_are_drawn_per_episode_and_scale_with_sigma(budget) -> None:
    a, b = budget.draw_errors(7, 0.01), budget.draw_errors(7, 0.02)
    assert a.shape == (2, 2)
    np.testing.assert_allclose(b, 2 * a)
    assert not np.allclose(budget.draw_errors(8, 0.01), a)
