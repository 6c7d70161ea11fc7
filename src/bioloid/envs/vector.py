"""Many gymnasts in one call: Gymnasium's ``VectorEnv`` over the planar plant, batched.

:class:`GymnastVectorEnv` holds ``num_envs`` gymnast environments for their servos, sensors,
rules and draws, and steps their plants together through one *kernel*: a function
``kernel(x, u, plants, dt) -> x_next`` from the batch state (``num_envs × 2n``), the
delivered torques (``num_envs × l``) and the sub-environments' plants (for their
parameters) to the state ``dt`` later. Three come with it:

* :func:`numpy_rk4`: the equations of
  :class:`~bioloid.simulation.plants.PlanarPlant` (its coefficients), RK4 at the plant's
  step, every gymnast at once in NumPy. It agrees with the plant to round-off (under
  1e-12 per control period from the same state, tests/envs/test_vector.py), not to the
  bit: the order of the sums differs.
* :func:`sequential` (the default on MuJoCo): each plant's own ``step``; bit for bit the
  single environments.
* :func:`compiled_rk4` (the default on the planar plant): the compiled batched RK4 of
  :mod:`bioloid.dynamics.compiled` (the engine of ``simulate_batch``), each gymnast with its
  own coefficients; it does the plant's floating-point operations in the plant's order, so
  it is bit for bit the single environments (tests/envs/test_vector.py).

Any other function of that signature is one more kernel (``kernel=``). Autoreset follows
Gymnasium's default ``NEXT_STEP`` mode: the step after an episode ends resets that gymnast
(its action ignored, reward 0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from numpy.typing import NDArray

from bioloid.dynamics.compiled import ChainCoefficients, rk4_steps_serial
from bioloid.envs.gymnast import GymnastEnv, HandstandEnv, SwingupEnv
from bioloid.errors import InputError
from bioloid.simulation.plants import PlanarPlant, Plant, plant_substeps
from bioloid.units import FloatArray

#: ``kernel(x, u, plants, dt) -> x_next``: the batch plant step.
Kernel = Callable[[FloatArray, FloatArray, Sequence[Plant], float], FloatArray]


def sequential(x: FloatArray, u: FloatArray, plants: Sequence[Plant], dt: float) -> FloatArray:
    """Step each plant with its own ``step`` (the plants hold the state ``x``)."""
    out = np.empty_like(x)
    for i, p in enumerate(plants):
        p.step(u[i], dt)
        out[i] = np.r_[p.q, p.qd]
    return out


class _Stack:
    """What every batched kernel takes from the plants, stacked (one row per gymnast)."""

    def __init__(self, plants: Sequence[PlanarPlant]) -> None:
        self.T = np.array([p._T for p in plants])
        self.limit = np.array([p.torque_limit for p in plants])
        hs = {p.h for p in plants}
        if len(hs) != 1:
            raise InputError(f"the plants must share one step h, got {sorted(hs)}")
        self.h = hs.pop()
        self.plants = tuple(plants)  # held, so that no other plant can take their ids

    def same(self, plants: Sequence[Plant]) -> bool:
        """Whether these are the plants the coefficients were stacked from."""
        return len(plants) == len(self.plants) and all(
            a is b for a, b in zip(plants, self.plants, strict=True)
        )


_S = TypeVar("_S", bound=_Stack)


def _stacked(cache: list[_S], make: type[_S], plants: Sequence[Plant], kernel: str) -> _S:
    """The stacking of ``plants`` from ``cache`` (the last few, newest first), or a new one."""
    c = next((c for c in cache if c.same(plants)), None)
    if c is None:
        if not all(isinstance(p, PlanarPlant) for p in plants):
            raise InputError(f"the {kernel} kernel steps planar plants only (plant='planar')")
        c = make(plants)  # type: ignore[arg-type]
        cache.insert(0, c)
        del cache[4:]
    return c


class _Coefficients(_Stack):
    """The plants' equations, stacked (one row per gymnast)."""

    def __init__(self, plants: Sequence[PlanarPlant]) -> None:
        super().__init__(plants)
        cols = list(zip(*(p._coef for p in plants), strict=True))
        self.P, self.Q, self.inertia, self.hh, self.vv, self.damping, self.s_inv_t = (
            np.array(c, dtype=float) for c in cols
        )


