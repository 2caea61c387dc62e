"""A numba-compiled explicit Runge-Kutta loop over sweep points: the compiled-CPU reference of
`bench_sweep.py`. Benchmark-only: numba is not a dependency of jaxgear
(`pip install -e ".[bench]"` to run it).

The right-hand side is the nondimensional vector field of
`jaxgear._dynamics._helical_pair.NondimensionalSystem` (same coefficients, exported to NumPy
by `system_arrays`, and the same evaluation: one cosine and sine of the mesh angle, the
stiffness and error harmonics by Horner's rule). The method
is any first-same-as-last Runge-Kutta pair given as arrays (the benchmark passes diffrax's
Dopri8 tableau, as jaxgear uses, or Dormand-Prince 5(4)); the step-size control is diffrax's
integral controller (RMS norm of `err / (atol + rtol max(|y0|, |y1|))`, factor
`0.9 r^(-1/order)` in [1, 10] after an accepted step, in [0.2, 0.9] after a rejected one);
steps are clipped to land on every stroboscopic sample time.
"""

from __future__ import annotations

import math

import numpy as np


try:
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover
    numba = None


def dormand_prince_5():
    """Dormand-Prince 5(4): `(c, a, b, e, order)`."""
    c = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
    a = np.zeros((7, 7))
    a[1, :1] = [1 / 5]
    a[2, :2] = [3 / 40, 9 / 40]
    a[3, :3] = [44 / 45, -56 / 15, 32 / 9]
    a[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
    a[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
    a[6, :6] = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
    b = a[6].copy()
    b4 = np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])
    return c, a, b, b - b4, 5


def system_arrays(s):
    """The coefficients of a (batched, leading axis = points) `NondimensionalSystem` as
    float64 NumPy arrays."""
    get = lambda x: np.asarray(x, dtype=np.float64)
    gated = 1.0 if s.gated else 0.0
    width = np.zeros_like(get(s.backlash)) if s.width is None else get(s.width)
    return dict(
        kc=get(s.stiffness_cos),
        ks=get(s.stiffness_sin),
        rate=get(s.mesh_rate),
        kb=get(s.bearing_stiffness),
        cb=get(s.bearing_damping),
        mc=get(s.mesh_coupling),
        g=get(s.mesh_direction),
        load=get(s.load),
        xi2=get(s.mesh_damping),
        b=get(s.backlash),
        w=width,
        e0=get(s.error_mean),
        ec=get(s.error_cos),
        es=get(s.error_sin),
        gated=gated,
        time_scale=get(s.time_scale),
        length_scale=float(np.asarray(s.length_scale).ravel()[0]),
    )


