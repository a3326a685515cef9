"""A compiled Dormand–Prince 5(4) integrator: the right-hand side and the stepper in one C library, no call back into Python.

In: a CasADi SX Function ``(t, z, p) -> zdot`` of a non-stiff ODE, the output times, the tolerances. Out: an object
called like a CasADi integrator, ``F(x0=z0, p=p) -> {"xf": (nz, n_out)}``, that raises RuntimeError when a step
fails (a non-finite right-hand side: the range guard of :mod:`tether_ocp.simulation`; the step budget; a step
below the floor), as CVODES does through CasADi, so that :func:`~tether_ocp.simulation.simulate`'s fallbacks apply.

Why: with CVODES (Adams) on the compiled right-hand side, a two-orbit run at n = 1 spends its 37 ms in CVODES' own
per-step work (10 134 steps) and in CasADi's per-call overhead (18 941 evaluations through the integrator plugin,
20 ms), not in the arithmetic of f (1.3 µs inside a map). Here the generated C code of f is called directly by a
stepper in the same translation unit.

How: the method of Dormand & Prince (1980), the coefficients of Hairer, Nørsett & Wanner, *Solving ODEs I*, Table
II.5.2 (the same scheme as scipy's ``RK45``), 5th-order solution, FSAL, error estimate from the embedded 4th-order
one; the error norm is the RMS of e_i / (atol + rtol max(|z_i|, |z_i,new|)), the step factor 0.9 err^(-1/5) clipped to
[0.2, 10] (no growth right after a rejection), the first step by Hairer's heuristic (scipy's ``select_initial_step``).
Output times are hit exactly (the step is shortened to land on them). The library is built once per expression and
cached like :mod:`tether_ocp._compiled`; without a C compiler :func:`integrator` returns None.
"""

from __future__ import annotations

import ctypes
import os

import casadi as ca
import numpy as np

from . import _compiled

__all__: list[str] = []  # private; entry point: integrator

