"""The batched, compiled closed loop (:mod:`bioloid.simulation.batch`) with controllers that
have a state: :class:`~bioloid.control.robust.RobustBalance` (``robust``, ``identified``:
the Kalman filter, the integrators, the dead-zone compensation and the MPC of
:class:`~bioloid.control.mpc.ConstrainedLQR`), and the PD excitation of the hanging
experiment (a reference tracked by the actuated joints, the measured angles logged).

Each sample's outcome and trajectory are what :func:`~bioloid.simulation.loop.simulate`
gives for it: the kernel (:mod:`bioloid.simulation._robust_kernel`) does
``RobustBalance.compute``'s operations in its order, its matrix products through the
BLAS NumPy's ``@`` uses, and the MPC's QP with the same compiled solver
(:func:`bioloid.control.qp.solve_qp`, warm-started from the sample's own last active set):
``tests/simulation/test_batch_robust.py`` finds them equal to the bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.robust import RobustBalance
from bioloid.errors import InputError
from bioloid.simulation import _robust_kernel as _rk
from bioloid.simulation._batch_arrays import LoopArrays, law_arrays, loop_arrays, run_law
from bioloid.simulation.batch import BatchResult, simulate_batch
from bioloid.simulation.plants import PlanarPlant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.task import FALL_ANGLE
from bioloid.units import FloatArray


def _pad(rows: Sequence[ArrayLike], width: int) -> FloatArray:
    """Rows of different lengths as one zero-padded (len(rows), width) array."""
    out = np.zeros((len(rows), width))
    for k, r in enumerate(rows):
        v = np.asarray(r, dtype=float).reshape(-1)
        out[k, : v.size] = v
    return out


def _robust_arrays(ctrls: Sequence[RobustBalance], n: int, nl: int) -> dict[str, Any]:
    """The kernel's controller arrays, stacked over the samples."""
    laws = [c.law_arrays() for c in ctrls]
    nx = 2 * n
    first = laws[0]
    for w in laws:
        if w["integral"] != first["integral"] or (w["mpc"] is None) != (first["mpc"] is None):
            raise InputError("every controller of a batch must have the same structure "
                             "(integral action, MPC)")  # fmt: skip
    nb = len(laws)
    out = law_arrays(nb, nl, max(nx, nl))
    flags = np.array(
        [[w["kalman"], w["integral"], w["mpc"] is not None, w["compensate"]] for w in laws],
        dtype=np.int64,
    )
    width = max(nx, nl)
    vecs = out["vecs"]
    mats = np.zeros((nb, 4, nx, nx))
    for k, w in enumerate(laws):
        vecs[k] = _pad(
            [np.r_[w["q_star"], np.zeros(n)], w["u_star"], w["dx_fixed"], w["u_max"],
             w["tau_dz"], [w["smoothing"]]],
            width,
        )  # fmt: skip
        mats[k, 0], mats[k, 2], mats[k, 3] = w["A"], w["C"], w["L"]
        mats[k, 1, :, :nl] = w["B"]
    kgain = np.ascontiguousarray(np.stack([w["K"] for w in laws]), dtype=float)
    out.update(
        flags=flags, vecs=vecs, mats=mats, kgain=kgain,
        act_idx=np.asarray(first["act"], dtype=np.int64), ts=float(first["ts"]),
    )  # fmt: skip
    if first["mpc"] is not None:
        mpcs = [w["mpc"].law_arrays() for w in laws]
        nz = mpcs[0]["H"].shape[0]
        out.update(
            cl_in=np.stack([m["cl_inputs"] for m in mpcs]),
            cl_st=np.stack([m["cl_states"] for m in mpcs]),
            lims=np.stack(
                [
                    _pad(
                        [m["ulo"], m["uhi"], m["xlo"], m["xhi"]], max(m["ulo"].size, m["xlo"].size)
                    )
                    for m in mpcs
                ]
            ),
            f=np.stack([m["F"] for m in mpcs]),
            sphi=np.stack([m["sphi"] for m in mpcs]),
            g_slack=np.stack([m["g_slack"] for m in mpcs]),
            n_open=int(mpcs[0]["n_open"]),
            rows=np.stack([m["A"] for m in mpcs]),
            lbz=np.stack([m["lbz"] for m in mpcs]),
            ubz=np.stack([m["ubz"] for m in mpcs]),
            j0=np.stack([m["J0"] for m in mpcs]),
            ufall=np.stack([np.stack([m["u_lower"], m["u_upper"]]) for m in mpcs]),
            jm=np.zeros((nb, nz, nz)),
            rr=np.zeros((nb, nz, nz)),
            active=np.zeros((nb, nz), dtype=np.int64),
            info=np.zeros((nb, 4), dtype=np.int64),
            max_iter=int(mpcs[0]["max_iter"]),
            refresh=int(mpcs[0]["refresh"]),
        )
    return out


def _run(
    law: int, lp: LoopArrays, arrays: dict[str, Any], threads: int | None
) -> tuple[float, Any]:
    """Call the kernel; returns its wall time and the per-sample (solves, fallbacks)."""
    return run_law(law, lp, arrays, threads), arrays["counts"]


