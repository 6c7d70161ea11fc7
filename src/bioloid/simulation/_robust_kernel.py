"""The compiled kernels of :mod:`bioloid.simulation.batch_robust`: the closed loop of
:mod:`bioloid.simulation._batch_kernel` with a controller that has a state, per sample:

* ``ROBUST``: :meth:`bioloid.control.robust.RobustBalance.compute`: the Kalman filter,
  the integrators, the DLQR or the MPC of :class:`~bioloid.control.mpc.ConstrainedLQR`
  (its QP by :func:`bioloid.control.qp.solve_qp`, warm-started from the sample's last
  active set), the clip and the dead-zone compensation, in that method's order and with
  its matrix products (``np.dot``: the BLAS NumPy's ``@`` calls);
* ``EXCITATION``: the PD tracking of a reference of the hanging experiment
  (``studies.hangtest.ExcitationController``), logging the measured angles.

Compiled on first use and cached on disk; see :mod:`bioloid.simulation._batch_kernel`
for the cache's caveat.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from bioloid.control.qp import OPTIMAL, solve_qp
from bioloid.dynamics.compiled import jit, jit_parallel
from bioloid.simulation._batch_kernel import BALANCED, actuate, fall_rule, finish, plant_step, sense
from bioloid.units import FloatArray

IntArray = NDArray[np.int64]

#: The laws of :func:`run_sample`.
ROBUST, EXCITATION = 1, 2


@jit
def mpc_law(
    x0: FloatArray,
    cl_in: FloatArray,
    cl_st: FloatArray,
    lims: FloatArray,
    f: FloatArray,
    sphi: FloatArray,
    g_slack: FloatArray,
    n_open: int,
    rows: FloatArray,
    lbz: FloatArray,
    ubz: FloatArray,
    j0: FloatArray,
    ufall: FloatArray,
    jm: FloatArray,
    rr: FloatArray,
    active: IntArray,
    info: IntArray,
    counts: IntArray,
    max_iter: int,
    refresh: int,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``ConstrainedLQR.__call__``: the DLQR's path where it keeps the limits, else the
    QP's first input (the clipped DLQR if it fails) into ``out``. ``lims``: the input
    path's bounds (row 0, 1: ulo, uhi) and the states' (row 2, 3: xlo, xhi), zero-padded;
    ``ufall``: the fallback's clip (row 0, 1); ``counts``: solves and fallbacks."""  # fmt: skip
    nu = out.shape[0]
    u_path = np.dot(cl_in, x0)
    x_path = np.dot(cl_st, x0)
    nup = u_path.shape[0]
    nxp = x_path.shape[0]
    keep = True
    for j in range(nup):
        if not (u_path[j] >= lims[0, j] - 1e-12 and u_path[j] <= lims[1, j] + 1e-12):
            keep = False
    for j in range(nxp):
        if not (x_path[j] >= lims[2, j] and x_path[j] <= lims[3, j]):
            keep = False
    if keep:
        for r in range(nu):
            out[r] = u_path[r]
        return
    counts[0] += 1
    free = np.dot(sphi, x0)
    fx = np.dot(f, x0)
    ns = g_slack.shape[0]
    nz = fx.shape[0] + ns
    g = np.empty(nz)
    for j in range(fx.shape[0]):
        g[j] = fx[j]
    for j in range(ns):
        g[fx.shape[0] + j] = g_slack[j]
    m = rows.shape[0]
    lba = np.empty(m)
    uba = np.empty(m)
    for j in range(n_open):
        lba[j] = -np.inf
        uba[nxp + j] = np.inf
    for j in range(nxp):
        lba[n_open + j] = lims[2, j] - free[j]
        uba[j] = lims[3, j] - free[j]
    z = np.empty(nz)
    status = solve_qp(j0, g, rows, lba, uba, lbz, ubz, z, max_iter, jm, rr, active, info, refresh)
    ok = status == OPTIMAL
    for j in range(nup):
        if not np.isfinite(z[j]):
            ok = False
    if not ok:
        counts[1] += 1
        for r in range(nu):
            out[r] = min(max(u_path[r], ufall[0, r]), ufall[1, r])
        return
    for r in range(nu):
        out[r] = z[r]