def _deriv(x: FloatArray, tau: FloatArray, c: _Coefficients) -> FloatArray:
    """ẋ of every gymnast: PlanarPlant._f, batched (θ = S·q absolute angles)."""
    n = tau.shape[1]
    qd = x[:, n:]
    th = np.cumsum(x[:, :n], axis=1)
    w = np.cumsum(qd, axis=1)
    cs, sn = np.cos(th), np.sin(th)
    drive = tau - c.damping * qd
    cd = cs[:, :, None] * cs[:, None, :] + sn[:, :, None] * sn[:, None, :]
    sd = sn[:, :, None] * cs[:, None, :] - cs[:, :, None] * sn[:, None, :]
    m = c.P * cd - c.Q * sd
    m[:, np.arange(n), np.arange(n)] += c.inertia
    rhs = np.einsum("bij,bj->bi", c.s_inv_t, drive) - (c.hh * cs - c.vv * sn)
    rhs -= np.einsum("bij,bj->bi", c.P * sd + c.Q * cd, w * w)
    thdd = np.linalg.solve(m, rhs[..., None])[..., 0]
    qdd = np.concatenate([thdd[:, :1], np.diff(thdd, axis=1)], axis=1)
    return np.concatenate([qd, qdd], axis=1)


_CACHE: list[_Coefficients] = []  # the last few stackings, newest first


def numpy_rk4(x: FloatArray, u: FloatArray, plants: Sequence[Plant], dt: float) -> FloatArray:
    """RK4 of every planar plant's equations at once (see the module)."""
    c = _stacked(_CACHE, _Coefficients, plants, "numpy_rk4")
    h, k = c.h, plant_substeps(dt, c.h)
    ua = np.clip(u, -c.limit, c.limit)
    tau = np.einsum("bij,bj->bi", c.T, ua)
    h2, h6 = 0.5 * h, h / 6.0
    for _ in range(k):
        k1 = _deriv(x, tau, c)
        k2 = _deriv(x + h2 * k1, tau, c)
        k3 = _deriv(x + h2 * k2, tau, c)
        k4 = _deriv(x + h * k3, tau, c)
        x = x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


class _Compiled(_Stack):
    """The plants' chains stacked for the compiled kernel (one row per gymnast)."""

    def __init__(self, plants: Sequence[PlanarPlant]) -> None:
        super().__init__(plants)
        self.coef = ChainCoefficients.from_chains([p.chain for p in plants])


_COMPILED: list[_Compiled] = []  # the last few stackings, newest first


def compiled_rk4(x: FloatArray, u: FloatArray, plants: Sequence[Plant], dt: float) -> FloatArray:
    """RK4 of every planar plant at once, compiled (:mod:`bioloid.dynamics.compiled`).

    The torques are clamped and mapped to the joints as ``PlanarPlant.step`` does, then the
    batch is integrated by ``rk4_steps_serial`` with each plant's own coefficients: the
    plant's operations in its order, so bit for bit each plant's own ``step``. It runs on
    the calling thread: one control period of 64 gymnasts is about a millisecond, less than
    what starting Numba's threads cost on a shared machine (docs/envs.md).
    """
    c = _stacked(_COMPILED, _Compiled, plants, "compiled")
    h, k = c.h, plant_substeps(dt, c.h)
    ua = np.clip(u, -c.limit, c.limit)
    tau = np.ascontiguousarray(np.matmul(c.T, ua[:, :, None])[:, :, 0])
    xs = np.array(x, dtype=np.float64, order="C")
    co = c.coef
    active = np.ones(xs.shape[0], dtype=bool)
    rk4_steps_serial(
        xs, tau, h, k, active, co.P, co.Q, co.inertia, co.h, co.v, co.friction, co.s_inv_t
    )
    return xs


_KERNELS: dict[str, Kernel] = {
    "numpy": numpy_rk4,
    "compiled": compiled_rk4,
    "sequential": sequential,
}


