"""The compiled pieces of :mod:`bioloid.simulation.batch`'s closed loop, one sample and one
control instant at a time (the operations and their order are ``simulate``'s; see there):
the fall rule, the sensors, the linear law, the actuators, the plant over a period. The
sample loop that strings them together, under each law, is
:func:`bioloid.simulation._robust_kernel.run_sample`. Compiled on first use and cached on
disk (``cache=True``).

The arrays travel in groups, as tuples (:class:`~bioloid.simulation._batch_arrays.LoopArrays`
builds them; :func:`sample_views` takes sample i's rows of each):

* ``plant``: n_samples, k_sub, h, the chains' P, Q, inertia, h, v, friction (one row a
  sample), S⁻ᵀ, T, the torque limits (one row a sample);
* ``fall``: the CoG chains (samples, 4, n), fall_angle, check_limits, the actuated joints,
  the lower and upper limits (one row a sample);
* ``sensing``: the sensor options (one row a sample), the gyro's link, the noise
  (samples, k, columns);
* ``acts``: the servos (samples, 9, l), the peak torques, Σu² (samples, l), record, the
  logs of the torques delivered and requested (samples, k, l);
* ``outs``: status, last instant, the fall's detail, saturated instants, the final state,
  and the state's log (samples, k, 2n).

Numba's cache is keyed on each file only: after changing :mod:`bioloid.dynamics.compiled`
or :mod:`bioloid.control.qp` (whose kernels these call), delete this folder's
``__pycache__/*.nbi`` files so that they are compiled again.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bioloid.dynamics.compiled import jit, rk4_steps
from bioloid.units import FloatArray

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
Group = tuple[Any, ...]

# how a sample ended (kernel status codes)
BALANCED, NONFINITE, COG, LIMIT, UNBOUNDED = 0, 1, 2, 3, 4


@jit
def sample_views(
    i: int, plant: Group, fall: Group, sensing: Group, acts: Group
) -> tuple[Group, Group, Group, Group]:  # pragma: no cover - compiled
    """Sample i's rows of the groups ``plant``, ``fall``, ``sensing`` and ``acts`` (the
    module docstring's; ``plant`` without n_samples)."""
    _, k_sub, h, cp, cq, inertia, hh, vv, damping, s_inv_t, tmat, tlim = plant
    cog, fall_angle, check_limits, act, lower, upper = fall
    sens, gyro_link, noise = sensing
    servo, peak, sumsq, record, u_log, uc_log = acts
    return (
        (k_sub, h, cp[i], cq[i], inertia[i], hh[i], vv[i], damping[i], s_inv_t, tmat, tlim[i]),
        (cog[i], fall_angle, check_limits, act, lower[i], upper[i]),
        (sens[i], gyro_link, noise[i]),
        (servo[i], peak[i], sumsq[i], record, u_log[i], uc_log[i]),
    )


