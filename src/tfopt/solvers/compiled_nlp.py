"""The collocation NLP of :mod:`tfopt.solvers.transcription`, compiled: IPOPT through its C
interface, with C callbacks.

CasADi's expanded NLP evaluates its derivatives in CasADi's virtual machine, about 750
instructions per collocation point and IPOPT iteration, two thirds of IPOPT's wall time on a
30 km route; generating C for it writes out every point (30 MB of C at 96 intervals, beyond
what a compiler digests in minutes). Here only the physics of one point is generated as C
(by CasADi, from the same SX expressions: its values, its Jacobian in (x, y, psi, t) and the
Hessian of a weighted sum of its outputs), and the Hermite-Simpson structure around it (the
defects, the objective, their sparse Jacobian and the Hessian of the Lagrangian) is written
out once in :data:`_TEMPLATE`, looping over the points. IPOPT is the one CasADi ships
(``libipopt``, its header ``IpStdCInterface.h``), so the two paths solve the same NLP with the
same solver and options.

The shared library is built by the system's C compiler (``cc``) once per physics (EOM, the
hills and vortices, threat slots; the airspeed, K, the base height and the affine wind are
parameters) and kept on disk under :func:`cache_dir`, named by a hash of its source and of
the CasADi it links, so that every later process loads it. :func:`available` is false
without a compiler or with ``TFOPT_COMPILED_NLP=0``; the transcription then uses CasADi's
NLP, as it does (with a warning) where a build fails.

The NLP (scaled as :func:`tfopt.solvers.transcription._solver` documents): unknowns
``[X (M), Y (M), P (M), Ts]``, M = 2N + 1 points; constraints the N midpoint and N Simpson
defects of X, then of Y, then the start and the target; J / Jref minimised. With
``O_p = (F1 Tref / D, F2 Tref / D, L)`` at point p and h = Ts / N, every nonlinear term of the
Lagrangian is ``Ts * sum_p beta_p . O_p(u_p)``, u_p = (x0 + D X_p, y0 + D Y_p, P_p, t_p),
t_p = t0 + Ts Tref tau_p where threats move (else 0), which gives its Hessian from each
point's Hessian in u (see ``eval_h`` in the template).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ENV_SWITCH = "TFOPT_COMPILED_NLP"  # "0": never (CasADi's NLP)
ENV_CACHE = "TFOPT_CACHE_DIR"
INFINITY = 1e20  # IPOPT takes |bounds| >= 1e19 as none
CFLAGS = ("-O2", "-fPIC", "-shared")

# ApplicationReturnStatus (IpReturnCodes_inc.h) by number, named as CasADi reports them
RETURN_STATUS = {
    0: "Solve_Succeeded", 1: "Solved_To_Acceptable_Level", 2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small", 4: "Diverging_Iterates", 5: "User_Requested_Stop",
    6: "Feasible_Point_Found", -1: "Maximum_Iterations_Exceeded", -2: "Restoration_Failed",
    -3: "Error_In_Step_Computation", -4: "Maximum_CpuTime_Exceeded",
    -5: "Maximum_WallTime_Exceeded", -10: "Not_Enough_Degrees_Of_Freedom",
    -11: "Invalid_Problem_Definition", -12: "Invalid_Option", -13: "Invalid_Number_Detected",
    -100: "Unrecoverable_Exception", -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory", -199: "Internal_Error"}
OPTION_REFUSED = -1000  # (the template's)
SUCCESS = (0, 1, 6)  # solved (to the tolerance, to its acceptable level), feasible


def cache_dir() -> Path:
    """Where compiled NLPs are kept: ``$TFOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/tfopt``
    (``~/.cache/tfopt``)."""
    root = os.environ.get(ENV_CACHE)
    if root:
        return Path(root) / "nlp"
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(xdg) / "tfopt" / "nlp"


def _casadi_dir() -> Path:
    import casadi

    return Path(casadi.__file__).parent


@functools.lru_cache(maxsize=1)
def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def available() -> bool:
    """Whether the compiled NLP can be used: a C compiler, CasADi's IPOPT and its header,
    and not switched off by ``TFOPT_COMPILED_NLP=0``."""
    if os.environ.get(ENV_SWITCH, "1") == "0" or _compiler() is None:
        return False
    return _casadi_has_ipopt()


@functools.lru_cache(maxsize=1)
def _casadi_has_ipopt() -> bool:
    d = _casadi_dir()
    return (d / "include" / "coin-or" / "IpStdCInterface.h").exists() and any(
        d.glob("libipopt.so*"))


def point_code(point_sx) -> str:
    """C (CasADi's code generation) of the three point functions of ``point_sx``: an SX
    function (x, y, psi, t, window, threats, numbers) -> (x', y', L):
    ``pt_jac`` -> (the outputs, their 3 x 4 Jacobian in (x, y, psi, t), column-major),
    ``pt_val`` -> the outputs, ``pt_hess`` (the same inputs and weights a of the three
    outputs) -> (the gradient and the 4 x 4 Hessian of a . outputs)."""
    import casadi as ca

    ins = point_sx.sx_in()
    x, y, psi, t = ins[:4]
    out = ca.vertcat(*point_sx.call(ins))
    u = ca.vertcat(x, y, psi, t)
    a = ca.SX.sym("a", 3)
    H, grad = ca.hessian(ca.dot(a, out), u)
    funcs = [ca.Function("pt_val", ins, [ca.densify(out)]),
             ca.Function("pt_jac", ins, [ca.densify(ca.vertcat(out, ca.vec(ca.jacobian(out, u))))]),
             ca.Function("pt_hess", [*ins, a], [ca.densify(grad), ca.densify(ca.vec(H))])]
    cg = ca.CodeGenerator("tfopt_points", {"with_header": False, "casadi_int": "long long int",
                                           "casadi_real": "double"})
    for f in funcs:
        cg.add(f)
    return cg.dump()


_TEMPLATE = r"""
/* tfopt: the Hermite-Simpson collocation NLP for IPOPT's C interface (generated) */
#include <stdlib.h>
#include <string.h>
#include "IpStdCInterface.h"

%(POINTS)s

#define WN %(WN)d           /* numbers of a point's DEM window */
#define OPTION_REFUSED -1000  /* tfopt_solve's status when IPOPT refused an option */
_Static_assert(sizeof(ipindex) == sizeof(int), "tfopt passes IPOPT 32-bit indices");
#define NTHR %(NTHR)d       /* threat numbers */
#define MAXW 64

typedef struct {
  int M, N, timed, iterations;
  const double *win, *glob, *thr, *pn;
  double *val, *jac, *beta, *grd, *hes;
  int have_val, have_jac;
  const double* arg[8];
  double* res[2];
  casadi_int* iw;
  double* w;
  double u[4];
  double dummy[1];
} Data;

/* glob: x0 y0 xT yT D Tref Jref vx vy t0 */
#define D_ (d->glob[4])
#define TREF (d->glob[5])

static void inputs(Data* d, const double* x, int p) {
  const double* g = d->glob;
  int M = d->M;
  d->u[0] = g[0] + g[4] * x[p];
  d->u[1] = g[1] + g[4] * x[M + p];
  d->u[2] = x[2 * M + p];
  d->u[3] = d->timed ? g[9] + x[3 * M] * g[5] * ((double)p / (double)(M - 1)) : 0.0;
  d->arg[0] = &d->u[0]; d->arg[1] = &d->u[1]; d->arg[2] = &d->u[2]; d->arg[3] = &d->u[3];
  d->arg[4] = WN ? d->win + (size_t)WN * p : d->dummy;
  d->arg[5] = NTHR ? d->thr : d->dummy;
  d->arg[6] = d->pn;
}

static void values(Data* d, const double* x, int new_x) {
  if (new_x) { d->have_val = 0; d->have_jac = 0; }
  if (d->have_val) return;
  for (int p = 0; p < d->M; p++) {
    inputs(d, x, p);
    d->res[0] = d->val + 3 * p;
    pt_val(d->arg, d->res, d->iw, d->w, 0);
  }
  d->have_val = 1;
}

static void jacobians(Data* d, const double* x, int new_x) {
  double tmp[15];
  if (new_x) { d->have_val = 0; d->have_jac = 0; }
  if (d->have_jac) return;
  for (int p = 0; p < d->M; p++) {
    inputs(d, x, p);
    d->res[0] = tmp;
    pt_jac(d->arg, d->res, d->iw, d->w, 0);
    memcpy(d->val + 3 * p, tmp, 3 * sizeof(double));
    memcpy(d->jac + 12 * p, tmp + 3, 12 * sizeof(double));
  }
  d->have_val = 1;
  d->have_jac = 1;
}

/* scaled outputs O_c and their derivatives in the point's unknowns (X, Y, P, Ts) */
static double O(Data* d, int c, int p) {
  return (c < 2 ? TREF / D_ : 1.0) * d->val[3 * p + c];
}
static double G(Data* d, int c, int j, int p) {
  double so = c < 2 ? TREF / D_ : 1.0;
  double q = d->timed ? TREF * ((double)p / (double)(d->M - 1)) : 0.0;
  double si = j < 2 ? D_ : (j == 2 ? 1.0 : q);
  return so * d->jac[12 * p + c + 3 * j] * si;
}
static double simpson(int p, int M) {
  return (p %% 2) ? 4.0 : ((p == 0 || p == M - 1) ? 1.0 : 2.0);
}

static bool eval_f(ipindex n, ipnumber* x, bool new_x, ipnumber* obj, UserDataPtr ud) {
  Data* d = (Data*)ud;
  values(d, x, new_x);
  double s = 0.0;
  for (int p = 0; p < d->M; p++) s += simpson(p, d->M) * d->val[3 * p + 2];
  *obj = TREF * x[3 * d->M] / (6.0 * d->N) * s / d->glob[6];
  return true;
}

static bool eval_grad_f(ipindex n, ipnumber* x, bool new_x, ipnumber* gf, UserDataPtr ud) {
  Data* d = (Data*)ud;
  int M = d->M;
  jacobians(d, x, new_x);
  double c = TREF / (6.0 * d->N * d->glob[6]), Ts = x[3 * M], s = 0.0, st = 0.0;
  for (int p = 0; p < M; p++) {
    double wS = simpson(p, M);
    gf[p] = c * Ts * wS * G(d, 2, 0, p);
    gf[M + p] = c * Ts * wS * G(d, 2, 1, p);
    gf[2 * M + p] = c * Ts * wS * G(d, 2, 2, p);
    s += wS * d->val[3 * p + 2];
    st += wS * G(d, 2, 3, p);
  }
  gf[3 * M] = c * s + c * Ts * st;
  return true;
}

static bool eval_g(ipindex n, ipnumber* x, bool new_x, ipindex m, ipnumber* g, UserDataPtr ud) {
  Data* d = (Data*)ud;
  int M = d->M, N = d->N;
  values(d, x, new_x);
  double h = x[3 * M] / N;
  for (int c = 0; c < 2; c++) {
    const double* Z = x + c * M;
    for (int i = 0; i < N; i++) {
      int k = 2 * i, mm = k + 1, k1 = k + 2;
      g[2 * c * N + i] = Z[mm] - 0.5 * (Z[k] + Z[k1]) - h / 8.0 * (O(d, c, k) - O(d, c, k1));
      g[(2 * c + 1) * N + i] = Z[k1] - Z[k]
                               - h / 6.0 * (O(d, c, k) + 4.0 * O(d, c, mm) + O(d, c, k1));
    }
  }
  const double* gl = d->glob;
  double tf = gl[9] + x[3 * M] * gl[5];
  g[4 * N] = x[0];
  g[4 * N + 1] = x[M];
  g[4 * N + 2] = x[M - 1] - (gl[2] + gl[7] * tf - gl[0]) / gl[4];
  g[4 * N + 3] = x[2 * M - 1] - (gl[3] + gl[8] * tf - gl[1]) / gl[4];
  return true;
}

/* one nonzero: its value, or (IPOPT's first call) its row and column */
#define ENTRY(r, col, v) \
  do { if (vals) vals[e] = (v); else { iRow[e] = (r); jCol[e] = (col); } e++; } while (0)

static bool eval_jac_g(ipindex n, ipnumber* x, bool new_x, ipindex m, ipindex nele,
                       ipindex* iRow, ipindex* jCol, ipnumber* vals, UserDataPtr ud) {
  Data* d = (Data*)ud;
  int M = d->M, N = d->N, e = 0;
  double h = 0.0, dh = 1.0 / N;
  if (vals) { jacobians(d, x, new_x); h = x[3 * M] / N; }
  for (int c = 0; c < 2; c++) {
    double ex = c == 0 ? 1.0 : 0.0, ey = 1.0 - ex;  /* Z is X or Y */
    for (int i = 0; i < N; i++) {
      int k = 2 * i, mm = k + 1, k1 = k + 2, r = 2 * c * N + i;
      ENTRY(r, k, -0.5 * ex - h / 8.0 * G(d, c, 0, k));
      ENTRY(r, M + k, -0.5 * ey - h / 8.0 * G(d, c, 1, k));
      ENTRY(r, 2 * M + k, -h / 8.0 * G(d, c, 2, k));
      ENTRY(r, c * M + mm, 1.0);
      ENTRY(r, k1, -0.5 * ex + h / 8.0 * G(d, c, 0, k1));
      ENTRY(r, M + k1, -0.5 * ey + h / 8.0 * G(d, c, 1, k1));
      ENTRY(r, 2 * M + k1, h / 8.0 * G(d, c, 2, k1));
      ENTRY(r, 3 * M, -dh / 8.0 * (O(d, c, k) - O(d, c, k1))
                      - h / 8.0 * (G(d, c, 3, k) - G(d, c, 3, k1)));
      r = (2 * c + 1) * N + i;
      ENTRY(r, k, -ex - h / 6.0 * G(d, c, 0, k));
      ENTRY(r, M + k, -ey - h / 6.0 * G(d, c, 1, k));
      ENTRY(r, 2 * M + k, -h / 6.0 * G(d, c, 2, k));
      ENTRY(r, mm, -4.0 * h / 6.0 * G(d, c, 0, mm));
      ENTRY(r, M + mm, -4.0 * h / 6.0 * G(d, c, 1, mm));
      ENTRY(r, 2 * M + mm, -4.0 * h / 6.0 * G(d, c, 2, mm));
      ENTRY(r, k1, ex - h / 6.0 * G(d, c, 0, k1));
      ENTRY(r, M + k1, ey - h / 6.0 * G(d, c, 1, k1));
      ENTRY(r, 2 * M + k1, -h / 6.0 * G(d, c, 2, k1));
      ENTRY(r, 3 * M, -dh / 6.0 * (O(d, c, k) + 4.0 * O(d, c, mm) + O(d, c, k1))
                      - h / 6.0 * (G(d, c, 3, k) + 4.0 * G(d, c, 3, mm) + G(d, c, 3, k1)));
    }
  }
  ENTRY(4 * N, 0, 1.0);
  ENTRY(4 * N + 1, M, 1.0);
  ENTRY(4 * N + 2, M - 1, 1.0);
  ENTRY(4 * N + 2, 3 * M, -d->glob[7] * TREF / D_);
  ENTRY(4 * N + 3, 2 * M - 1, 1.0);
  ENTRY(4 * N + 3, 3 * M, -d->glob[8] * TREF / D_);
  return e == nele;
}

static bool eval_h(ipindex n, ipnumber* x, bool new_x, ipnumber sigma, ipindex m,
                   ipnumber* lambda, bool new_lambda, ipindex nele, ipindex* iRow,
                   ipindex* jCol, ipnumber* vals, UserDataPtr ud) {
  Data* d = (Data*)ud;
  int M = d->M, N = d->N, e = 0;
  double Ts = 0.0, tt = 0.0, a[3];
  if (new_x) { d->have_val = 0; d->have_jac = 0; }  /* (the caches are of another x) */
  if (vals) {
    Ts = x[3 * M];
    double c = TREF / (6.0 * N * d->glob[6]);
    memset(d->beta, 0, 3 * (size_t)M * sizeof(double));
    for (int p = 0; p < M; p++) d->beta[3 * p + 2] = sigma * c * simpson(p, M);
    for (int cc = 0; cc < 2; cc++)
      for (int i = 0; i < N; i++) {
        int k = 2 * i;
        double lm = lambda[2 * cc * N + i] / (8.0 * N);
        double ld = lambda[(2 * cc + 1) * N + i] / (6.0 * N);
        d->beta[3 * k + cc] += -lm - ld;
        d->beta[3 * (k + 1) + cc] += -4.0 * ld;
        d->beta[3 * (k + 2) + cc] += lm - ld;
      }
  }
  for (int p = 0; p < M; p++) {
    double *gr = d->grd, *H = d->hes, q = 0.0;
    if (vals) {
      inputs(d, x, p);
      a[0] = d->beta[3 * p] * TREF / D_;
      a[1] = d->beta[3 * p + 1] * TREF / D_;
      a[2] = d->beta[3 * p + 2];
      d->arg[7] = a;
      d->res[0] = gr;
      d->res[1] = H;
      pt_hess(d->arg, d->res, d->iw, d->w, 0);
      q = d->timed ? TREF * ((double)p / (double)(M - 1)) : 0.0;
      tt += 2.0 * q * gr[3] + Ts * q * q * H[15];
    }
    /* H column-major 4 x 4 in (x, y, psi, t) */
    ENTRY(p, p, Ts * D_ * D_ * H[0]);
    ENTRY(M + p, p, Ts * D_ * D_ * H[1]);
    ENTRY(M + p, M + p, Ts * D_ * D_ * H[5]);
    ENTRY(2 * M + p, p, Ts * D_ * H[2]);
    ENTRY(2 * M + p, M + p, Ts * D_ * H[6]);
    ENTRY(2 * M + p, 2 * M + p, Ts * H[10]);
    ENTRY(3 * M, p, D_ * gr[0] + Ts * D_ * H[3] * q);
    ENTRY(3 * M, M + p, D_ * gr[1] + Ts * D_ * H[7] * q);
    ENTRY(3 * M, 2 * M + p, gr[2] + Ts * H[11] * q);
  }
  ENTRY(3 * M, 3 * M, tt);
  return e == nele;
}

static bool intermediate(ipindex alg_mod, ipindex iter, ipnumber obj, ipnumber inf_pr,
                         ipnumber inf_du, ipnumber mu, ipnumber d_norm, ipnumber reg,
                         ipnumber alpha_du, ipnumber alpha_pr, ipindex ls, UserDataPtr ud) {
  ((Data*)ud)->iterations = iter;
  return true;
}

static int setup(Data* d, int M, int timed, const double* win, const double* glob,
                  const double* thr, const double* pn) {
  memset(d, 0, sizeof(Data));
  d->M = M; d->N = (M - 1) / 2; d->timed = timed;
  d->win = win; d->glob = glob; d->thr = thr; d->pn = pn;
  casadi_int sz_arg, sz_res, sz_iw, sz_w, iw_max = 0, w_max = 0;
  pt_val_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_iw > iw_max) iw_max = sz_iw;
  if (sz_w > w_max) w_max = sz_w;
  pt_jac_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_iw > iw_max) iw_max = sz_iw;
  if (sz_w > w_max) w_max = sz_w;
  pt_hess_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_iw > iw_max) iw_max = sz_iw;
  if (sz_w > w_max) w_max = sz_w;
  d->iw = (casadi_int*)malloc((iw_max + 1) * sizeof(casadi_int));
  d->w = (double*)malloc((w_max + 1) * sizeof(double));
  d->val = (double*)malloc(3 * (size_t)M * sizeof(double));
  d->jac = (double*)malloc(12 * (size_t)M * sizeof(double));
  d->beta = (double*)malloc(3 * (size_t)M * sizeof(double));
  d->grd = (double*)malloc(4 * sizeof(double));
  d->hes = (double*)malloc(16 * sizeof(double));
  return d->iw && d->w && d->val && d->jac && d->beta && d->grd && d->hes;
}

