"""The optimality system: Pontryagin's necessary conditions in reduced order.

Problem: minimise J = int_0^tf L dt, L = (1 - K) + K g(x, y, t), subject to
(x', y') = F(x, y, psi) = V a(psi; f_x, f_y) + w(x, y) (see :mod:`tfopt.core.eom`), free
final time, terminal condition (x, y)(tf) = target(tf).

Hamiltonian (eqs. 9, 59): H = L + lambda . F. With G = F_psi = V a_psi:

* optimality H_psi = 0 (eq. 18): lambda . G = 0, so lambda = mu n with n = (G2, -G1) / V;
  substituting into H gives mu = (H - L) / (n . F) (eqs. 19-22, 60-62);
* costates lambda' = -H_x (eqs. 24-26, 64-65): lambda' = -(K grad g + F_x^T lambda);
* heading (eqs. 38, 66): differentiating lambda . G = 0 along the extremal,
  psi' = -(lambda' . G + lambda . (G_x x' + G_y y')) / (lambda . G_psi), where
  lambda . G_psi = H_psi,psi > 0 is the Legendre-Clebsch condition and G_psi = -V a;
* Hamiltonian (eqs. 15-17): H' = dH/dt = K g_t (constant without moving threats);
* transversality (eqs. 14, 23, 63): with target velocity v_T, H(tf) = lambda(tf) . v_T,
  i.e. H(tf) = L (n . v_T) / (n . v_T - n . F), and H(tf) = 0 for a fixed target.

The paper's closed forms (the T, S, R coefficients) are the same equations expanded;
``derivation/reduced_order.py`` derives the heading equation symbolically the paper's way
(differentiating eq. 20 and equating it with eq. 25) and the tests check it against this one.

State layout of the reduced system: ``[x, y, H, psi, J]`` (J, the running cost, rides along).
State layout of the full system: ``[x, y, lambda_x, lambda_y, J]``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from tfopt.core.eom import direction, ground_velocity
from tfopt.core.fields import terrain, threat_penalty, wind
from tfopt.core.jit import kernel
from tfopt.core.trig import sincos


class Local(NamedTuple):
    """Everything the conditions need at one point (x, y, t) and heading psi.

    The running cost and its gradient, the ground velocity F = V a + w, the unit normal n of
    G = F_psi and n . F, the directions a and a_psi with their partials in (f_x, f_y), the
    wind and its gradient, and the terrain's second derivatives.
    """

    L: float  # running cost (1 - K) + K g
    Lx: float  # K g_x
    Ly: float  # K g_y
    Lt: float  # K g_t
    F1: float  # ground velocity F = V a + w
    F2: float
    n1: float  # n = (G2, -G1) / V
    n2: float
    nF: float  # n . F
    a1: float  # a(psi)
    a2: float
    b1: float  # a_psi
    b2: float
    u: float  # wind and its gradient
    v: float
    ux: float
    uy: float
    vx: float
    vy: float
    fxx: float  # terrain second derivatives
    fxy: float
    fyy: float
    a1p: float  # partials of a in p = f_x and q = f_y
    a1q: float
    a2p: float
    a2q: float
    b1p: float  # partials of a_psi in p and q
    b1q: float
    b2p: float
    b2q: float


@kernel(inline="always")
def local_values(x, y, t, psi, V, K, eom, fld):
    """:class:`Local` at (x, y, t, psi), in one pass over the fields."""
    f, fx, fy, fxx, fxy, fyy = terrain(x, y, fld)
    p, px, py, pt = threat_penalty(x, y, t, fld)
    u, v, ux, uy, vx, vy = wind(x, y, fld)
    s, c = sincos(psi)
    a1, a2, a1p, a1q, a2p, a2q = direction(eom, c, s, fx, fy)
    b1, b2, b1p, b1q, b2p, b2q = direction(eom, -s, c, fx, fy)
    F1, F2 = ground_velocity(V, a1, a2, u, v)
    # n = (G2, -G1) / V with G = V a_psi = V (b1, b2)
    n1 = b2
    n2 = -b1
    return Local(L=1.0 - K + K * (f + p), Lx=K * (fx + px), Ly=K * (fy + py), Lt=K * pt,
                 F1=F1, F2=F2, n1=n1, n2=n2, nF=n1 * F1 + n2 * F2,
                 a1=a1, a2=a2, b1=b1, b2=b2, u=u, v=v, ux=ux, uy=uy, vx=vx, vy=vy,
                 fxx=fxx, fxy=fxy, fyy=fyy, a1p=a1p, a1q=a1q, a2p=a2p, a2q=a2q,
                 b1p=b1p, b1q=b1q, b2p=b2p, b2q=b2q)


@kernel(inline="always")
def _chain(V, d1p, d1q, d2p, d2q, loc):
    """x and y partials of V d(f_x, f_y), given d's partials in p = f_x and q = f_y, by the
    chain rule through the terrain's second derivatives: ``(d1_x, d2_x, d1_y, d2_y)``."""
    return (V * (d1p * loc.fxx + d1q * loc.fxy), V * (d2p * loc.fxx + d2q * loc.fxy),
            V * (d1p * loc.fxy + d1q * loc.fyy), V * (d2p * loc.fxy + d2q * loc.fyy))


