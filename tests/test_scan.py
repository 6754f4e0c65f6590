"""The global scan: its refinement rule (tfopt.solvers.scan.dips) on known miss functions, and
its windows (a scan limited to heading intervals) against a whole scan."""

import math

import numpy as np

from tfopt.problem import ShootingProblem
from tfopt.solvers.roots import wrap
from tfopt.solvers.scan import bracketed_roots, scan, window_headings
from tfopt.solvers.scan import dips as _dips

from .conftest import scenario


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


def test_a_sign_change_the_samples_do_not_resolve_is_refined():
    # random Jacksboro case 100162 (benchmarks/reliability.py, DEM kind): over one 0.125 deg
    # interval the miss fell from +0.15 D to -0.05 D through three roots, the cheapest not
    # the one the bracket's Illinois finds. A sign change over which the miss changes by
    # more than UNRESOLVED_CHANGE of D is refined; a sign change of a smoothly sampled miss
    # (sin, change 0.1 * 0.1 rad per interval) is not
    from tfopt.solvers.scan import UNRESOLVED_CHANGE

    psi = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    m = (0.1 * np.sin(psi + 0.37))[:, None]
    i = int(np.searchsorted(psi, 1.0))
    assert not _dips(psi, m)[i]
    # a steep ramp through zero, equally steep on either side (so that no jump shows):
    # refined where it crosses zero if the change there exceeds UNRESOLVED_CHANGE
    for scale, refined in ((1.2, True), (0.9, False)):
        ramp = m.copy()
        ramp[i - 1:i + 3, 0] = scale * UNRESOLVED_CHANGE * np.array([1.5, 0.5, -0.5, -1.5])
        assert _dips(psi, np.ascontiguousarray(ramp))[i] == refined


def test_a_narrow_island_of_arrivals_is_refined_throughout():
    # random Jacksboro case 300036 (benchmarks/reliability.py, DEM kind): the optimum's
    # extremals arrive only over a 1 deg run of headings, between headings that are cut,
    # and their miss changes sign every tenth of a degree there; the smooth samples the
    # scan has of it show nothing. Every interval of such a run narrower than ISLAND_WIDTH
    # is refined; of a wider run only its edges are
    from tfopt.solvers.scan import ISLAND_WIDTH

    step = ISLAND_WIDTH / 5
    psi = -1.0 + step * np.arange(40)
    m = np.full((40, 1), np.nan)
    m[10:13, 0] = [-0.30, -0.31, -0.32]  # between non-arrivals 4 steps apart
    m[20:32, 0] = np.linspace(-0.3, -0.4, 12)  # a wide run
    flags = _dips(psi, np.ascontiguousarray(m))
    assert flags[9:13].all()  # the edges and every interval inside the narrow run
    assert flags[19] and flags[31]  # the wide run's edges
    assert not flags[21:30].any()  # but not its inside
    m[8:10, 0] = [-0.28, -0.29]  # two more arrivals: 6 steps, wider than ISLAND_WIDTH
    flags = _dips(psi, np.ascontiguousarray(m))
    assert flags[7] and flags[12] and not flags[9:12].any()


def test_window_headings_are_the_circle_s_samples_inside_the_window():
    n = 120
    circle = np.linspace(-math.pi, math.pi, n, endpoint=False)
    inside = window_headings(n, -1.0, 0.5)
    np.testing.assert_allclose(inside, circle[(circle >= -1.0) & (circle <= 0.5)], atol=1e-12)
    past = window_headings(n, 2.9, 3.6)  # reaches past +pi: the samples there, unwrapped
    assert np.all(np.diff(past) > 0) and past[0] >= 2.9 and past[-1] <= 3.6
    assert past[-1] > math.pi
    np.testing.assert_allclose(np.sort(np.remainder(past + math.pi, 2 * math.pi) - math.pi),
                               np.sort(circle[(circle >= 2.9) | (circle <= 3.6 - 2 * math.pi)]),
                               atol=1e-12)


def test_a_scan_limited_to_windows_finds_the_whole_scan_s_roots_there():
    # the hill with H0 = 0: a whole scan, then one limited to windows about two of its
    # roots (one window reaching past +-pi): the same roots inside the windows, none outside
    problem = ShootingProblem.from_scenario(scenario())
    hs = np.zeros(1)
    whole, whole_info = scan(problem, hs, 120)
    psi = np.sort([ev.psi0 for ev in bracketed_roots(problem, hs, whole)])
    assert psi.size >= 2
    # the second window lies wholly past +pi, about psi[0] + 2 pi
    past = psi[0] + 2 * math.pi
    wins = [(psi[-1] - 0.3, psi[-1] + 0.3), (past - 0.3, past + 0.3)]
    brackets, info = scan(problem, hs, 120, {0: wins})
    assert info["scan_points"] < whole_info["scan_points"]
    part = np.sort([wrap(ev.psi0) for ev in bracketed_roots(problem, hs, brackets)])

    def within(p):
        return any(lo <= p <= hi or lo <= p + 2 * math.pi <= hi for lo, hi in wins)

    expected = np.array([p for p in psi if within(p)])
    assert expected.size >= 2 and part.size == expected.size
    np.testing.assert_allclose(part, expected, atol=1e-9)
