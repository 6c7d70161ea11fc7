"""The compiled, batched closed loop against today's per-sample ``simulate``.

Each sample of a batch must end as ``simulate`` ends it (the same balanced, fell_at and
reason; the torque figures to 1e-12) along the same trajectory (1e-9). The kernels are
compiled once per process (Numba caches them on disk).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.controllers import dlqr_controller
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.actuators import IdealActuator, ServoActuator
from bioloid.simulation.batch import simulate_batch, simulate_compiled
from bioloid.simulation.loop import SimResult, simulate
from bioloid.simulation.plants import MujocoPlant, PlanarPlant, make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.studies.draws import MonteCarloConfig
from bioloid.studies.hangtest import plant_controller
from bioloid.studies.montecarlo import SampleSetup, build_sample, run_montecarlo
from bioloid.studies.scenarios import get_scenario

#: the Monte Carlo's draws (every non-ideality: the DLQR falls on all of them) and gentler
#: ones (little friction and dead zone: most balance), so a batch mixes both endings
DEFAULT = MonteCarloConfig(samples=50, seed=0, duration=1.5)
GENTLE = MonteCarloConfig(
    samples=20, seed=1, duration=1.5, friction=(0.0, 0.05), deadzone=(0.0, 0.02)
)


def _same(ref: SimResult, got: SimResult) -> float:
    """Assert the same outcome; return the largest trajectory difference."""
    a, b = ref.outcome, got.outcome
    assert (b.balanced, b.fell_at, b.reason) == (a.balanced, a.fell_at, a.reason)
    assert b.duration == a.duration
    assert b.saturation == pytest.approx(a.saturation, abs=1e-12)
    for f in ("peak_torque", "rms_torque"):
        assert_allclose(getattr(b, f), getattr(a, f), rtol=1e-12, atol=1e-12)
    assert b.final_error == pytest.approx(a.final_error, rel=1e-9, abs=1e-9)
    assert b.final_cog_angle == pytest.approx(a.final_cog_angle, abs=1e-9)
    ta, tb = ref.trajectory, got.trajectory
    assert tb.q.shape == ta.q.shape
    assert_allclose(tb.t, ta.t, rtol=0, atol=0)
    assert tb.meta == ta.meta
    return max(
        float(np.abs(getattr(ta, f) - getattr(tb, f)).max()) for f in ("q", "qd", "u", "u_cmd")
    )


def _batch(setups: list[SampleSetup], duration: float, **kw: Any) -> list[SimResult]:
    """The batch of ``setups``, recorded, on one thread unless ``threads`` says otherwise
    (the threaded kernel costs its own compilation: only the slow test below uses it)."""
    res = simulate_batch(
        [s.plant for s in setups],  # type: ignore[misc]
        [s.controller for s in setups],  # type: ignore[misc]
        duration=duration,
        q0=np.stack([s.q0 for s in setups]),
        sensors=kw.pop("sensors", setups[0].sensors),
        actuators=[s.actuator for s in setups],
        seeds=[s.seed for s in setups],
        record=True,
        threads=kw.pop("threads", 1),
        **kw,
    )
    assert res.results is not None
    return list(res.results)


def test_monte_carlo_draws_end_as_simulate_ends_them() -> None:
    """70 draws of the DLQR in one batch (50 of the Monte Carlo's, 20 gentler): each
    sample's outcome and trajectory are simulate's; falls do not stop the others."""
    setups = [build_sample("dlqr", DEFAULT, i) for i in range(DEFAULT.samples)]
    setups += [build_sample("dlqr", GENTLE, i) for i in range(GENTLE.samples)]
    got = _batch(setups, GENTLE.duration)
    worst = 0.0
    for s, g in zip(setups, got, strict=True):
        worst = max(worst, _same(s.simulate(GENTLE.duration), g))
    assert worst < 1e-9
    balanced = [g.outcome.balanced for g in got]
    assert sum(balanced[: DEFAULT.samples]) <= 2  # the thesis's DLQR fails these draws
    assert 5 <= sum(balanced[DEFAULT.samples :]) < GENTLE.samples  # both endings in one batch
    # a sample that fell early stopped counting: its trajectory ends at its fall
    first = min(got, key=lambda g: g.trajectory.t.size)
    assert first.trajectory.t[-1] == first.outcome.fell_at < 0.5


@pytest.mark.slow  # compiles the threaded kernel (about 10 s of CPU, once: Numba caches it)
def test_threads_give_the_same_outcomes() -> None:
    """The samples on 2 threads (prange, handed out 4 at a time) end as on one thread."""
    setups = [build_sample("dlqr", DEFAULT, i) for i in range(10)]
    setups += [build_sample("dlqr", GENTLE, i) for i in range(10)]
    one = _batch(setups, 1.0)
    two = _batch(setups, 1.0, threads=2)
    for a, b in zip(one, two, strict=True):
        assert b.outcome == a.outcome
        assert_allclose(b.trajectory.q, a.trajectory.q, rtol=0, atol=0)


def test_noise_streams_are_the_per_sample_generators() -> None:
    """With white noise on every sensor, each sample draws simulate's noise (its seed)."""
    noisy = SensorConfig(
        encoder=True, gyro=True, angle_noise=2e-3, rate_noise=0.02, gyro_noise=0.05
    )
    setups = [build_sample("dlqr", GENTLE, i) for i in range(6)]
    got = _batch(setups, 1.0, sensors=noisy)
    quiet = _batch(setups, 1.0)
    worst = 0.0
    for s, g, q in zip(setups, got, quiet, strict=True):
        ref = simulate(
            s.plant, s.controller, duration=1.0, q0=s.q0, sensors=noisy,
            actuator=s.actuator, seed=s.seed,
        )  # fmt: skip
        worst = max(worst, _same(ref, g))
        n = min(q.trajectory.t.size, g.trajectory.t.size)
        assert np.abs(q.trajectory.u_cmd[:n] - g.trajectory.u_cmd[:n]).max() > 1e-3  # noise acts
    assert worst < 1e-9


def _scenario(name: str, duration: float, h: float = 1e-3) -> dict[str, Any]:
    """The loop of ``run_scenario(name)`` (scenarios.py), as simulate's arguments."""
    sc = get_scenario(name)
    robot = load_chain_robot("gymnast")
    if sc.friction and sc.bar_friction is not None:
        hands = dataclasses.replace(robot.joints[0], friction=float(sc.bar_friction))
        robot = dataclasses.replace(robot, joints=(hands, *robot.joints[1:]))
    plant = make_plant("planar", robot, com="real", friction=sc.friction, h=h)
    sensors = SensorConfig(encoder=sc.encoder, gyro=sc.gyro)
    actuator = ServoActuator(robot, deadzone=sc.deadzone)
    ctrl = plant_controller(
        sc.controller, robot, plant, ts=sc.ts, sensors=sensors, actuator=actuator,
        compensation=sc.compensation,
    )  # fmt: skip
    x0 = np.asarray(sc.x0)
    q0 = x0[:3].copy()
    q0[0] += math.pi / 2
    return dict(
        plant=plant, controller=ctrl, duration=duration, q0=q0, qd0=x0[3:], sensors=sensors,
        actuator=actuator,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("name", "duration", "balanced"),
    [
        ("dlqr-10ms", 2.0, True),
        ("gyro-quantized", 2.0, True),
        ("deadzone", 6.0, False),  # falls at 3.3 s (the CoG criterion)
        ("lqr-uncompensated", 1.0, False),  # continuous LQR at 1 ms; falls at 0.33 s
        ("bar-friction", 1.0, False),
    ],
)
def test_chapter_six_scenarios_match(name: str, duration: float, balanced: bool) -> None:
    args = _scenario(name, duration)
    ref = simulate(**args)
    got = simulate_compiled(**args)
    assert _same(ref, got) < 1e-9
    assert got.outcome.balanced is balanced


@pytest.mark.parametrize(("name", "balanced"), [("gyro-quantized", True), ("bar-friction", False)])
def test_mujoco_plant_loop_matches(name: str, balanced: bool) -> None:
    """The MuJoCo plant stepped by MuJoCo, the control instants compiled: simulate's run."""
    args = _scenario(name, 1.5)
    p = args["plant"]
    args["plant"] = MujocoPlant(p.robot, com="real", friction=p.friction, h=p.h)
    ref = simulate(**args)
    got = simulate_compiled(**args)
    assert _same(ref, got) < 1e-9
    assert got.outcome.balanced is balanced and got.meta["plant"] == "MujocoPlant"


def test_ideal_actuator_and_lqr_match() -> None:
    """The default actuator (saturation) and an IdealActuator, the continuous LQR."""
    args = _scenario("lqr-compensated", 1.0)
    for act in (None, IdealActuator([0.4, 0.4])):
        args["actuator"] = act
        assert _same(simulate(**args), simulate_compiled(**args)) < 1e-9


def test_what_the_batch_cannot_run_is_refused() -> None:
    robot = load_chain_robot("gymnast")
    ctrl = dlqr_controller(robot)
    q0 = [math.pi / 2, 0.0, 0.0]
    with pytest.raises(InputError, match="all of one kind\\), got MujocoPlant"):
        simulate_batch([PlanarPlant(), MujocoPlant()], ctrl, duration=1.0, q0=q0)

    class Other:
        ts = 0.01

    with pytest.raises(InputError, match=r"StateFeedback.*got Other"):
        simulate_batch([PlanarPlant()], Other(), duration=1.0, q0=q0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"one per sample \(2\), got 3"):
        simulate_batch([PlanarPlant()] * 2, ctrl, duration=1.0, q0=q0, seeds=[1, 2, 3])
    with pytest.raises(InputError, match="multiple of the plant step"):
        simulate_batch([PlanarPlant(h=3e-3)], ctrl, duration=1.0, q0=q0)
    with pytest.raises(InputError, match="duration must be a positive"):
        simulate_batch([PlanarPlant()], ctrl, duration=-1.0, q0=q0)


def test_montecarlo_batched_hook_gives_the_same_draws() -> None:
    """``run_montecarlo(batched=True)``: the DLQR's draws through the batch, every
    SampleResult as the per-sample run gives it."""
    cfg = dataclasses.replace(GENTLE, samples=12)
    a = run_montecarlo(("dlqr",), cfg, chunk_size=5)
    b = run_montecarlo(("dlqr",), cfg, chunk_size=5, batched=True)
    assert b.meta == {"batched": ["dlqr"]} and a.meta == {}
    ra, rb = a.results["dlqr"], b.results["dlqr"]
    assert [r.index for r in rb] == list(range(cfg.samples))
    for x, y in zip(ra, rb, strict=True):
        assert dataclasses.replace(y, peak_torque=x.peak_torque) == x
        assert_allclose(y.peak_torque, x.peak_torque, rtol=1e-12, atol=1e-12)
    assert 0 < a.summary["dlqr"].successes < cfg.samples


def test_basin_sweep_batched_is_each_point_run_alone() -> None:
    """``basin_sweeps`` runs a batchable controller's leans as one batch per worker
    (``run_batched`` with the sweep's own draws): each point's outcome is ``run_sample``'s."""
    from bioloid.studies.basin import basin_sweeps
    from bioloid.studies.draws import nominal_draw
    from bioloid.studies.montecarlo import run_sample

    leans = [-0.6, -0.1, 0.0, 0.15, 0.6]
    got = basin_sweeps(("robust",), leans, duration=1.0, deadzone=0.02, workers=1)["robust"]
    cfg = MonteCarloConfig(samples=1, duration=1.0, spread=0.0)
    robot = load_chain_robot("gymnast")
    want = [
        run_sample("robust", cfg, k, None, robot, nominal_draw(robot, k, v, 0.02)).success
        for k, v in enumerate(leans)
    ]
    assert got.success.tolist() == want
    assert True in want and False in want
