"""Small dense linear programs solved by HiGHS directly (highspy).

The pull LPs (`s09_pull`) are thousands of problems of 4 variables and tens to hundreds of
rows. `scipy.optimize.linprog(method="highs")` spends ~60 % of each call checking and
converting its arguments and options (measured: 8.4 s of scipy against 3.4 s here for the
2,810 LPs of the 50k sample's design). The model is passed as scipy passes it (inequality rows,
then equality rows, column-wise without zeros; presolve on, dual simplex), to the same HiGHS
release scipy carries (requirements.lock), so the answers are scipy's to the bit.
"""

from __future__ import annotations

import threading

import highspy
import numpy as np

_local = threading.local()  # one solver per thread (the workbench runs steps in a worker thread)


def _solver() -> highspy.Highs:
    h = getattr(_local, "highs", None)
    if h is None:
        h = _local.highs = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("log_to_console", False)
        h.setOptionValue("presolve", "on")
        h.setOptionValue("simplex_strategy", 1)  # dual simplex, as scipy asks for
    return h


def linprog_min(c: np.ndarray, a_ub: np.ndarray, b_ub: np.ndarray, a_eq: np.ndarray, b_eq: np.ndarray,
                lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    """min c x s.t. a_ub x <= b_ub, a_eq x = b_eq, lower <= x <= upper (-inf/inf for none):
    the optimal x, or None if HiGHS finds no optimum (infeasible, unbounded)."""
    a = np.vstack([a_ub, a_eq]).astype(float)
    n_ub = len(a_ub)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = a.shape[1], a.shape[0]
    lp.col_cost_ = np.asarray(c, float)
    inf = highspy.kHighsInf
    lp.col_lower_ = np.where(np.isfinite(lower), lower, -inf).astype(float)
    lp.col_upper_ = np.where(np.isfinite(upper), upper, inf).astype(float)
    lp.row_lower_ = np.concatenate([np.full(n_ub, -inf), np.asarray(b_eq, float)])
    lp.row_upper_ = np.concatenate([np.asarray(b_ub, float), np.asarray(b_eq, float)])
    # column-wise, explicit zeros left out (as scipy's csc_array leaves them)
    nonzero = a.T != 0.0
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = a.shape[1], a.shape[0]
    lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(nonzero.sum(axis=1))]).astype(np.int32)
    lp.a_matrix_.index_ = np.nonzero(nonzero)[1].astype(np.int32)
    lp.a_matrix_.value_ = a.T[nonzero]
    h = _solver()
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.array(h.getSolution().col_value)
