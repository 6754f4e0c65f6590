"""The global scan's refinement rule (tfopt.solvers.scan.dips) on known miss functions."""

import math

import numpy as np

from tfopt.solvers.scan import dips as _dips


def _flagged_span(psi, flags):
    right = np.append(psi[1:], psi[0] + 2 * math.pi)
    return [(psi[i], right[i]) for i in np.flatnonzero(flags)]


def test_a_pair_of_roots_between_samples_is_flagged():
    psi = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    roots = (0.300, 0.310)  # both inside one sampling interval: no sign change is seen
    m = ((psi - roots[0]) * (psi - roots[1]))[:, None]
    assert np.all(np.sign(m[:, 0]) > 0)
    spans = _flagged_span(psi, _dips(psi, m))
    assert any(lo <= roots[0] and roots[1] <= hi for lo, hi in spans)


def test_smooth_miss_with_plain_sign_changes_is_not_refined():
    psi = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    m = np.sin(psi + 0.37)[:, None] * 0.01  # no sample sits on a root
    assert not _dips(psi, m).any()


def test_edge_of_arrivals_and_a_jump_are_flagged():
    psi = np.linspace(-math.pi, math.pi, 32, endpoint=False)
    m = np.full((32, 2), 0.01)
    m[:, 0] = 0.01 * psi
    m[10:14, 0] = np.nan  # these headings do not arrive
    m[20:, 1] = 0.5  # the arrival jumps to another pass between samples 19 and 20
    flags = _dips(psi, np.ascontiguousarray(m))
    assert flags[9] and flags[13] and flags[19]
    assert not flags[25]


def test_a_sample_near_zero_beside_a_sign_change_is_refined():
    # the miss crosses zero at 0.30, comes back above zero over (0.33, 0.34) and falls again:
    # samples at 0.2, 0.3385, 0.35 see one sign change only, with a near-zero sample beside it
    psi = np.array([-1.0, 0.2, 0.3385, 0.35, 1.0])
    m = np.array([[2.0], [1.0], [0.01], [-1.0], [-2.0]])
    flags = _dips(psi, m)
    assert flags[1]  # the interval (0.2, 0.3385) that hides the crossing and the window
    m_far = m.copy()
    m_far[2] = 0.5  # not near zero: a plain crossing, nothing to refine
    assert not _dips(psi, m_far)[1]
