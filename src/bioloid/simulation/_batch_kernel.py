"""The compiled kernels of :mod:`bioloid.simulation.batch`: one sample's closed loop, and
all samples on Numba's threads (the operations and their order are ``simulate``'s; see
there). Compiled on first use and cached on disk (``cache=True``).

Numba's cache is keyed on this file only: after changing :mod:`bioloid.dynamics.compiled`
(whose ``rk4_steps`` this kernel calls), delete this module's ``__pycache__/*.nbi`` files
so that it is compiled again.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from bioloid.dynamics.compiled import jit, jit_parallel, rk4_steps
from bioloid.units import FloatArray

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

# how a sample ended (kernel status codes)
BALANCED, NONFINITE, COG, LIMIT, UNBOUNDED = 0, 1, 2, 3, 4


@jit
def fall_rule(
    x: FloatArray,
    cog: FloatArray,
    fall_angle: float,
    check_limits: bool,
    act: BoolArray,
    lower: FloatArray,
    upper: FloatArray,
) -> tuple[int, float]:  # pragma: no cover - compiled
    """The fall rule on the true state ``x`` (2n): ``BALANCED``, or ``NONFINITE``, ``COG``
    (detail: the CoG angle) or ``LIMIT`` (detail: the joint). ``cog``: (4, n) length, CoG
    along, across, mass of the fall rule's chain."""
    n = x.shape[0] // 2
    for j in range(2 * n):
        if not math.isfinite(x[j]):
            return NONFINITE, 0.0
    # the fall rule's CoG: PlanarChain.com of the sample's chain
    a = 0.0
    px = 0.0
    py = 0.0
    cx = 0.0
    cy = 0.0
    msum = 0.0
    for j in range(n):
        a += x[j]
        c = math.cos(a)
        s = math.sin(a)
        cx += (px + (cog[1, j] * c - cog[2, j] * s)) * cog[3, j]
        cy += (py + (cog[1, j] * s + cog[2, j] * c)) * cog[3, j]
        px += cog[0, j] * c
        py += cog[0, j] * s
        msum += cog[3, j]
    phi = math.atan2(cx / msum, cy / msum)
    if abs(phi) > fall_angle:
        return COG, phi
    if check_limits:
        for j in range(n):
            if act[j] and (x[j] < lower[j] or x[j] > upper[j]):
                return LIMIT, float(j)
    return BALANCED, 0.0


