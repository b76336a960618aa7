"""The pull LP's solver (`geometry.lp`): HiGHS called directly gives scipy's linprog answers
to the bit (the pull directions, and so the design, do not change with it), and None where
there is no optimum."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from moldtools.core.geometry.lp import linprog_min

LOWER, UPPER = np.array([-2.0, -2.0, -2.0, -np.inf]), np.array([2.0, 2.0, 2.0, 2.0])
C = np.array([0.0, 0.0, 0.0, -1.0])


def _cone(rng, n: int, rigid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A pull LP as s09 builds it: facet rows q d + t <= 1 around a nominal +z, rigid rows
    n d <= 0 (some with exact zeros), centre . d = 1."""
    q = rng.normal(size=(n, 3)) - [0.0, 0.0, 2.0]
    q /= np.linalg.norm(q, axis=1)[:, None]
    r = np.round(rng.normal(size=(rigid, 3)), 1) * [1.0, 0.0, 1.0]  # zeros in y
    r[:, 2] = -np.abs(r[:, 2]) - 0.1
    a_ub = np.vstack([np.hstack([q, np.ones((n, 1))]), np.hstack([r, np.zeros((rigid, 1))])])
    b_ub = np.concatenate([np.ones(n), np.zeros(rigid)])
    return a_ub, b_ub, np.array([[0.0, 0.0, 1.0, 0.0]])


def test_the_answers_are_scipys_to_the_bit():
    rng = np.random.default_rng(7)
    for k in range(200):
        a_ub, b_ub, a_eq = _cone(rng, int(rng.integers(4, 120)), int(rng.integers(0, 4)))
        ref = linprog(c=C, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[1.0],
                      bounds=[(-2.0, 2.0)] * 3 + [(None, 2.0)], method="highs")
        x = linprog_min(C, a_ub, b_ub, a_eq, np.array([1.0]), LOWER, UPPER)
        assert (ref.status == 0) == (x is not None), k
        if x is not None:
            assert np.array_equal(x, ref.x), (k, x, ref.x)
            assert np.all(a_ub @ x <= b_ub + 1e-7) and abs(x[2] - 1.0) < 1e-9


def test_no_optimum_is_none():
    # d . z = 1 while a rigid face forbids any +z move: infeasible
    a_ub = np.array([[0.0, 0.0, 1.0, 0.0]])
    assert linprog_min(C, a_ub, np.zeros(1), np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([1.0]), LOWER, UPPER) is None
    # and a cone that pins t: the optimum is the known one (t = 1 - q d at d = z)
    a_ub = np.array([[0.0, 0.0, 0.5, 1.0]])
    x = linprog_min(C, a_ub, np.ones(1), np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([1.0]), LOWER, UPPER)
    assert x is not None and x[3] == 0.5 and x[2] == 1.0