_DRIVER = r"""
#include <math.h>
#include <stdlib.h>
static const double C2 = 1.0/5, C3 = 3.0/10, C4 = 4.0/5, C5 = 8.0/9;
static const double A21 = 1.0/5;
static const double A31 = 3.0/40, A32 = 9.0/40;
static const double A41 = 44.0/45, A42 = -56.0/15, A43 = 32.0/9;
static const double A51 = 19372.0/6561, A52 = -25360.0/2187, A53 = 64448.0/6561, A54 = -212.0/729;
static const double A61 = 9017.0/3168, A62 = -355.0/33, A63 = 46732.0/5247, A64 = 49.0/176, A65 = -5103.0/18656;
static const double B1 = 35.0/384, B3 = 500.0/1113, B4 = 125.0/192, B5 = -2187.0/6784, B6 = 11.0/84;
/* b - bhat (the embedded 4th-order weights 5179/57600, 0, 7571/16695, 393/640, -92097/339200, 187/2100, 1/40) */
static const double E1 = 71.0/57600, E3 = -71.0/16695, E4 = 71.0/1920, E5 = -17253.0/339200, E6 = 22.0/525, E7 = -1.0/40;

typedef struct { const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; const double* p; } ctx_t;

static int f_eval(ctx_t* c, double t, const double* z, double* out) {
  c->arg[0] = &t; c->arg[1] = z; c->arg[2] = c->p; c->res[0] = out;
  return FNAME(c->arg, c->res, c->iw, c->w, 0);
}

static double err_norm(int n, const double* e, const double* z, const double* zn, double rtol, double atol) {
  double s = 0.0;
  for (int i = 0; i < n; i++) {
    double sc = atol + rtol * fmax(fabs(z[i]), fabs(zn[i]));
    double r = e[i] / sc;
    s += r * r;
  }
  return sqrt(s / n);
}

/* status: 0 done, 1 step budget, 2 step below the floor, 3 non-finite right-hand side, 4 out of memory */
int dopri5_integrate(int n, const double* z0, const double* p, double t0, const double* tout, int nout, double rtol,
                     double atol, double hmax, double hmin, long long max_steps, double* zout, long long* stats) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  WNAME(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 3 ? sz_arg : 3));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 1 ? sz_res : 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  double* buf = malloc(sizeof(double) * 11 * n);
  if (!arg || !res || !iw || !w || !buf) { free(arg); free(res); free(iw); free(w); free(buf); return 4; }
  ctx_t c = {arg, res, iw, w, p};
  double *z = buf, *zn = buf + n, *k1 = buf + 2*n, *k2 = buf + 3*n, *k3 = buf + 4*n, *k4 = buf + 5*n, *k5 = buf + 6*n,
         *k6 = buf + 7*n, *k7 = buf + 8*n, *tmp = buf + 9*n, *e = buf + 10*n;
  int status = 0, rejected = 0;
  long long steps = 0, nf = 0, nrej = 0;
  double t = t0, h;
  for (int i = 0; i < n; i++) z[i] = z0[i];
  f_eval(&c, t, z, k1); nf++;
  for (int i = 0; i < n; i++) if (!isfinite(k1[i])) { status = 3; goto done; }
  { /* the first step (Hairer, Norsett & Wanner, II.4) */
    double d0 = 0, d1 = 0;
    for (int i = 0; i < n; i++) { double sc = atol + rtol * fabs(z[i]); d0 += (z[i]/sc)*(z[i]/sc); d1 += (k1[i]/sc)*(k1[i]/sc); }
    d0 = sqrt(d0 / n); d1 = sqrt(d1 / n);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    double span = tout[nout - 1] - t0;
    if (h0 > span) h0 = span;
    for (int i = 0; i < n; i++) tmp[i] = z[i] + h0 * k1[i];
    f_eval(&c, t + h0, tmp, k2); nf++;
    double d2 = 0;
    for (int i = 0; i < n; i++) { double sc = atol + rtol * fabs(z[i]); double r = (k2[i] - k1[i]) / sc; d2 += r*r; }
    d2 = sqrt(d2 / n) / h0;
    double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / fmax(d1, d2), 1.0 / 5.0);
    h = fmin(100 * h0, h1);
    if (hmax > 0 && h > hmax) h = hmax;
  }
  for (int j = 0; j < nout; j++) {
    double tend = tout[j];
    while (t < tend) {
      if (steps >= max_steps) { status = 1; goto done; }
      int last = 0;
      double hs = h;
      if (t + hs >= tend || t + 1.0001 * hs >= tend) { hs = tend - t; last = 1; }
      if (hs < hmin && !last) { status = 2; goto done; }
      for (int i = 0; i < n; i++) tmp[i] = z[i] + hs * A21 * k1[i];
      f_eval(&c, t + C2 * hs, tmp, k2);
      for (int i = 0; i < n; i++) tmp[i] = z[i] + hs * (A31 * k1[i] + A32 * k2[i]);
      f_eval(&c, t + C3 * hs, tmp, k3);
      for (int i = 0; i < n; i++) tmp[i] = z[i] + hs * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
      f_eval(&c, t + C4 * hs, tmp, k4);
      for (int i = 0; i < n; i++) tmp[i] = z[i] + hs * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
      f_eval(&c, t + C5 * hs, tmp, k5);
      for (int i = 0; i < n; i++) tmp[i] = z[i] + hs * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
      f_eval(&c, t + hs, tmp, k6);
      for (int i = 0; i < n; i++) zn[i] = z[i] + hs * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
      f_eval(&c, t + hs, zn, k7);
      nf += 6;
      int finite = 1;
      for (int i = 0; i < n; i++) {
        e[i] = hs * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        if (!isfinite(zn[i]) || !isfinite(k7[i]) || !isfinite(e[i])) finite = 0;
      }
      double err = finite ? err_norm(n, e, z, zn, rtol, atol) : INFINITY;
      if (err <= 1.0) {
        t = last ? tend : t + hs;
        for (int i = 0; i < n; i++) { z[i] = zn[i]; k1[i] = k7[i]; }
        steps++;
        double fac = err == 0.0 ? 10.0 : fmin(10.0, 0.9 * pow(err, -0.2));
        if (rejected && fac > 1.0) fac = 1.0;
        if (!last || fac < 1.0) h = hs * fac;  /* a step shortened to land on an output keeps the step size it had */
        if (hmax > 0 && h > hmax) h = hmax;
        rejected = 0;
      } else {
        nrej++;
        if (!finite && hs <= hmin) { status = 3; goto done; }
        h = hs * (finite ? fmax(0.2, 0.9 * pow(err, -0.2)) : 0.25);
        rejected = 1;
        if (h < hmin || h < 1e-14 * fmax(1.0, fabs(t))) { status = finite ? 2 : 3; goto done; }
      }
    }
    for (int i = 0; i < n; i++) zout[j * n + i] = z[i];
  }
done:
  stats[0] = steps; stats[1] = nf; stats[2] = nrej;
  free(arg); free(res); free(iw); free(w); free(buf);
  return status;
}
"""

