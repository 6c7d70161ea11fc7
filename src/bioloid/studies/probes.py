"""Study options of the balance: the cell filter and the dither (docs/control.md's studies).

Two variations of :class:`~bioloid.control.robust.RobustBalance` that the studies measured
and the package's controllers do not use: estimating with
:class:`~bioloid.control.estimators.CellKalmanFilter` (each quantised reading as the cell it
names, the gyroscope as its own channel), and a sinusoidal torque added to the request
before it is clipped, so that the quantised readings change cell often and their rounding
errors decorrelate (non-subtractive dither). :class:`ProbedBalance` is the balance with
them; :func:`probed_controller` builds the ``robust`` or ``identified`` design with them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.base import Measurement
from bioloid.control.estimators import CellKalmanFilter
from bioloid.control.robust import RobustBalance, RobustOptions, identified_options
from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError, check_nonnegative
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.units import RAD_PER_TICK, RADS_PER_SPEED_UNIT, FloatArray


@dataclass(frozen=True)
class ProbeOptions:
    """The study options of a :class:`ProbedBalance` (all off by default).

    Attributes
    ----------
    cells
        Estimate with :class:`~bioloid.control.estimators.CellKalmanFilter` instead of the
        steady-state filter, with the same process noise.
    cell_margin
        The cell filter's ``margin`` (rad or rad/s, every channel).
    dither
        Amplitude (N·m, one value or one per actuated joint) of a sinusoidal torque added to
        the request before it is clipped. The filter predicts with it, as with any applied
        torque; 0 is off.
    dither_hz
        The dither's frequency (Hz), below the Nyquist rate ``0.5 / ts``; the joints' phases
        are a quarter period apart.
    """

    cells: bool = False
    cell_margin: float = 0.0
    dither: float | ArrayLike = 0.0
    dither_hz: float = 13.7


class ProbedBalance(RobustBalance):
    """:class:`~bioloid.control.robust.RobustBalance` with the study options ``probes``.

    Parameters
    ----------
    robot, options
        As :class:`~bioloid.control.robust.RobustBalance`.
    probes
        The study options (:class:`ProbeOptions`).
    **design
        The keywords of :class:`~bioloid.control.robust.RobustBalance` (``ts``, ``chain``,
        ``deadzone_torque``, ``name``, ``estimator``).
    """

    def __init__(
        self,
        robot: ChainRobot,
        options: RobustOptions | None = None,
        probes: ProbeOptions | None = None,
        **design: Any,
    ) -> None:
        super().__init__(robot, options, **design)
        p = probes if probes is not None else ProbeOptions()
        self.probes = p
        n, l_in = self.n, self._act.size
        m = 2 * n
        self.cells = bool(p.cells)
        if self.cells:
            k = robot.gyro_link
            rows = np.zeros((2 * n, m))
            rows[:n, :n] = np.eye(n)
            rows[n, n : n + k + 1] = 1.0  # the gyroscope: the absolute rate of link k
            rows[n + 1 :, n + 1 :] = np.eye(n - 1)
            steps = [RAD_PER_TICK] * n + [robot.gyro_resolution] + [RADS_PER_SPEED_UNIT] * (n - 1)
            margin = check_nonnegative("cell_margin", p.cell_margin)
            self._kf = CellKalmanFilter(
                self._ad, self._bd, rows, steps, self._qn, self.kalman_design.P, margin
            )
        dither = p.dither
        try:
            amp = np.asarray(dither, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"dither must be amplitudes in N·m, got {dither!r}") from None
        if amp.ndim > 1 or (amp.ndim == 1 and amp.size != l_in):
            raise InputError(
                f"dither must be one amplitude or {l_in} (one per actuated joint), "
                f"got {np.asarray(dither).tolist()!r}"
            )
        if not np.all(np.isfinite(amp)) or np.any(amp < 0):
            raise InputError(
                f"dither must be finite amplitudes >= 0 N·m, got {np.asarray(dither).tolist()!r}"
            )
        self.dither = np.broadcast_to(amp, (l_in,)).copy()
        hz = p.dither_hz
        if not (isinstance(hz, (int, float)) and math.isfinite(hz) and hz > 0):
            raise InputError(f"dither_hz must be a positive number, got {hz!r}")
        self.dither_hz = float(hz)
        if self.dither_hz >= 0.5 / self.ts:
            raise InputError(
                f"dither_hz must lie below the Nyquist rate {0.5 / self.ts:g} Hz, got {hz!r}"
            )
        self._dither_w = 2 * math.pi * self.dither_hz
        self._dither_phase = 0.5 * math.pi * np.arange(l_in)
        self._dithering = bool(np.any(self.dither))

    def _filter_input(self, dx_meas: FloatArray, meas: Measurement) -> FloatArray:
        if not self.cells:
            return dx_meas
        if meas.gyro is None:
            raise InputError("the cell filter needs the gyroscope's reading, got none")
        n = self.n
        return np.concatenate([dx_meas[:n], [meas.gyro], dx_meas[n + 1 :]])

    def _excite(self, t: float, raw: FloatArray) -> FloatArray:
        if not self._dithering:
            return raw
        return np.asarray(raw + self.dither * np.sin(self._dither_w * t + self._dither_phase))


def probed_controller(
    design: str,
    robot: ChainRobot | None = None,
    *,
    ts: float = 0.01,
    chain: PlanarChain | None = None,
    deadzone_torque: ArrayLike | None = None,
    cells: bool = False,
    cell_margin: float = 0.0,
    dither: float | ArrayLike = 0.0,
    dither_hz: float = 13.7,
    **options: Any,
) -> ProbedBalance:
    """The ``robust`` or ``identified`` controller (``design``) with the study options.

    ``options`` are those of :func:`~bioloid.control.robust.robust_controller` or of
    :func:`~bioloid.control.robust.identified_controller` (which needs ``chain``).

    Raises
    ------
    InputError
        An unknown ``design``, ``identified`` without ``chain``, or a bad option.
    """
    robot = robot if robot is not None else load_chain_robot("gymnast")
    probes = ProbeOptions(cells, cell_margin, dither, dither_hz)
    if design == "robust":
        return ProbedBalance(
            robot,
            RobustOptions(**options),
            probes,
            ts=ts,
            chain=chain,
            deadzone_torque=deadzone_torque,
        )
    if design == "identified":
        if chain is None:
            raise InputError("the identified design needs the identified chain (chain=...)")
        opts, kind = identified_options(chain, **options)
        return ProbedBalance(
            robot,
            opts,
            probes,
            ts=ts,
            chain=chain,
            deadzone_torque=deadzone_torque,
            name="identified",
            estimator=kind,
        )
    raise InputError(f"design must be 'robust' or 'identified', got {design!r}")


def _robust_probed(robot: ChainRobot | None = None, **options: Any) -> ProbedBalance:
    return probed_controller("robust", robot, **options)


def _identified_probed(robot: ChainRobot | None = None, **options: Any) -> ProbedBalance:
    return probed_controller("identified", robot, **options)


def register_probed() -> None:
    """Register ``robust-probed`` and ``identified-probed``: the two designs with the study
    options, buildable by name (``bioloid.control.registry``) in this process.

    Called by a study script that runs them through the Monte Carlo or the scenarios by
    name (e.g. ``docs/studies/near_fstar.py``); the package itself never registers them.
    """
    from bioloid.control.registry import ControllerSpec, register_controller

    register_controller(
        "robust-probed",
        ControllerSpec(_robust_probed, description="robust with the study options"),
        replace=True,
    )
    register_controller(
        "identified-probed",
        ControllerSpec(
            _identified_probed,
            needs_identification=True,
            description="identified with the study options",
        ),
        replace=True,
    )
