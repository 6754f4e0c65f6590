"""The batched root finders (tfopt.solvers.roots) and the continuation of the miss = 0 curves
(tfopt.solvers.trace) on functions whose roots are known in closed form."""

import math

import numpy as np

from tfopt.core.layout import STATUS_ARRIVED, SUMMARY_COLUMNS
from tfopt.solvers.levels import _same_curves
from tfopt.solvers.roots import NewtonState, _line_search, illinois_batch, newton_batch
from tfopt.solvers.trace import trace_curves

ROOT_TOL = 1e-10


def test_illinois_finds_bracketed_roots_of_several_functions_at_once():
    # cos(x) = x (the Dottie number 0.7390851332151607), x^3 = 2, exp(x) = 3
    funs = [lambda x: np.cos(x) - x, lambda x: x ** 3 - 2.0, lambda x: np.exp(x) - 3.0]
    a, b = np.array([0.0, 1.0, 0.0]), np.array([1.0, 2.0, 2.0])

    def fun(idx, x):
        return np.array([funs[i](xi) for i, xi in zip(idx, x)])

    roots = illinois_batch(fun, a, b, fun(range(3), a), fun(range(3), b), xtol=1e-14)
    np.testing.assert_allclose(roots, [0.7390851332151607, 2 ** (1 / 3), math.log(3.0)],
                               rtol=0, atol=ROOT_TOL)


def test_illinois_gives_up_on_a_jump_only_when_asked():
    # a sign change across a jump (no root) and a steep but continuous root (tanh)
    def fun(idx, x):
        return np.where(np.asarray(idx) == 0, np.where(x < 0.3, 1.0, -1.0) + 0.1 * x,
                        np.tanh(200.0 * (x - 0.3)))

    a, b = np.zeros(2), np.ones(2)
    fa, fb = fun([0, 1], a), fun([0, 1], b)
    calls = []

    def counted(idx, x):
        calls.append(len(idx))
        return fun(idx, x)

    with_jumps = illinois_batch(counted, a, b, fa, fb, xtol=1e-9, maxiter=40, ftol=1e-9,
                                jumps=True)
    assert math.isnan(with_jumps[0])  # the jump is given up
    assert abs(with_jumps[1] - 0.3) < 1e-9  # the steep root is kept
    plain = illinois_batch(fun, a, b, fa, fb, xtol=1e-9, maxiter=40, ftol=1e-9)
    assert abs(plain[0] - 0.3) < 1e-6  # converges onto the jump, as before (no root)
    assert len(calls) < 40  # the jump stopped early


def _circle_line(z, idx):
    """x^2 + y^2 = 1 and y = x / 2: roots +-(2, 1) / sqrt(5)."""
    return np.column_stack([z[:, 0] ** 2 + z[:, 1] ** 2 - 1.0, z[:, 1] - 0.5 * z[:, 0]])


def test_newton_batch_converges_from_many_starts_and_merges_them():
    rng = np.random.default_rng(3)
    starts = np.vstack([rng.normal([1.0, 0.4], 0.3, (6, 2)),
                        rng.normal([-1.0, -0.4], 0.3, (6, 2))])
    z, ok = newton_batch(_circle_line, starts, np.zeros(12, np.int64), 1e-12)
    assert ok.any()
    root = np.array([2.0, 1.0]) / math.sqrt(5.0)
    for zi in z[ok]:
        assert min(np.abs(zi - root).max(), np.abs(zi + root).max()) < 1e-10
    assert (z[ok, 0] > 0).any() and (z[ok, 0] < 0).any()


def test_line_search_takes_the_longest_descending_step():
    # trials with x <= 0.71 do not "arrive" (NaN): from x = 0.8 along the step -0.8 the
    # longest step that descends is 1/16 of it (several lengths are tried per batch)
    def residual(z, idx):
        return np.column_stack([np.where(z[:, 0] > 0.71, z[:, 0], np.nan), z[:, 1]])

    z = np.array([[0.8, 0.0]])
    st = NewtonState(z, residual(z, [0]), np.full((1, 2, 2), np.nan), np.zeros(1, bool),
                     np.ones(1, bool), np.zeros(1, bool), np.zeros(1, np.int64))
    stuck = _line_search(residual, st, np.array([0]), np.array([[-0.8, 0.0]]), False, 1e-4)
    assert stuck.size == 0
    assert st.z[0, 0] == 0.8 - 0.8 / 16


class _CurveProblem:
    """A stand-in for a shooting problem whose miss vanishes on the curve
    psi0 = 0.2 + 0.3 H0 (and, on branch 1, nowhere), with transversality error H0 - 0.1."""

    distance, L0 = 1.0, 1.0

    def __init__(self):
        self.evaluations = 0

    def evaluate_batch(self, h0, psi0, step=1, branch=None):
        h0 = np.broadcast_to(np.asarray(h0, float), np.shape(psi0))
        psi0 = np.asarray(psi0, float)
        out = np.full((psi0.size, len(SUMMARY_COLUMNS)), np.nan)
        out[:, SUMMARY_COLUMNS.index("status")] = STATUS_ARRIVED
        out[:, SUMMARY_COLUMNS.index("miss")] = np.sin(psi0 - 0.2 - 0.3 * h0)
        out[:, SUMMARY_COLUMNS.index("h_error")] = h0 - 0.1
        self.evaluations += psi0.size
        return out


def test_a_known_curve_is_followed_between_scanned_levels():
    hs = np.linspace(-1.0, 1.0, 9)
    levels = {0: {0: (np.array([0.2 - 0.3]), np.array([-1.1]))},
              8: {0: (np.array([0.2 + 0.3]), np.array([0.9]))}}
    problem = _CurveProblem()
    lost = trace_curves(problem, hs, levels, [0, 8], 1e-12)
    assert not lost
    for k in range(1, 8):
        psi, err = levels[k][0]
        assert psi.size == 1  # found once, from below, not again from above
        assert abs(psi[0] - (0.2 + 0.3 * hs[k])) < 1e-9
        assert abs(err[0] - (hs[k] - 0.1)) < 1e-12


def test_curves_that_appear_between_levels_do_not_agree():
    reach = 0.2
    assert _same_curves(np.array([0.1, 1.0]), np.array([0.15, 1.05]), reach)
    assert not _same_curves(np.array([0.1]), np.array([0.15, 1.05]), reach)  # one appears
    assert not _same_curves(np.array([0.1]), np.array([0.5]), reach)  # moved too far
    assert not _same_curves(np.array([0.1, 0.12]), np.array([0.11, 1.0]), reach)