static void teardown(Data* d) {
  free(d->iw); free(d->w); free(d->val); free(d->jac); free(d->beta); free(d->grd); free(d->hes);
}

/* every callback at x (for tests against CasADi's NLP): 1 if all succeeded */
int tfopt_evaluate(int M, int timed, const double* win, const double* glob, const double* thr,
                   const double* pn, double* x, double sigma, double* lambda, double* f,
                   double* grad, double* g, ipindex* jrow, ipindex* jcol, double* jval,
                   ipindex* hrow, ipindex* hcol, double* hval) {
  Data dd, *d = &dd;
  if (!setup(d, M, timed, win, glob, thr, pn)) { teardown(d); return 0; }
  int N = d->N, n = 3 * M + 1, m = 4 * N + 4, ok = 1;
  ok &= eval_f(n, x, true, f, d);
  ok &= eval_grad_f(n, x, false, grad, d);
  ok &= eval_g(n, x, false, m, g, d);
  ok &= eval_jac_g(n, x, false, m, 36 * N + 6, jrow, jcol, NULL, d);
  ok &= eval_jac_g(n, x, false, m, 36 * N + 6, NULL, NULL, jval, d);
  ok &= eval_h(n, x, false, sigma, m, lambda, true, 9 * M + 1, hrow, hcol, NULL, d);
  ok &= eval_h(n, x, false, sigma, m, lambda, true, 9 * M + 1, NULL, NULL, hval, d);
  teardown(d);
  return ok;
}