class GymnastVectorEnv(VectorEnv[FloatArray, FloatArray, NDArray[Any]]):
    """``num_envs`` gymnasts stepped together (Gymnasium's ``VectorEnv`` API).

    Parameters
    ----------
    num_envs
        Number of gymnasts.
    env_class
        :class:`~bioloid.envs.gymnast.HandstandEnv` or
        :class:`~bioloid.envs.gymnast.SwingupEnv`.
    kernel
        The batch plant step: ``"compiled"`` (default on the planar plant), ``"numpy"``
        (planar), ``"sequential"`` (default on MuJoCo), or a function
        ``kernel(x, u, plants, dt) -> x_next``.
    **options
        Options of the environment (``randomize``, ``deadzone``, …), the same for each;
        each gymnast draws its own body and start from its own seeded generator.
    """

    metadata: ClassVar[dict[str, Any]] = {  # type: ignore[misc]
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 8,
        env_class: type[GymnastEnv] = HandstandEnv,
        *,
        kernel: str | Kernel | None = None,
        **options: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise InputError(f"num_envs must be a positive integer, got {num_envs!r}")
        if options.get("render_mode") is not None:
            raise InputError("the vector environment does not render; render one environment")
        self.envs = [env_class(**options) for _ in range(num_envs)]
        first = self.envs[0]
        if kernel is None:
            kernel = "compiled" if first.options.plant == "planar" else "sequential"
        if isinstance(kernel, str):
            if kernel not in _KERNELS:
                raise InputError(
                    f"kernel must be one of {sorted(_KERNELS)} or a function, got {kernel!r}"
                )
            if kernel in ("numpy", "compiled") and first.options.plant != "planar":
                raise InputError(
                    f"kernel {kernel!r} steps the planar plant; use plant='planar' "
                    "or kernel='sequential'"
                )
            kernel = _KERNELS[kernel]
        self.kernel: Kernel = kernel
        self.num_envs = num_envs
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = gym.vector.utils.batch_space(first.observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(first.action_space, num_envs)
        self._dt = first._dt
        n = first.nominal.n
        self._x = np.zeros((num_envs, 2 * n))
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _reset_one(self, i: int, seed: int | None, options: dict[str, Any] | None) -> FloatArray:
        env = self.envs[i]
        obs, _ = env.reset(seed=seed, options=options)
        self._x[i] = np.r_[env._q, env._qd]
        return obs

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Reset every gymnast; ``seed`` an int (gymnast i gets ``seed + i``) or a list."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InputError(f"seed must be an int or {self.num_envs} seeds, got {seed!r}")
        super().reset(seed=seed if isinstance(seed, int) else None)
        obs = np.stack([self._reset_one(i, s, options) for i, s in enumerate(seeds)])
        self._autoreset[:] = False
        return obs, {}

    def step(
        self, actions: Any
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """One control period for every gymnast (those that ended last step are reset)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise InputError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        live = np.flatnonzero(~self._autoreset)
        u = self._actuate(live.tolist(), a)
        obs = np.empty((self.num_envs, self._x.shape[1] + 1))  # q, q̇, gyro
        rew = np.zeros(self.num_envs)
        term = np.zeros(self.num_envs, dtype=bool)
        trunc = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        if live.size:
            plants = [self.envs[i].plant for i in live]
            x_next = self.kernel(self._x[live], u[live], plants, self._dt)  # type: ignore[arg-type]
            self._x[live] = x_next
        n = self._x.shape[1] // 2
        cogs = self._cogs(live.tolist(), n)
        for i in range(self.num_envs):
            env = self.envs[i]
            if self._autoreset[i]:
                obs[i] = self._reset_one(i, None, None)
                continue
            env.set_state(self._x[i, :n], self._x[i, n:], cogs.get(i))
            obs[i], rew[i], term[i], trunc[i], info = env.transition()
            if term[i] or trunc[i]:
                infos = self._add_info(infos, info, i)
        self._autoreset = term | trunc
        return obs, rew, term, trunc, infos

    def _actuate(self, live: list[int], a: FloatArray) -> FloatArray:
        """Every live gymnast's servos: one call per joint for the gymnasts whose servos are
        alike (the same dead zone and saturation), elementwise the same as one by one."""
        cmd = np.zeros_like(a)
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i in live:
            env = self.envs[i]
            cmd[i] = env.command(a[i])
            key = tuple((j.deadzone, j.max_torque, j.servos, j.slope) for j in env.actuator.joints)
            groups.setdefault(key, []).append(i)
        u = np.zeros_like(a)
        for idx in groups.values():
            joints = self.envs[idx[0]].actuator.joints
            for j, servo in enumerate(joints):
                u[idx, j] = servo(cmd[idx, j])
        for i in live:
            self.envs[i].deliver(cmd[i], u[i])
        return u

    def _cogs(self, live: list[int], n: int) -> dict[int, FloatArray]:
        """The CoG of every live gymnast with a finite state, one ``PlanarChain.com`` call
        for the gymnasts of the same body (each row as the gymnast's own call gives it)."""
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i in live:
            if np.all(np.isfinite(self._x[i, :n])):
                groups.setdefault(self.envs[i]._key or (), []).append(i)
        out: dict[int, FloatArray] = {}
        for idx in groups.values():
            cog = self.envs[idx[0]]._cog.com(self._x[idx, :n])
            out.update(zip(idx, cog, strict=True))
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """Close the gymnasts."""
        for env in self.envs:
            env.close()


class HandstandVectorEnv(GymnastVectorEnv):
    """``bioloid/Handstand-v0`` batched (``make_vec``'s ``vector_entry_point``)."""

    def __init__(self, num_envs: int = 8, **options: Any) -> None:
        super().__init__(num_envs, HandstandEnv, **options)


class SwingupVectorEnv(GymnastVectorEnv):
    """``bioloid/Swingup-v0`` batched."""

    def __init__(self, num_envs: int = 8, **options: Any) -> None:
        super().__init__(num_envs, SwingupEnv, **options)