_STATUS = {1: "the step budget ran out", 2: "the step fell below its floor", 3: "the right-hand side was not finite",
           4: "out of memory"}


class Dopri5:
    """A compiled Dormand–Prince integrator over fixed output times, called like a CasADi integrator."""

    def __init__(self, lib, n: int, n_p: int, t0: float, tout, rtol: float, atol: float, max_step, max_steps: int, min_step: float):
        self._fn = lib.dopri5_integrate
        self.n, self.n_p, self.t0 = n, n_p, float(t0)
        self.tout = np.ascontiguousarray(tout, dtype=float)
        self.rtol, self.atol = float(rtol), float(atol)
        self.hmax = float(max_step) if max_step is not None else 0.0
        self.max_steps, self.hmin = int(max_steps), float(min_step)
        self.last_stats = {"n_steps": 0, "n_f": 0, "n_rejected": 0}

    def __call__(self, x0, p):
        z0 = np.ascontiguousarray(np.asarray(x0, float).ravel())
        pv = np.ascontiguousarray(np.asarray(p, float).ravel())
        if z0.size != self.n or pv.size != self.n_p:
            raise ValueError(f"dopri5: x0 has {z0.size} entries (expected {self.n}), p {pv.size} (expected {self.n_p})")
        out = np.empty((self.tout.size, self.n))
        stats = np.zeros(3, dtype=np.int64)
        dp = ctypes.POINTER(ctypes.c_double)
        st = self._fn(ctypes.c_int(self.n), z0.ctypes.data_as(dp), (pv if pv.size else np.zeros(1)).ctypes.data_as(dp),
                      ctypes.c_double(self.t0), self.tout.ctypes.data_as(dp), ctypes.c_int(self.tout.size), ctypes.c_double(self.rtol),
                      ctypes.c_double(self.atol), ctypes.c_double(self.hmax), ctypes.c_double(self.hmin), ctypes.c_longlong(self.max_steps),
                      out.ctypes.data_as(dp), stats.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)))
        self.last_stats = {"n_steps": int(stats[0]), "n_f": int(stats[1]), "n_rejected": int(stats[2])}
        if st != 0:
            raise RuntimeError(f"dopri5 failed: {_STATUS.get(st, f'status {st}')}")
        return {"xf": out.T}


def _library(f: ca.Function):
    """The compiled library of the stepper around `f` (:func:`tether_ocp._compiled.library`: built once per expression,
    cached on disk, remembered in the process), or None."""
    def code_of(f):
        gen = ca.CodeGenerator("dopri5_ode.c", {"with_header": False})
        gen.add(f)
        return gen.dump() + "\n#define FNAME " + f.name() + "\n#define WNAME " + f.name() + "_work\n" + _DRIVER

    def load(path):
        lib = ctypes.CDLL(os.fspath(path))
        lib.dopri5_integrate.restype = ctypes.c_int
        return lib

    return _compiled.library(f, "dopri5", code_of, load)


def integrator(t, z, p, ode, grid, rtol: float, atol: float, max_step=None, max_steps: int = 500000, min_step: float = 0.0):
    """A :class:`Dopri5` for ``dz/dt = ode(t, z, p)`` (SX) from ``grid[0]`` with outputs at ``grid[1:]``, or None when it
    cannot be compiled (no compiler, no cache directory, a failed build): the caller keeps CVODES."""
    f = ca.Function("tether_dopri5_rhs", [t, z, p], [ca.densify(ode)])
    lib = _library(f)
    if lib is None:
        return None
    return Dopri5(lib, z.numel(), p.numel(), float(grid[0]), np.asarray(grid[1:], float), rtol, atol, max_step, max_steps, min_step)