if numba is not None:

    @njit(cache=True, fastmath=False)
    def _softplus(x):
        return max(x, 0.0) + math.log1p(math.exp(-abs(x)))

    @njit(cache=True)
    def _fourier(a, b, x, y):
        """sum_k a_k cos(k theta) + b_k sin(k theta) from x = cos(theta), y = sin(theta)."""
        re = 0.0
        im = 0.0
        for k in range(a.shape[0] - 1, -1, -1):
            re, im = re * x - im * y + a[k], re * y + im * x - b[k]
        return re * x - im * y

    @njit(cache=True)
    def _rhs(tau, u, out, kc, ks, rate, kb, cb, mc, g, load, xi2, b, w, e0, ec, es, gated):
        omega = 2.0 * math.pi * rate
        theta = omega * tau
        x = math.cos(theta)
        y = math.sin(theta)
        kappa = 1.0 + _fourier(kc, ks, x, y)
        e = e0 + _fourier(ec, es, x, y)
        de = 0.0
        re = 0.0
        im = 0.0
        for k in range(ec.shape[0] - 1, -1, -1):  # d/dtau of the error series
            r = omega * (k + 1)
            re, im = re * x - im * y + r * es[k], re * y + im * x + r * ec[k]
        de = re * x - im * y
        delta = -e
        ddelta = -de
        for j in range(5):
            delta += u[j] * g[j]
            ddelta += u[5 + j] * g[j]
        damping = xi2 * ddelta
        if w > 0.0:
            f = w * (_softplus((delta - b) / w) - _softplus((-delta - b) / w))
            if gated > 0.0:
                s1 = 1.0 / (1.0 + math.exp(-(delta - b) / w))
                s2 = 1.0 / (1.0 + math.exp(-(-delta - b) / w))
                damping *= s1 + s2
        else:
            f = delta - min(max(delta, -b), b)
            if gated > 0.0 and abs(delta) <= b:
                damping = 0.0
        force = damping + kappa * f
        for j in range(5):
            out[j] = u[5 + j]
            out[5 + j] = load[j] - kb[j] * u[j] - cb[j] * u[5 + j] - mc[j] * force

    @njit(cache=True)
    def _solve_one(
        u0,
        period,
        n_transient,
        n_kept,
        rtol,
        atol,
        max_steps,
        tc,
        ta,
        tb,
        te,
        order,
        kc,
        ks,
        rate,
        kb,
        cb,
        mc,
        g,
        load,
        xi2,
        b,
        w,
        e0,
        ec,
        es,
        gated,
        samples,
    ):
        n = 10
        s = tb.shape[0]
        k = np.zeros((s, n))
        y = u0.copy()
        ytmp = np.zeros(n)
        y1 = np.zeros(n)
        tau = 0.0
        dt = period / 64.0
        _rhs(tau, y, k[0], kc, ks, rate, kb, cb, mc, g, load, xi2, b, w, e0, ec, es, gated)
        steps = 0
        target_index = 0
        next_target = (n_transient + target_index) * period
        while target_index < n_kept:
            if steps >= max_steps:
                return -1
            h = dt
            clipped = False
            if tau + h >= next_target:
                h = next_target - tau
                clipped = True
            for i in range(1, s):
                for j in range(n):
                    acc = 0.0
                    for m in range(i):
                        acc += ta[i, m] * k[m, j]
                    ytmp[j] = y[j] + h * acc
                _rhs(
                    tau + tc[i] * h,
                    ytmp,
                    k[i],
                    kc,
                    ks,
                    rate,
                    kb,
                    cb,
                    mc,
                    g,
                    load,
                    xi2,
                    b,
                    w,
                    e0,
                    ec,
                    es,
                    gated,
                )
            err = 0.0
            for j in range(n):
                acc = 0.0
                ej = 0.0
                for m in range(s):
                    acc += tb[m] * k[m, j]
                    ej += te[m] * k[m, j]
                y1[j] = y[j] + h * acc
                sc = atol + rtol * max(abs(y[j]), abs(y1[j]))
                err += (h * ej / sc) ** 2
            err = math.sqrt(err / n)
            steps += 1
            if err < 1.0:
                tau = next_target if clipped else tau + h
                for j in range(n):
                    y[j] = y1[j]
                    k[0, j] = k[s - 1, j]  # first same as last
                if clipped:
                    for j in range(n):
                        samples[target_index, j] = y[j]
                    target_index += 1
                    next_target = (n_transient + target_index) * period
                factor = 10.0 if err == 0.0 else min(10.0, max(1.0, 0.9 * err ** (-1.0 / order)))
                new = h * factor
                dt = max(dt, new) if clipped else new
            else:
                dt = h * min(0.9, max(0.2, 0.9 * err ** (-1.0 / order)))
        return steps

    @njit(parallel=True, cache=True)
    def solve_points(
        u0,
        period,
        n_transient,
        n_kept,
        rtol,
        atol,
        max_steps,
        tc,
        ta,
        tb,
        te,
        order,
        kc,
        ks,
        rate,
        kb,
        cb,
        mc,
        g,
        load,
        xi2,
        b,
        w,
        e0,
        ec,
        es,
        gated,
    ):
        """Poincare samples `(points, n_kept, 10)` (nondimensional) and step counts of
        every point (`prange` over points: `numba.set_num_threads` sets the cores)."""
        n_points = u0.shape[0]
        samples = np.zeros((n_points, n_kept, 10))
        steps = np.zeros(n_points, dtype=np.int64)
        for p in prange(n_points):
            steps[p] = _solve_one(
                u0[p],
                period[p],
                n_transient,
                n_kept,
                rtol,
                atol,
                max_steps,
                tc,
                ta,
                tb,
                te,
                order,
                kc[p],
                ks[p],
                rate[p],
                kb[p],
                cb[p],
                mc[p],
                g[p],
                load[p],
                xi2[p],
                b[p],
                w[p],
                e0[p],
                ec[p],
                es[p],
                gated,
                samples[p],
            )
        return samples, steps


def poincare_samples(
    batched_system,
    u0,
    period,
    n_transient,
    n_kept,
    *,
    rtol=1e-8,
    atol=1e-10,
    max_steps=10_000_000,
    threads=None,
    tableau=None,
):
    """Nondimensional Poincare samples `(points, n_kept, 10)` and step counts of a batched
    `NondimensionalSystem` (leading axis = points) from nondimensional states `u0 (points,
    10)`, with the mesh periods `period (points,)` in nondimensional time. `tableau`: `(c, a,
    b, e, order)` of a first-same-as-last Runge-Kutta pair (default Dormand-Prince 5(4))."""
    if numba is None:
        raise ImportError(
            "numba is not installed (pip install -e '.[bench]'): the compiled reference is skipped"
        )
    if threads is not None:
        numba.set_num_threads(threads)
    c, ta, tb, te, order = dormand_prince_5() if tableau is None else tableau
    tableau = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in (c, ta, tb, te)) + (
        float(order),
    )
    a = system_arrays(batched_system)
    n = u0.shape[0]
    full = lambda x, shape: np.ascontiguousarray(np.broadcast_to(x, shape))
    args = (
        full(a["kc"], (n, a["kc"].shape[-1])),
        full(a["ks"], (n, a["ks"].shape[-1])),
        full(a["rate"], (n,)),
        full(a["kb"], (n, 5)),
        full(a["cb"], (n, 5)),
        full(a["mc"], (n, 5)),
        full(a["g"], (n, 5)),
        full(a["load"], (n, 5)),
        full(a["xi2"], (n,)),
        full(a["b"], (n,)),
        full(a["w"], (n,)),
        full(a["e0"], (n,)),
        full(a["ec"], (n, a["ec"].shape[-1])),
        full(a["es"], (n, a["es"].shape[-1])),
        float(a["gated"]),
    )
    return solve_points(
        np.ascontiguousarray(u0),
        np.ascontiguousarray(period),
        n_transient,
        n_kept,
        rtol,
        atol,
        max_steps,
        *tableau,
        *args,
    )