@jit
def run_sample(
    i: int,
    law: int,
    x0: FloatArray,
    n_samples: int,
    k_sub: int,
    dt: float,
    h: float,
    cp: FloatArray,
    cq: FloatArray,
    inertia: FloatArray,
    hh: FloatArray,
    vv: FloatArray,
    damping: FloatArray,
    s_inv_t: FloatArray,
    tmat: FloatArray,
    tlim: FloatArray,
    cog: FloatArray,
    fall_angle: float,
    check_limits: bool,
    act: Any,
    lower: FloatArray,
    upper: FloatArray,
    sens: FloatArray,
    gyro_link: int,
    noise: FloatArray,
    flags: IntArray,
    vecs: FloatArray,
    mats: FloatArray,
    kgain: FloatArray,
    act_idx: IntArray,
    ts: float,
    cl_in: FloatArray,
    cl_st: FloatArray,
    lims: FloatArray,
    f: FloatArray,
    sphi: FloatArray,
    g_slack: FloatArray,
    n_open: int,
    rows: FloatArray,
    lbz: FloatArray,
    ubz: FloatArray,
    j0: FloatArray,
    ufall: FloatArray,
    jm: FloatArray,
    rr: FloatArray,
    active: IntArray,
    info: IntArray,
    counts: IntArray,
    max_iter: int,
    refresh: int,
    ref: FloatArray,
    qm_log: FloatArray,
    servo: FloatArray,
    status: IntArray,
    last: IntArray,
    phi_end: FloatArray,
    saturated: IntArray,
    x_end: FloatArray,
    peak: FloatArray,
    sumsq: FloatArray,
    record: bool,
    x_log: FloatArray,
    u_log: FloatArray,
    uc_log: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Sample i's closed loop under ``law``, the outputs as ``_batch_kernel.run_sample``'s.

    ROBUST: ``flags`` (kalman, integral, mpc, compensate); ``vecs`` rows: q* − padded to
    2n (0), u* (1), dx_fixed (2), u_max (3), τ_dz (4), ε (5, entry 0); ``mats``: A, B, C,
    L of the filter (2n × 2n, B in the first l columns); ``kgain``: K (l × 2n, or × 3n
    with the integrators); the MPC's arrays as :func:`mpc_law`'s (one sample's rows).
    EXCITATION: ``ref`` (samples, l), ``vecs`` row 0: kp, kd, the torque limit;
    ``qm_log`` (samples, n): the measured angles at each instant.
    """  # fmt: skip
    n = x0.shape[1] // 2
    nx = 2 * n
    nl = tmat.shape[1]
    x = x0[i].copy()
    scratch = np.empty(2 * n * n + 22 * n)  # rk4_steps's scratch_size(n)
    qm = np.empty(nx)
    ucmd = np.empty(nl)
    u = np.zeros(nl)
    uc = np.empty(nl)
    tau = np.empty(n)
    # the controller's state: the filter's estimate, the integrators, the last input
    kx = np.zeros(nx)
    xi = np.zeros(nl)
    u_prev = np.zeros(nl)
    dx = np.empty(nx)
    err = np.empty(nx + nl)
    mv = np.empty(nl)
    fl = flags[i]
    vc = vecs[i]
    a_m, b_m, c_m, l_m = mats[i, 0], mats[i, 1, :, :nl].copy(), mats[i, 2], mats[i, 3]
    kg = kgain[i]
    n_err = kg.shape[1]
    errv = np.empty(n_err)
    st = BALANCED
    lst = n_samples
    sat = 0
    for k in range(n_samples + 1):
        if record:
            for j in range(nx):
                x_log[i, k, j] = x[j]
        st, detail = fall_rule(x, cog[i], fall_angle, check_limits, act, lower[i], upper[i])
        if st != BALANCED:
            lst = k
            phi_end[i] = detail
            break
        sense(k, x, act, sens[i], gyro_link, noise[i], qm)
        if law == 2:  # EXCITATION: PD towards the reference, clipped; log the angles
            kp, kd, lim = vc[0, 0], vc[0, 1], vc[0, 2]
            for r in range(nl):
                j = act_idx[r]
                ucmd[r] = min(max(kp * (ref[i, k, r] - qm[j]) - kd * qm[n + j], -lim), lim)
            for j in range(n):
                qm_log[i, k, j] = qm[j]
        else:  # ROBUST: RobustBalance.compute
            for j in range(nx):
                dx[j] = qm[j] - vc[0, j]
            if fl[0] != 0:  # the Kalman filter (reset on the first sample)
                if k == 0:
                    for j in range(nx):
                        kx[j] = dx[j]
                else:
                    pa = np.dot(a_m, kx)
                    pb = np.dot(b_m, u_prev)
                    for j in range(nx):
                        kx[j] = pa[j] + pb[j]
                cx = np.dot(c_m, kx)
                for j in range(nx):
                    err[j] = dx[j] - cx[j]
                corr = np.dot(l_m, err[:nx].copy())
                for j in range(nx):
                    kx[j] = kx[j] + corr[j]
                    dx[j] = kx[j]
            for j in range(nx):
                errv[j] = dx[j] - vc[2, j]
            if fl[1] != 0:  # integrators
                for r in range(nl):
                    errv[nx + r] = xi[r]
            if fl[2] != 0 and fl[1] == 0:
                mpc_law(
                    errv,
                    cl_in[i],
                    cl_st[i],
                    lims[i],
                    f[i],
                    sphi[i],
                    g_slack[i],
                    n_open,
                    rows[i],
                    lbz[i],
                    ubz[i],
                    j0[i],
                    ufall[i],
                    jm[i],
                    rr[i],
                    active[i],
                    info[i],
                    counts[i],
                    max_iter,
                    refresh,
                    mv,
                )
                for r in range(nl):
                    ucmd[r] = vc[1, r] + mv[r]
            else:
                kv = np.dot(kg, errv)
                for r in range(nl):
                    ucmd[r] = vc[1, r] - kv[r]
            for r in range(nl):
                raw = ucmd[r]
                um = vc[3, r]
                uu = min(max(raw, -um), um)
                if fl[1] != 0 and abs(raw) < um:  # conditional integration
                    xi[r] = xi[r] + ts * dx[act_idx[r]]
                elif fl[1] != 0:
                    xi[r] = xi[r] + 0.0
                u_prev[r] = uu - vc[1, r]
                if fl[3] != 0:
                    uu = uu + vc[4, r] * min(max(uu / vc[5, 0], -1.0), 1.0)
                ucmd[r] = uu
        st, over = actuate(k, ucmd, servo[i], u, peak[i], sumsq[i], record, u_log[i], uc_log[i])
        if st != BALANCED:
            lst = k
            break
        if over:
            sat += 1
        if k == n_samples:
            break
        plant_step(
            x, u, tlim[i], tmat, h, k_sub, cp[i], cq[i], inertia[i], hh[i], vv[i], damping[i],
            s_inv_t, uc, tau, scratch,
        )  # fmt: skip
    finish(st, lst, u, sumsq[i], record, u_log[i], uc_log[i])
    status[i] = st
    last[i] = lst
    saturated[i] = sat
    for j in range(nx):
        x_end[i, j] = x[j]


@jit_parallel
def closed_loop(law: int, x0: FloatArray, *rest: Any) -> None:  # pragma: no cover - compiled
    """Every sample's closed loop (:func:`run_sample`), the samples on Numba's threads."""
    for i in numba.prange(x0.shape[0]):
        run_sample(i, law, x0, *rest)


@jit
def closed_loop_serial(law: int, x0: FloatArray, *rest: Any) -> None:  # pragma: no cover
    """Every sample's closed loop (:func:`run_sample`), one after the other."""
    for i in range(x0.shape[0]):
        run_sample(i, law, x0, *rest)