def _check_planar(plants: Sequence[Any]) -> None:
    for p in plants:
        if not isinstance(p, PlanarPlant):
            raise InputError(
                f"the batched loop with a stateful controller runs PlanarPlants, got "
                f"{type(p).__name__}"
            )


def simulate_batch_robust(
    plants: Sequence[PlanarPlant], controllers: Sequence[RobustBalance], **options: Any
) -> BatchResult:
    """:func:`~bioloid.simulation.batch.simulate_batch` (``options``: its keyword arguments)
    with one :class:`~bioloid.control.robust.RobustBalance` per sample (each its own design,
    as the ``identified`` controller of each Monte Carlo draw), on planar plants.

    ``meta["qp_solves"]``, ``meta["qp_fallbacks"]``: per sample, the MPC's QPs and its
    failed ones (``ConstrainedLQR.solves``, ``fallbacks``).

    Raises
    ------
    InputError
        For another controller (a subclass too: a study's), another filter, controllers of
        different structures, or a plant that is not planar; and as ``simulate_batch``.
    """
    ctrls = list(controllers)
    for c in ctrls:
        if type(c) is not RobustBalance:
            raise InputError(
                f"simulate_batch_robust runs RobustBalance controllers, got {type(c).__name__}"
            )
    _check_planar(plants)
    if len(ctrls) != len(plants):
        raise InputError(f"give one controller per plant ({len(plants)}), got {len(ctrls)}")
    return simulate_batch(plants, ctrls, **options)


def _run_robust(lp: LoopArrays, ctrls: Sequence[RobustBalance], threads: int | None) -> BatchResult:
    """The batch of :func:`simulate_batch_robust` on its arrays ``lp``."""
    arrays = _robust_arrays(ctrls, lp.n, lp.nl)
    wall, counts = _run(_rk.ROBUST, lp, arrays, threads)
    res = lp.result(ctrls, wall, threads)
    res.meta.update(qp_solves=counts[:, 0].tolist(), qp_fallbacks=counts[:, 1].tolist())
    return res


@dataclass(frozen=True)
class _Tracking:
    """The excitation as the outcome's wording needs it (period, set point, name)."""

    ts: float
    q_ref: FloatArray
    name: str = "hanging-excitation"


@dataclass(frozen=True)
class ExcitationBatch:
    """The PD excitation's batch: the runs, and what each sample's controller logged.

    Attributes
    ----------
    result
        The runs (:class:`BatchResult`).
    q
        The measured angles at each instant, (N, samples + 1, n).
    u
        The commanded torques, (N, samples + 1, l).
    """

    result: BatchResult
    q: FloatArray
    u: FloatArray


def simulate_batch_excitation(
    plants: Sequence[PlanarPlant],
    reference: ArrayLike,
    *,
    kp: float,
    kd: float,
    torque_limit: float,
    ts: float,
    duration: float,
    q0: ArrayLike,
    sensors: SensorConfig | None = None,
    actuators: Any = None,
    seeds: int | Sequence[int] = 0,
    fall_angle: float = FALL_ANGLE,
    check_limits: bool = True,
) -> ExcitationBatch:
    """The actuated joints track ``reference`` (samples + 1, l: its value at each control
    instant k·ts, for all samples) by ``clip(kp·(ref − q) − kd·q̇, ±torque_limit)`` on the
    measured state, batched: the hanging experiment's loop
    (``studies.hangtest.ExcitationController``), its logs returned.

    Raises
    ------
    InputError
        If ``reference`` does not have a row per control instant and a column per
        actuated joint, or a plant is not planar; and as ``simulate_batch``.
    """
    _check_planar(plants)
    nb = len(plants)
    n = plants[0].robot.n if plants else 0
    track = _Tracking(ts=float(ts), q_ref=np.zeros(n))
    lp = loop_arrays(
        plants, [track] * nb, duration=duration, q0=q0, qd0=None, sensors=sensors,
        actuators=actuators, seeds=seeds, fall_angle=fall_angle, check_limits=check_limits,
        record=True, threads=1,
    )  # fmt: skip
    ref = np.asarray(reference, dtype=float)
    if ref.shape != (lp.n_samples + 1, lp.nl):
        raise InputError(
            f"reference must be ({lp.n_samples + 1}, {lp.nl}): one row per control instant, "
            f"got {ref.shape}"
        )
    arrays = law_arrays(nb, lp.nl, max(3, lp.nl))
    arrays["vecs"][:, 0, :3] = (kp, kd, torque_limit)
    arrays["act_idx"] = np.flatnonzero([j.actuated for j in plants[0].robot.joints]).astype(
        np.int64
    )
    arrays["ref"] = np.ascontiguousarray(np.broadcast_to(ref, (nb, *ref.shape)))
    arrays["qm_log"] = np.zeros((nb, lp.n_samples + 1, lp.n))
    wall, _ = _run(_rk.EXCITATION, lp, arrays, 1)
    res = lp.result([track] * nb, wall, 1)
    return ExcitationBatch(result=res, q=arrays["qm_log"], u=lp.outputs["uc_log"])