@kernel(inline="always")
def flow_jacobian(V, loc):
    """Partials of F = V a + w: ``(F1_x, F2_x, F1_y, F2_y)``."""
    d1x, d2x, d1y, d2y = _chain(V, loc.a1p, loc.a1q, loc.a2p, loc.a2q, loc)
    return d1x + loc.ux, d2x + loc.vx, d1y + loc.uy, d2y + loc.vy


@kernel(inline="always")
def _heading_jacobian(V, loc):
    """Partials of G = F_psi = V a_psi (the wind does not depend on psi):
    ``(G1_x, G2_x, G1_y, G2_y)``."""
    return _chain(V, loc.b1p, loc.b1q, loc.b2p, loc.b2q, loc)


@kernel()
def costates(x, y, t, H, psi, V, K, eom, fld):
    """lambda = mu n from H and psi (eqs. 20-21, 61-62). Returns ``(lambda_x, lambda_y, nF)``.

    ``nF`` = n . F > 0 wherever the wind is slower than the airspeed; callers treat
    ``nF <= 0`` as leaving the domain of the reduced formulation.
    """
    loc = local_values(x, y, t, psi, V, K, eom, fld)
    mu = (H - loc.L) / loc.nF
    return mu * loc.n1, mu * loc.n2, loc.nF


@kernel()
def reduced_rhs(t, st, V, K, eom, fld, out):
    """Right-hand side of the reduced-order system, state ``[x, y, H, psi, J]``.

    Writes the derivatives into ``out`` and returns n . F (see :func:`costates`).
    """
    return reduced_rhs_inline(t, st, V, K, eom, fld, out)


@kernel(inline="always")
def reduced_rhs_inline(t, st, V, K, eom, fld, out):
    """:func:`reduced_rhs`, inlined where it is called (one body, no call cost)."""
    out[0], out[1], out[2], out[3], out[4], nF = reduced_rates(t, st[0], st[1], st[2], st[3],
                                                               V, K, eom, fld)
    return nF


@kernel(inline="always")
def reduced_rates(t, x, y, H, psi, V, K, eom, fld):
    """:func:`reduced_rhs` of the state (x, y, H, psi) held in scalars: ``(x', y', H', psi',
    J', n . F)`` (the integrator's step keeps its stages in registers this way)."""
    loc = local_values(x, y, t, psi, V, K, eom, fld)
    mu = (H - loc.L) / loc.nF
    l1 = mu * loc.n1
    l2 = mu * loc.n2
    F1x, F2x, F1y, F2y = flow_jacobian(V, loc)
    dl1 = -(loc.Lx + l1 * F1x + l2 * F2x)
    dl2 = -(loc.Ly + l1 * F1y + l2 * F2y)
    G1 = V * loc.b1
    G2 = V * loc.b2
    G1x, G2x, G1y, G2y = _heading_jacobian(V, loc)
    h_psipsi = -V * (l1 * loc.a1 + l2 * loc.a2)
    num = (dl1 * G1 + dl2 * G2 + l1 * (G1x * loc.F1 + G1y * loc.F2)
           + l2 * (G2x * loc.F1 + G2y * loc.F2))
    return loc.F1, loc.F2, loc.Lt, -num / h_psipsi, loc.L, loc.nF


@kernel()
def terminal_hamiltonian(x, y, t, psi, vtx, vty, V, K, eom, fld):
    """The Hamiltonian the transversality condition demands at arrival (eqs. 14, 23, 63)."""
    loc = local_values(x, y, t, psi, V, K, eom, fld)
    nvt = loc.n1 * vtx + loc.n2 * vty
    return loc.L * nvt / (nvt - loc.nF)


@kernel()
def optimal_heading(x, y, lx, ly, eom, fld):
    """psi minimising lambda . a(psi): a = M (cos, sin), so lambda . a = alpha cos + beta sin."""
    fx, fy = terrain(x, y, fld)[1:3]
    m11, m21 = direction(eom, 1.0, 0.0, fx, fy)[:2]
    m12, m22 = direction(eom, 0.0, 1.0, fx, fy)[:2]
    alpha = lx * m11 + ly * m21
    beta = lx * m12 + ly * m22
    return math.atan2(-beta, -alpha)


@kernel()
def full_rhs(t, st, V, K, eom, fld, out):
    """State-costate system ``[x, y, lambda_x, lambda_y, J]`` with psi = argmin H.

    Independent of the reduced-order algebra: used to cross-check it. Returns H.
    """
    x, y, l1, l2 = st[0], st[1], st[2], st[3]
    psi = optimal_heading(x, y, l1, l2, eom, fld)
    loc = local_values(x, y, t, psi, V, K, eom, fld)
    F1x, F2x, F1y, F2y = flow_jacobian(V, loc)
    out[0] = loc.F1
    out[1] = loc.F2
    out[2] = -(loc.Lx + l1 * F1x + l2 * F2x)
    out[3] = -(loc.Ly + l1 * F1y + l2 * F2y)
    out[4] = loc.L
    return loc.L + l1 * loc.F1 + l2 * loc.F2
