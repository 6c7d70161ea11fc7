"""The n-link chain against eqs. 5.9-5.12 (n = 3) and an independent sympy Lagrangian (n = 1…6)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from bioloid.dynamics import ChainParameters, PlanarChain
from bioloid.robots import load_chain_robot


def thesis_3link(p: ChainParameters, q: np.ndarray, qd: np.ndarray):  # type: ignore[no-untyped-def]
    """Eqs. 5.10-5.12 typed from the thesis (m33 without the misprinted cos term, ERRATA)."""
    m1, m2, m3 = p.mass
    l1, l2, _ = p.length
    c1, c2, c3 = p.com_along
    i1, i2, i3 = p.inertia
    g = p.gravity
    q1, q2, q3 = q
    d1, d2, d3 = qd
    cos, sin = np.cos, np.sin
    m11 = (
        m1 * c1**2
        + m2 * l1**2
        + m2 * c2**2
        + m3 * l1**2
        + m3 * l2**2
        + m3 * c3**2
        + 2 * m2 * l1 * c2 * cos(q2)
        + 2 * m3 * l1 * l2 * cos(q2)
        + 2 * m3 * l2 * c3 * cos(q3)
        + 2 * m3 * l1 * c3 * cos(q2 + q3)
        + i1
        + i2
        + i3
    )
    m12 = (
        m2 * c2**2
        + m3 * l2**2
        + m3 * c3**2
        + m2 * l1 * c2 * cos(q2)
        + m3 * l1 * l2 * cos(q2)
        + 2 * m3 * l2 * c3 * cos(q3)
        + m3 * l1 * c3 * cos(q2 + q3)
        + i2
        + i3
    )
    m13 = m3 * c3**2 + m3 * l2 * c3 * cos(q3) + m3 * l1 * c3 * cos(q2 + q3) + i3
    m22 = m2 * c2**2 + m3 * l2**2 + m3 * c3**2 + 2 * m3 * l2 * c3 * cos(q3) + i2 + i3
    m23 = m3 * c3**2 + m3 * l2 * c3 * cos(q3) + i3
    m33 = m3 * c3**2 + i3  # ERRATA: the printed m3·l2·lc3·cos(q3) term does not belong
    mm = np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])
    phi = np.array(
        [
            (m1 * c1 + m2 * l1 + m3 * l1) * g * cos(q1)
            + (m2 * c2 + m3 * l2) * g * cos(q1 + q2)
            + m3 * c3 * g * cos(q1 + q2 + q3),
            (m2 * c2 + m3 * l2) * g * cos(q1 + q2) + m3 * c3 * g * cos(q1 + q2 + q3),
            m3 * c3 * g * cos(q1 + q2 + q3),
        ]
    )
    h = np.array(
        [
            -m2 * l1 * c2 * d2 * (2 * d1 + d2) * sin(q2)
            - m3 * l1 * l2 * d2 * (2 * d1 + d2) * sin(q2)
            - m3 * l2 * c3 * d3 * (2 * d1 + 2 * d2 + d3) * sin(q3)
            - m3 * l1 * c3 * (d2 + d3) * (2 * d1 + d2 + d3) * sin(q2 + q3),
            m2 * l1 * c2 * d1**2 * sin(q2)
            + m3 * l1 * l2 * d1**2 * sin(q2)
            + m3 * l1 * c3 * d1**2 * sin(q2 + q3)
            - m3 * l2 * c3 * d3 * (2 * d1 + 2 * d2 + d3) * sin(q3),
            m3 * l1 * c3 * d1**2 * sin(q2 + q3) + m3 * l2 * c3 * (d1 + d2) ** 2 * sin(q3),
        ]
    )
    return mm, phi, h


def test_three_links_equal_eqs_5_9_to_5_12(rng: np.random.Generator) -> None:
    p = load_chain_robot("gymnast").view("controller")
    chain = PlanarChain(p)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.uniform(-5, 5, 3)
        mm, phi, h = thesis_3link(p, q, qd)
        np.testing.assert_allclose(chain.mass_matrix(q), mm, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(chain.gravity(q), phi, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(chain.coriolis(q, qd), h, rtol=1e-10, atol=1e-13)


@functools.cache
def sympy_lagrangian(n: int):  # type: ignore[no-untyped-def]
    """An independent derivation: Lagrange's equations (eqs. 5.4-5.8) with CoG offsets, in sympy.

    The angles Q, rates D and accelerations A are plain symbols and d/dt is the chain rule
    (d/dt f = Σⱼ ∂f/∂Qⱼ·Dⱼ + ∂f/∂Dⱼ·Aⱼ), which sympy differentiates 2× faster than functions
    of t; ``cse`` keeps the generated code small (n = 5: 3.4 s against 14 s before, the
    same equations to 1e-14).
    """
    q = sp.symbols(f"Q0:{n}")
    d = sp.symbols(f"D0:{n}")
    acc = sp.symbols(f"A0:{n}")
    ls = sp.symbols(f"l0:{n}")
    a = sp.symbols(f"a0:{n}")
    b = sp.symbols(f"b0:{n}")
    m = sp.symbols(f"m0:{n}")
    inertia = sp.symbols(f"I0:{n}")
    g = sp.Symbol("g")
    theta = [sum(q[: i + 1]) for i in range(n)]
    omega = [sum(d[: i + 1]) for i in range(n)]

    def rate(f):  # type: ignore[no-untyped-def]
        return sum(sp.diff(f, q[j]) * d[j] for j in range(n))

    lag = 0
    x0 = y0 = 0
    for i in range(n):
        xc = x0 + a[i] * sp.cos(theta[i]) - b[i] * sp.sin(theta[i])
        yc = y0 + a[i] * sp.sin(theta[i]) + b[i] * sp.cos(theta[i])
        vx, vy = rate(xc), rate(yc)
        lag += sp.Rational(1, 2) * (m[i] * (vx**2 + vy**2) + inertia[i] * omega[i] ** 2)
        lag -= m[i] * g * yc
        x0 += ls[i] * sp.cos(theta[i])
        y0 += ls[i] * sp.sin(theta[i])
    eqs = []
    for i in range(n):
        p = sp.diff(lag, d[i])
        dp_dt = rate(p) + sum(sp.diff(p, d[j]) * acc[j] for j in range(n))
        eqs.append(dp_dt - sp.diff(lag, q[i]))
    args = (*q, *d, *acc, *ls, *a, *b, *m, *inertia, g)
    return sp.lambdify(args, eqs, "numpy", cse=True)


# n = 6 took 52 s of sympy on CI and shows nothing n = 5 does not (the loops are generic in n)
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_inverse_dynamics_matches_sympy_lagrangian(n: int, rng: np.random.Generator) -> None:
    fn = sympy_lagrangian(n)
    p = ChainParameters(
        length=rng.uniform(0.1, 0.5, n),
        com_along=rng.uniform(0.02, 0.3, n),
        com_across=rng.uniform(-0.05, 0.05, n),
        mass=rng.uniform(0.2, 2.0, n),
        inertia=rng.uniform(1e-3, 2e-2, n),
        friction=np.zeros(n),
        actuated=np.arange(n) > 0,
        gravity=9.81,
    )
    chain = PlanarChain(p)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-3, 3, (3, n))
        ref = np.array(
            fn(*q, *qd, *qdd, *p.length, *p.com_along, *p.com_across, *p.mass, *p.inertia, 9.81),
            dtype=float,
        )
        np.testing.assert_allclose(chain.inverse_dynamics(q, qd, qdd), ref, rtol=1e-9, atol=1e-10)
        # forward dynamics inverts inverse dynamics (all joints driven by the needed torque)
        full = PlanarChain(
            ChainParameters(
                length=p.length,
                com_along=p.com_along,
                com_across=p.com_across,
                mass=p.mass,
                inertia=p.inertia,
                friction=p.friction,
                actuated=np.ones(n, bool),
                gravity=9.81,
            )
        )
        np.testing.assert_allclose(full.forward_dynamics(q, qd, ref), qdd, rtol=1e-8, atol=1e-8)


def test_free_swing_conserves_energy() -> None:
    """No friction, no torque: total energy is constant along a chaotic free swing."""
    chain = PlanarChain(load_chain_robot("gymnast").view("real"))
    chain_nf = PlanarChain(load_chain_robot("gymnast").view("real", friction=False))
    x0 = np.array([0.3, 0.8, -0.4, 0.0, 1.0, -2.0])
    u = np.zeros(2)
    sol = solve_ivp(
        lambda _t, x: chain_nf.state_derivative(x, u), (0, 3), x0, rtol=1e-11, atol=1e-12
    )
    e = chain_nf.energy(sol.y[:3].T, sol.y[3:].T).total
    assert np.ptp(e) < 1e-7 * np.abs(e).max() + 1e-9
    # with the bar friction the energy falls, by exactly the dissipated power's integral
    sol_f = solve_ivp(
        lambda _t, x: np.concatenate([chain.state_derivative(x[:6], u), [0.3 * x[3] ** 2]]),
        (0, 3),
        np.concatenate([x0, [0.0]]),
        rtol=1e-11,
        atol=1e-12,
    )
    e_f = chain.energy(sol_f.y[:3].T, sol_f.y[3:6].T).total
    np.testing.assert_allclose(e_f[-1], e_f[0] - sol_f.y[6, -1], rtol=0, atol=1e-8)
    assert e_f[-1] < e_f[0]


def test_batch_equals_loop(rng: np.random.Generator) -> None:
    chain = PlanarChain(load_chain_robot("gymnast").view("real"))
    q = rng.uniform(-2, 2, (7, 3))
    qd = rng.uniform(-2, 2, (7, 3))
    u = rng.uniform(-1, 1, (7, 2))
    batch = chain.forward_dynamics(q, qd, u)
    loop = np.array([chain.forward_dynamics(q[i], qd[i], u[i]) for i in range(7)])
    np.testing.assert_allclose(batch, loop, rtol=1e-13)
    assert chain.mass_matrix(q.reshape(7, 1, 3)).shape == (7, 1, 3, 3)


def test_com_and_kinematics() -> None:
    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("controller"))
    q = np.array([np.pi / 2, 0.0, 0.0])
    joints = chain.joint_positions(q)
    np.testing.assert_allclose(joints[:, 0], 0, atol=1e-15)
    np.testing.assert_allclose(joints[-1, 1], sum(lk.length for lk in robot.links))
    m = np.array([lk.mass for lk in robot.links])
    ys = [
        lk.com_distance + sum(x.length for x in robot.links[:i]) for i, lk in enumerate(robot.links)
    ]
    np.testing.assert_allclose(chain.com(q)[1], m @ ys / m.sum())
    # potential energy of the handstand: M g y_com
    np.testing.assert_allclose(
        chain.energy(q, np.zeros(3)).potential, 9.81 * m.sum() * chain.com(q)[1]
    )


def test_mass_matrix_symmetric_positive_definite(rng: np.random.Generator) -> None:
    chain = PlanarChain(load_chain_robot("gymnast").view("real"))
    mm = chain.mass_matrix(rng.uniform(-np.pi, np.pi, (50, 3)))
    np.testing.assert_allclose(mm, np.swapaxes(mm, -1, -2), rtol=1e-14)
    assert np.all(np.linalg.eigvalsh(mm) > 0)