/* one solve; returns IPOPT's status, the iterations in *iterations */
int tfopt_solve(int M, int timed, const double* win, const double* glob, const double* thr,
                const double* pn, double* x, double* xl, double* xu, double* gl, double* gu,
                double* mult_g, double* zl, double* zu, double* obj, int* iterations,
                int n_str, char** str_keys, char** str_vals, int n_num, char** num_keys,
                const double* num_vals, int n_int, char** int_keys, const int* int_vals) {
  Data dd, *d = &dd;
  if (!setup(d, M, timed, win, glob, thr, pn)) { teardown(d); *iterations = 0; return -102; }
  int N = d->N, n = 3 * M + 1, m = 4 * N + 4;
  IpoptProblem nlp = CreateIpoptProblem(n, xl, xu, m, gl, gu, 36 * N + 6, 9 * M + 1, 0,
                                        eval_f, eval_g, eval_grad_f, eval_jac_g, eval_h);
  int status = -199;
  if (nlp) {
    int refused = 0;  /* an option IPOPT does not take (its name or its type) */
    for (int i = 0; i < n_str; i++) refused += !AddIpoptStrOption(nlp, str_keys[i], str_vals[i]);
    for (int i = 0; i < n_num; i++) refused += !AddIpoptNumOption(nlp, num_keys[i], num_vals[i]);
    for (int i = 0; i < n_int; i++) refused += !AddIpoptIntOption(nlp, int_keys[i], int_vals[i]);
    SetIntermediateCallback(nlp, intermediate);
    status = refused ? OPTION_REFUSED : IpoptSolve(nlp, x, NULL, obj, mult_g, zl, zu, d);
    FreeIpoptProblem(nlp);
  }
  *iterations = d->iterations;
  teardown(d);
  return status;
}
"""


def library_source(point_sx, window_numbers: int, threat_numbers: int) -> str:
    """The C source of the compiled NLP around ``point_sx`` (see :func:`point_code`), whose
    window and threat inputs hold ``window_numbers`` and ``threat_numbers`` numbers."""
    return _TEMPLATE % {"POINTS": point_code(point_sx), "WN": window_numbers,
                        "NTHR": threat_numbers}


class BuildError(RuntimeError):
    """The compiled NLP could not be built (no writable cache, or the compiler failed)."""


def build(source: str) -> Path:
    """The shared library of ``source``: from the cache, or compiled into it (written to a
    temporary name and renamed, so that concurrent processes never load half a file). Where
    the cache cannot be written, a folder of the system's temporary directory that is this
    user's alone (created with mode 0700; one that another user could write is refused)
    serves instead. Raises :class:`BuildError` when neither serves or the compiler fails."""
    import casadi

    # the IPOPT it links (by path) is part of its identity: another CasADi, another library
    identity = "\n".join([source, " ".join(CFLAGS), str(_casadi_dir()), casadi.__version__])
    digest = hashlib.sha256(identity.encode()).hexdigest()[:24]
    name = f"collocation-{digest}.so"
    folder = cache_dir()
    try:
        if (folder / name).exists():
            return folder / name
        folder.mkdir(parents=True, exist_ok=True)
        return _compile(source, folder / name)
    except OSError as err:
        why = f"{folder}: {err}"
    folder = _private_temporary_folder()
    if folder is None:
        raise BuildError(f"no writable folder for the compiled NLP ({why}; and no private "
                         "one in the temporary directory)")
    if (folder / name).exists():
        return folder / name
    try:
        return _compile(source, folder / name)
    except OSError as err:
        raise BuildError(f"no writable folder for the compiled NLP ({why}; {folder}: "
                         f"{err})") from err


def _private_temporary_folder() -> Path | None:
    """``$TMPDIR/tfopt-nlp-<uid>``, created 0700 if missing; None unless this user owns it
    and nobody else may write to it (a library planted there would run in this process)."""
    import stat

    folder = Path(tempfile.gettempdir()) / f"tfopt-nlp-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        info = os.lstat(folder)
    except OSError:
        return None
    if (not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid()
            or info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)):
        return None
    return folder


def _compile(source: str, out: Path) -> Path:
    d = _casadi_dir()
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        c_file = Path(tmp) / "nlp.c"
        c_file.write_text(source)
        so = Path(tmp) / "nlp.so"
        cmd = [_compiler(), *CFLAGS, str(c_file), "-o", str(so),
               f"-I{d / 'include' / 'coin-or'}", f"-L{d}", "-lipopt", f"-Wl,-rpath,{d}", "-lm"]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as err:  # (the compiler itself would not start)
            raise BuildError(f"compiling the collocation NLP failed ({cmd[0]}): {err}") from err
        if run.returncode != 0:
            raise BuildError(f"compiling the collocation NLP failed ({cmd[0]}): "
                             f"{run.stderr[-2000:]}")
        os.replace(so, out)
    return out


class CompiledNLP:
    """One compiled collocation NLP (any mesh size): ``solve`` takes and returns what
    :func:`tfopt.solvers.transcription._solve_nlp` does with CasADi's solver."""

    def __init__(self, path: Path, timed: bool, sizes: dict, options: dict):
        """``sizes``: the numbers the C side reads, ``window`` (per point), ``threats``,
        ``globals`` and ``point`` (the point function's own)."""
        self.path = path
        self.timed = bool(timed)
        self.window_numbers = sizes["window"]
        self.threat_numbers = sizes["threats"]
        self.global_numbers = sizes["globals"]
        self.point_numbers = sizes["point"]
        try:
            self._lib = ctypes.CDLL(str(path))
        except OSError as err:
            raise BuildError(f"loading the compiled NLP {path} failed: {err}") from err
        f = self._lib.tfopt_solve
        dp = ctypes.POINTER(ctypes.c_double)
        cpp = ctypes.POINTER(ctypes.c_char_p)
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_int, ctypes.c_int, dp, dp, dp, dp, dp, dp, dp, dp, dp, dp, dp,
                      dp, dp, ctypes.POINTER(ctypes.c_int), ctypes.c_int, cpp, cpp,
                      ctypes.c_int, cpp, dp, ctypes.c_int, cpp, ctypes.POINTER(ctypes.c_int)]
        self._solve = f
        self._lib.tfopt_evaluate.restype = ctypes.c_int
        self.options = dict(options)

    def _check_sizes(self, w, windows, globals_, threats, numbers):
        """The arrays' sizes are what the C side reads (it would read beyond them)."""
        M = (np.size(w) - 1) // 3
        if np.size(w) != 3 * M + 1 or M < 3 or M % 2 == 0:
            raise ValueError(f"{np.size(w)} unknowns: not 3 (2N + 1) + 1")
        for name, a, n in (("windows", windows, self.window_numbers * M),
                           ("globals", globals_, self.global_numbers),
                           ("threats", threats, self.threat_numbers),
                           ("numbers", numbers, self.point_numbers)):
            if np.size(a) != n:
                raise ValueError(f"{name}: {np.size(a)} numbers, the NLP reads {n}")

    def _option_arrays(self, options):
        strs, nums, ints = [], [], []
        for key, value in options.items():
            if not key.startswith("ipopt."):
                continue
            name = key[len("ipopt."):].encode()
            if isinstance(value, str):
                strs.append((name, value.encode()))
            elif isinstance(value, (bool, int, np.integer)):
                ints.append((name, int(value)))
            else:
                nums.append((name, float(value)))

        def chars(items):
            return (ctypes.c_char_p * max(len(items), 1))(*items)

        return (len(strs), chars([k for k, _ in strs]), chars([v for _, v in strs]),
                len(nums), chars([k for k, _ in nums]),
                np.array([v for _, v in nums] or [0.0]), len(ints),
                chars([k for k, _ in ints]), np.array([v for _, v in ints] or [0], np.intc))

    def solve(self, w, lo, hi, windows, globals_, threats, numbers, multipliers,
              options=None):
        """IPOPT from ``w`` within ``[lo, hi]``; ``multipliers`` ``(lam_g, lam_x)`` in
        CasADi's convention (lam_x > 0 on an upper bound) or ``(None, None)``: returns
        ``(w, (lam_g, lam_x), objective, stats)``."""
        M = (w.size - 1) // 3
        N = (M - 1) // 2
        m = 4 * N + 4
        self._check_sizes(w, windows, globals_, threats, numbers)
        x = np.array(w, float)
        xl = np.nan_to_num(np.asarray(lo, float), neginf=-INFINITY, posinf=INFINITY)
        xu = np.nan_to_num(np.asarray(hi, float), neginf=-INFINITY, posinf=INFINITY)
        gl = np.zeros(m)
        gu = np.zeros(m)
        lam_g, lam_x = multipliers
        mult_g = np.zeros(m) if lam_g is None else np.array(lam_g, float)
        lam_x = np.zeros(x.size) if lam_x is None else np.asarray(lam_x, float)
        zl = np.maximum(-lam_x, 0.0)
        zu = np.maximum(lam_x, 0.0)
        win = np.ascontiguousarray(windows, float)  # (M, WN), a point's numbers contiguous
        glob = np.ascontiguousarray(globals_, float)
        thr = np.ascontiguousarray(threats, float) if len(threats) else np.zeros(1)
        pn = np.ascontiguousarray(numbers, float)
        obj = np.full(1, np.nan)  # (IPOPT writes it only where it got that far)
        iters = ctypes.c_int(0)
        opts_given = {**self.options, **(options or {})}
        opt = self._option_arrays(opts_given)

        def ptr(a):
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

        status = self._solve(M, int(self.timed), ptr(win if win.size else np.zeros(1)),
                             ptr(glob), ptr(thr), ptr(pn), ptr(x), ptr(xl), ptr(xu),
                             ptr(gl), ptr(gu), ptr(mult_g), ptr(zl), ptr(zu), ptr(obj),
                             ctypes.byref(iters), opt[0], opt[1], opt[2], opt[3], opt[4],
                             ptr(opt[5]), opt[6], opt[7],
                             opt[8].ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        if status == OPTION_REFUSED:
            raise ValueError(f"IPOPT refused an option of {sorted(opts_given)} (a name it does "
                             "not know, or a value of another type)")
        stats = {"iter_count": int(iters.value),
                 "return_status": RETURN_STATUS.get(status, f"status {status}"),
                 "success": status in SUCCESS}
        return x, (mult_g, zu - zl), float(obj[0]), stats

    def evaluate(self, w, windows, globals_, threats, numbers, sigma, lam_g):
        """Every callback at ``w`` (tests against CasADi's NLP): a dict of the objective
        ``f``, its gradient ``grad_f``, the constraints ``g``, the Jacobian ``jac_g`` and the
        lower triangle of the Hessian of the Lagrangian ``hess_l`` (dense arrays)."""
        M = (w.size - 1) // 3
        N = (M - 1) // 2
        n, m = w.size, 4 * N + 4
        self._check_sizes(w, windows, globals_, threats, numbers)
        nj, nh = 36 * N + 6, 9 * M + 1
        x = np.array(w, float)
        lam = np.array(lam_g, float)
        f = np.zeros(1)
        grad, g = np.zeros(n), np.zeros(m)
        jr, jc, hr, hc = (np.zeros(k, np.intc) for k in (nj, nj, nh, nh))
        jv, hv = np.zeros(nj), np.zeros(nh)
        arrays = [np.ascontiguousarray(a, float) for a in (windows, globals_, threats, numbers)]
        arrays[2] = arrays[2] if arrays[2].size else np.zeros(1)
        fn = self._lib.tfopt_evaluate  # (restype set in __init__)

        def p(a):
            return ctypes.c_void_p(a.ctypes.data)

        ok = fn(ctypes.c_int(M), ctypes.c_int(int(self.timed)), *(p(a) for a in arrays), p(x),
                ctypes.c_double(sigma), p(lam), p(f), p(grad), p(g), p(jr), p(jc), p(jv),
                p(hr), p(hc), p(hv))
        if not ok:
            raise RuntimeError("a callback of the compiled NLP failed")
        jac = np.zeros((m, n))
        np.add.at(jac, (jr, jc), jv)
        hess = np.zeros((n, n))
        np.add.at(hess, (hr, hc), hv)
        return {"f": float(f[0]), "grad_f": grad, "g": g, "jac_g": jac, "hess_l": hess}