@jit
def fall_rule(x: FloatArray, fall: Group) -> tuple[int, float]:  # pragma: no cover - compiled
    """The fall rule on the true state ``x`` (2n): ``BALANCED``, or ``NONFINITE``, ``COG``
    (detail: the CoG angle) or ``LIMIT`` (detail: the joint). ``fall``: one sample's group,
    its CoG chain (4, n): length, CoG along, across, mass."""
    cog, fall_angle, check_limits, act, lower, upper = fall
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
    k: int, x: FloatArray, act: BoolArray, sensing: Group, qm: FloatArray
) -> None:  # pragma: no cover - compiled
    """``Sensors.measure`` at instant k into ``qm`` (2n): noise, encoders, gyro. ``sensing``:
    one sample's group; its options: encoder on, gyro on, encoder step, speed step, gyro
    step, angle, rate and gyro noise std; its noise: (k, columns) standard normals."""
    sens, gyro_link, noise = sensing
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
    k: int, ucmd: FloatArray, u: FloatArray, acts: Group
) -> tuple[int, bool]:  # pragma: no cover - compiled
    """The actuators on the request ``ucmd``: ``UNBOUNDED`` if it is not finite, else
    ``BALANCED``, the delivered torques in ``u`` (peak and Σu² updated, logged if
    ``record``) and whether a request passed the saturation limit. ``acts``: one sample's
    group; its servos (9, l): servo flag, servos, slope, full scale, dead-zone units, max
    torque, quantise flag, the ideal limit and the saturation limit."""
    servo, peak, sumsq, record, u_log, uc_log = acts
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
def linear_law(
    qm: FloatArray, neg_k: FloatArray, x_ref: FloatArray, ucmd: FloatArray, diff: FloatArray
) -> None:  # pragma: no cover - compiled
    """u = (−K)·(x̂ − x_ref) into ``ucmd``, as StateFeedback's ``-K @ (x̂ − x_ref)``
    (``np.dot``: the BLAS call NumPy's ``@`` makes), x̂ − x_ref in ``diff``."""
    for j in range(qm.shape[0]):
        diff[j] = qm[j] - x_ref[j]
    np.dot(neg_k, diff, ucmd)


@jit
def mujoco_instant(
    k: int,
    qpos: FloatArray,
    qvel: FloatArray,
    ctrl: FloatArray,
    x: FloatArray,
    x_log: FloatArray,
    views: tuple[Group, Group, Group],
    law: tuple[FloatArray, FloatArray],
    work: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[int, float, bool]:  # pragma: no cover - compiled
    """One control instant k of one sample on MuJoCo's state, in ``simulate``'s order:
    ``x`` ← (``qpos``, ``qvel``) (MuJoCo's own arrays, the first n entries; logged if
    ``record``), :func:`fall_rule`, :func:`sense`, :func:`linear_law`, :func:`actuate`.
    ``views``: the sample's fall, sensing and acts groups; ``law``: −K and x_ref; ``work``:
    the measurement, the request, the torques and x̂ − x_ref.

    Returns (status, detail, saturated): ``BALANCED`` and the delivered torques in ``ctrl``,
    or how the run ended, with its detail.
    """
    fall, sensing, acts = views
    qm, ucmd, u, diff = work
    n = x.shape[0] // 2
    for j in range(n):
        x[j] = qpos[j]
        x[n + j] = qvel[j]
    if acts[3]:
        for j in range(2 * n):
            x_log[k, j] = x[j]
    st, detail = fall_rule(x, fall)
    if st != BALANCED:
        return st, detail, False
    sense(k, x, fall[3], sensing, qm)
    linear_law(qm, law[0], law[1], ucmd, diff)
    st, over = actuate(k, ucmd, u, acts)
    if st == BALANCED:
        for r in range(u.shape[0]):
            ctrl[r] = u[r]
    return st, 0.0, over


@jit
def plant_step(
    x: FloatArray, u: FloatArray, plant: Group, uc: FloatArray, tau: FloatArray, scratch: FloatArray
) -> None:  # pragma: no cover - compiled
    """The plant over one period: the torque clamp, T·u, ``k_sub`` RK4 steps of h.
    ``plant``: one sample's group (:func:`sample_views`)."""
    k_sub, h, cp, cq, inertia, hh, vv, damping, s_inv_t, tmat, tlim = plant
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
def finish(st: int, lst: int, u: FloatArray, acts: Group) -> None:  # pragma: no cover
    """A run that ended at instant ``lst`` > 0: that instant has no control action of its
    own (``simulate``): the last one counts again."""  # fmt: skip
    _, _, sumsq, record, u_log, uc_log = acts
    if st != BALANCED and lst > 0:
        for r in range(u.shape[0]):
            sumsq[r] += u[r] * u[r]
            if record:
                u_log[lst, r] = u_log[lst - 1, r]
                uc_log[lst, r] = uc_log[lst - 1, r]