@jit
def sense(
    k: int,
    x: FloatArray,
    act: BoolArray,
    sens: FloatArray,
    gyro_link: int,
    noise: FloatArray,
    qm: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``Sensors.measure`` at instant k into ``qm`` (2n): noise, encoders, gyro. ``sens``:
    encoder on, gyro on, encoder step, speed step, gyro step, angle, rate and gyro noise
    std; ``noise``: (samples, k) standard normals."""
    n = x.shape[0] // 2
    enc_step, speed_step, gyro_step = sens[2], sens[3], sens[4]
    std_a, std_r, std_g = sens[5], sens[6], sens[7]
    col = 0
    for j in range(n):
        z = 0.0
        if std_a != 0.0:
            z = std_a * noise[k, col + j]
        qm[j] = x[j] + z
    if std_a != 0.0:
        col += n
    for j in range(n):
        z = 0.0
        if std_r != 0.0:
            z = std_r * noise[k, col + j]
        qm[n + j] = x[n + j] + z
    if std_r != 0.0:
        col += n
    if sens[0] != 0.0:
        for j in range(n):
            if enc_step > 0.0:
                qm[j] = np.rint(qm[j] / enc_step) * enc_step
            if act[j] and speed_step > 0.0:
                qm[n + j] = np.rint(qm[n + j] / speed_step) * speed_step
    if sens[1] != 0.0:
        g = 0.0
        for j in range(gyro_link + 1):
            g += x[n + j]
        z = 0.0
        if std_g != 0.0:
            z = std_g * noise[k, col]
        g = g + z
        if gyro_step > 0.0:
            g = np.rint(g / gyro_step) * gyro_step
        rest = 0.0
        for j in range(1, gyro_link + 1):
            rest += qm[n + j]
        qm[n] = g - rest


@jit
def actuate(
    k: int,
    ucmd: FloatArray,
    servo: FloatArray,
    u: FloatArray,
    peak: FloatArray,
    sumsq: FloatArray,
    record: bool,
    u_log: FloatArray,
    uc_log: FloatArray,
) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The actuators on the request ``ucmd``: ``UNBOUNDED`` if it is not finite, else
    ``BALANCED``, the delivered torques in ``u`` (peak and Σu² updated, logged if
    ``record``) and whether a request passed the saturation limit. ``servo``: (9, l) servo
    flag, servos, slope, full scale, dead-zone units, max torque, quantise flag, the ideal
    limit and the saturation limit."""
    nl = ucmd.shape[0]
    for r in range(nl):
        if not math.isfinite(ucmd[r]):
            return UNBOUNDED, False
    for r in range(nl):
        if servo[0, r] != 0.0:
            nserv, slope, full = servo[1, r], servo[2, r], servo[3, r]
            units = (ucmd[r] / nserv) / slope
            if servo[6, r] != 0.0:
                units = np.rint(units)
            units = min(max(units, -full), full)
            units = min(max(units, -full), full)
            per = np.sign(units) * slope * max(0.0, abs(units) - servo[4, r])
            per = min(max(per, -servo[5, r]), servo[5, r])
            tot = 0.0
            for _ in range(int(nserv)):
                tot += per
            u[r] = tot
        else:
            u[r] = min(max(ucmd[r], -servo[7, r]), servo[7, r])
    over = False
    for r in range(nl):
        if record:
            uc_log[k, r] = ucmd[r]
            u_log[k, r] = u[r]
        peak[r] = max(peak[r], abs(u[r]))
        sumsq[r] += u[r] * u[r]
        if abs(ucmd[r]) > servo[8, r] + 1e-12:
            over = True
    return BALANCED, over


@jit
def instant(
    k: int,
    x: FloatArray,
    cog: FloatArray,
    fall_angle: float,
    check_limits: bool,
    act: BoolArray,
    lower: FloatArray,
    upper: FloatArray,
    sens: FloatArray,
    gyro_link: int,
    noise: FloatArray,
    neg_k: FloatArray,
    x_ref: FloatArray,
    servo: FloatArray,
    qm: FloatArray,
    ucmd: FloatArray,
    u: FloatArray,
    peak: FloatArray,
    sumsq: FloatArray,
    record: bool,
    u_log: FloatArray,
    uc_log: FloatArray,
) -> tuple[int, float, bool]:  # pragma: no cover - compiled
    """One control instant k of one sample with the linear law, in ``simulate``'s order:
    :func:`fall_rule`, :func:`sense`, u = (−K)·(x̂ − x_ref), :func:`actuate`.

    Returns (status, detail, saturated): ``BALANCED`` and the delivered torques in ``u``
    (and ``ucmd``, the request), or how the run ended, with its detail; ``u`` is then left
    as it was.
    """
    st, detail = fall_rule(x, cog, fall_angle, check_limits, act, lower, upper)
    if st != BALANCED:
        return st, detail, False
    sense(k, x, act, sens, gyro_link, noise, qm)
    # as StateFeedback's -K @ (x̂ − x_ref): np.dot is the BLAS call NumPy's @ makes
    ucmd[:] = np.dot(neg_k, qm - x_ref)
    st, over = actuate(k, ucmd, servo, u, peak, sumsq, record, u_log, uc_log)
    return st, 0.0, over


@jit
def mujoco_instant(
    k: int,
    qpos: FloatArray,
    qvel: FloatArray,
    ctrl: FloatArray,
    x: FloatArray,
    x_log: FloatArray,
    *rest: Any,
) -> tuple[int, float, bool]:  # pragma: no cover - compiled
    """:func:`instant` on MuJoCo's state: ``x`` ← (``qpos``, ``qvel``) (MuJoCo's own arrays,
    the first n entries), logged if ``record``; on ``BALANCED`` the torques go to ``ctrl``.
    ``rest`` are :func:`instant`'s arguments after ``x`` (``cog`` … ``uc_log``)."""
    record, u = rest[-3], rest[-6]
    n = x.shape[0] // 2
    for j in range(n):
        x[j] = qpos[j]
        x[n + j] = qvel[j]
    if record:
        for j in range(2 * n):
            x_log[k, j] = x[j]
    st, detail, over = instant(k, x, *rest)
    if st == BALANCED:
        for r in range(u.shape[0]):
            ctrl[r] = u[r]
    return st, detail, over


@jit
def plant_step(
    x: FloatArray,
    u: FloatArray,
    tlim: FloatArray,
    tmat: FloatArray,
    h: float,
    k_sub: int,
    cp: FloatArray,
    cq: FloatArray,
    inertia: FloatArray,
    hh: FloatArray,
    vv: FloatArray,
    damping: FloatArray,
    s_inv_t: FloatArray,
    uc: FloatArray,
    tau: FloatArray,
    scratch: FloatArray,
) -> None:  # pragma: no cover - compiled
    """The plant over one period: the torque clamp, T·u, ``k_sub`` RK4 steps of h."""
    n = tau.shape[0]
    nl = u.shape[0]
    for r in range(nl):
        uc[r] = min(max(u[r], -tlim[r]), tlim[r])
    for j in range(n):
        acc = 0.0
        for r in range(nl):
            acc += tmat[j, r] * uc[r]
        tau[j] = acc
    rk4_steps(x, tau, h, k_sub, cp, cq, inertia, hh, vv, damping, s_inv_t, scratch)


@jit
def finish(
    st: int,
    lst: int,
    u: FloatArray,
    sumsq: FloatArray,
    record: bool,
    u_log: FloatArray,
    uc_log: FloatArray,
) -> None:  # pragma: no cover - compiled
    """A run that ended at instant ``lst`` > 0: that instant has no control action of its
    own (``simulate``): the last one counts again."""  # fmt: skip
    if st != BALANCED and lst > 0:
        for r in range(u.shape[0]):
            sumsq[r] += u[r] * u[r]
            if record:
                u_log[lst, r] = u_log[lst - 1, r]
                uc_log[lst, r] = uc_log[lst - 1, r]


@jit
def run_sample(
    i: int,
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
    act: BoolArray,
    lower: FloatArray,
    upper: FloatArray,
    sens: FloatArray,
    gyro_link: int,
    noise: FloatArray,
    neg_k: FloatArray,
    x_ref: FloatArray,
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
    """Sample i's closed loop: :func:`instant` at each control instant, then the plant's
    torque clamp, T·u and ``k_sub`` RK4 steps of ``h``; its results into the out arrays."""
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
    st = BALANCED
    lst = n_samples
    sat = 0
    for k in range(n_samples + 1):
        if record:
            for j in range(nx):
                x_log[i, k, j] = x[j]
        st, detail, over = instant(
            k, x, cog[i], fall_angle, check_limits, act, lower[i], upper[i], sens[i], gyro_link,
            noise[i], neg_k[i], x_ref[i], servo[i], qm, ucmd, u, peak[i], sumsq[i], record,
            u_log[i], uc_log[i],
        )  # fmt: skip
        if st != BALANCED:
            lst = k
            phi_end[i] = detail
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
def closed_loop(x0: FloatArray, *rest: Any) -> None:  # pragma: no cover - compiled
    """Every sample's closed loop (:func:`run_sample`, whose arguments after ``i`` these are),
    the samples on Numba's threads."""
    for i in numba.prange(x0.shape[0]):
        run_sample(i, x0, *rest)


@jit
def closed_loop_serial(x0: FloatArray, *rest: Any) -> None:  # pragma: no cover - compiled
    """Every sample's closed loop (:func:`run_sample`), one after the other on this thread."""
    for i in range(x0.shape[0]):
        run_sample(i, x0, *rest)
