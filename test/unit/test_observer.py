"""The EHGO (eqs. 16-18): exact discretisation, stability, and convergence."""

import numpy as np
import pytest

from ehgo_control.control.gains import JointGains, observer_poles
from ehgo_control.control.observer import Ehgo, discretise

PAPER_J1 = JointGains(1.0, 2.0, 0.075, 40.0, 20.0, 30.0, 0.38, 15.0)
TUNED = JointGains(30.0, 30.0, 1 / 150, 3.0, 3.0, 1.0, 0.38, 15.0)


@pytest.mark.parametrize("gains", [PAPER_J1, TUNED])
@pytest.mark.parametrize("h", [0.002, 0.004, 0.0005])
def test_discrete_eigenvalues_are_exp_of_continuous_poles(gains, h):
    """Compared as characteristic polynomials: the tuned gains place a triple pole ((s + 1)^3 / eps),
    whose eigenvalues a round-off of 1e-16 moves by 1e-5 (its cube root), differently on each CPU,
    while the polynomial's coefficients move by the round-off itself."""
    d = discretise(gains, h)
    want = np.exp(h * np.array(observer_poles(gains)))
    assert np.allclose(np.poly(d.ad), np.real(np.poly(want)), atol=1e-9)
    assert np.allclose(np.sort(np.abs(np.linalg.eigvals(d.ad))), np.sort(np.abs(want)), atol=1e-4)


def test_paper_joint1_poles_match_the_facts():
    poles = sorted(observer_poles(PAPER_J1), key=lambda p: p.real)
    assert poles[0].real == pytest.approx(-527, abs=1)
    assert abs(poles[1].imag) == pytest.approx(11.2, abs=0.1)


@pytest.mark.parametrize("eps", [1e-3, 2e-3, 0.01, 0.5])
@pytest.mark.parametrize("h", [0.002, 0.05])
def test_stable_for_any_epsilon_and_sample_period(eps, h):
    g = TUNED.with_values(epsilon=eps)
    assert np.max(np.abs(np.linalg.eigvals(discretise(g, h).ad))) < 1.0


def test_forward_euler_would_diverge_where_exact_does_not():
    # gamma1/eps = 533 rad/s at 2 ms (the paper's joint 1): Euler's factor 1 - h*533 is at -0.07,
    # but the fast pole is at -527 and the slow pair is lightly damped; push eps a little lower.
    g = PAPER_J1.with_values(epsilon=0.03)
    h = 0.002
    f = np.array([[-g.gamma1 / g.epsilon, 1, 0], [-g.gamma2 / g.epsilon**2, 0, 1], [-g.gamma3 / g.epsilon**3, 0, 0]])
    euler = np.eye(3) + h * f
    assert np.max(np.abs(np.linalg.eigvals(euler))) > 1.0
    assert np.max(np.abs(np.linalg.eigvals(discretise(g, h).ad))) < 1.0


def simulate_double_integrator(gains, sigma_fn, t_end=1.0, h=0.002, hold="zoh"):
    """Plant qdd = u/mu + sigma(t), exactly sampled; u a known signal; returns time and errors."""
    obs = Ehgo(gains, hold)
    n = round(t_end / h)
    q, qd = 0.2, 0.0
    obs.reset(q)
    errs = []
    fine = 50
    for k in range(n):
        t = k * h
        u = 0.5 * np.sin(3 * t)
        y0 = q
        for j in range(fine):  # integrate the plant finely over the held sample
            tt = t + j * h / fine
            acc = u / gains.mu + sigma_fn(tt)
            q += qd * h / fine + 0.5 * acc * (h / fine) ** 2
            qd += acc * h / fine
        obs.propagate(round(h * 1e9), u, y0, q)
        errs.append((q - obs.x[0], qd - obs.x[1], sigma_fn(t + h) - obs.x[2]))
    return np.arange(1, n + 1) * h, np.array(errs)


def test_estimates_converge_within_the_singular_perturbation_bound():
    # Eq. (21) at quasi-steady state: Lambda phi = -eps [0 0 1]' sigma_dot gives
    # sigma - sigma_hat = eps g2/g3 sigma_dot, eta2 error = eps^2 g1/g3 sigma_dot,
    # eta1 error = eps^3 / g3 sigma_dot. sigma(t) = 2 + 3 sin(2 t) is slow against 1/eps.
    amp, omega = 3.0, 2.0
    t, err = simulate_double_integrator(TUNED, lambda t: 2.0 + amp * np.sin(omega * t), t_end=2.0, hold="foh")
    late = t > 0.5
    eps, (g1, g2, g3) = TUNED.epsilon, TUNED.gamma
    sdot = amp * omega
    assert np.max(np.abs(err[late, 2])) < 1.2 * eps * g2 / g3 * sdot
    assert np.max(np.abs(err[late, 1])) < 1.2 * eps**2 * g1 / g3 * sdot
    # plus the error of interpolating y linearly, h^2/8 max|qdd| ~ 3e-6 rad here
    assert np.max(np.abs(err[late, 0])) < 1.2 * eps**3 / g3 * sdot + 5e-6
    assert np.max(np.abs(err[late, 2])) < 0.1 * np.max(np.abs(err[:5, 2]))


def test_error_shrinks_linearly_with_epsilon_with_foh():
    sigma = lambda t: 3.0 * np.sin(2.0 * t)
    worst = []
    for eps in (0.04, 0.02, 0.01):
        t, err = simulate_double_integrator(TUNED.with_values(epsilon=eps), sigma, t_end=2.0, hold="foh")
        worst.append(np.max(np.abs(err[t > 1.0, 2])))
    assert worst[0] > worst[1] > worst[2]
    assert 3.0 < worst[0] / worst[2] < 5.0


def test_zoh_measurement_hold_biases_a_fast_observer():
    # Holding y over the sample acts like a half-sample delay; the faster the observer,
    # the larger the sigma error it turns this into. This is why observer_hold defaults to foh.
    sigma = lambda t: 3.0 * np.sin(2.0 * t)
    err = {}
    for hold in ("zoh", "foh"):
        t, e = simulate_double_integrator(TUNED, sigma, t_end=2.0, hold=hold)
        err[hold] = np.max(np.abs(e[t > 1.0, 2]))
    assert err["zoh"] > 10 * err["foh"]


# -- the cascade ESO (Łakomy & Madonski 2021) ---------------------------------------------------------------


def _cascade_continuous(g: JointGains, ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two levels written out in their own coordinates, from the equations (not from the module)."""
    def gains(eps: float) -> np.ndarray:
        return np.array([g.gamma1 / eps, g.gamma2 / eps**2, g.gamma3 / eps**3])

    l1, l2 = gains(g.epsilon), gains(g.epsilon / ratio)
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    c = np.array([1.0, 0.0, 0.0])
    f = np.zeros((6, 6))
    f[:3, :3] = a - np.outer(l1, c)  # level 1: y - eta1 drives it
    f[3:, 3:] = a - np.outer(l2, c)  # level 2: level 1's eta1 - its own eta1
    f[3:, 0] = l2
    f[4, 2] = 1.0  # level 1's sigma_hat is level 2's known input, as u / mu is
    bu = np.array([0.0, 1.0 / g.mu, 0.0, 0.0, 1.0 / g.mu, 0.0])
    by = np.concatenate([l1, np.zeros(3)])
    return f, bu, by


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_the_cascade_is_discretised_exactly(hold):
    """Against scipy's zero-order hold of the system written out here; with foh, y's ramp over the gap
    against fine substeps."""
    from scipy.signal import cont2discrete

    from ehgo_control.control.observer import cascade_discretise

    f, bu, by = _cascade_continuous(TUNED, 2.5)
    h = 0.002
    d = cascade_discretise(TUNED, 2.5, h, hold)
    ad, bd, *_ = cont2discrete((f, np.column_stack([bu, by]), np.eye(6), np.zeros((6, 2))), h, method="zoh")
    assert np.allclose(d.ad, ad, rtol=1e-9, atol=1e-9)
    assert np.allclose(d.gu, bd[:, 0], rtol=1e-9, atol=1e-12)
    assert np.allclose(d.gy, bd[:, 1], rtol=1e-9, atol=1e-9)  # y0 held over the gap, in both holds
    if hold == "zoh":
        assert not d.g1.any()
    else:
        assert np.allclose(d.g1, _ramp_response(f, by, h), rtol=1e-6, atol=1e-9)


def _ramp_response(f: np.ndarray, by: np.ndarray, h: float, steps: int = 20000) -> np.ndarray:
    """x(h) of x' = F x + by y(t), y = t / h, x(0) = 0: fine steps of the exact zoh over each substep."""
    from scipy.linalg import expm

    dt = h / steps
    a = expm(f * dt)
    b = np.linalg.solve(f, (a - np.eye(len(f))) @ by)
    x = np.zeros(len(f))
    for k in range(steps):
        x = a @ x + b * ((k + 0.5) / steps)
    return x


def test_at_one_top_bandwidth_the_cascade_tracks_sigma_better_with_no_more_noise():
    """Level 1 at half the EHGO's bandwidth, level 2 at the EHGO's: the cascade's sigma_hat follows a moving
    sigma far closer, and is no noisier under 2 counts of white encoder noise (the claim of Łakomy &
    Madonski's paper, on the joint model of eqs. 16-18)."""
    from ehgo_control.control.observer import CascadeEso

    rng = np.random.default_rng(0)
    n, h = 12000, 2_000_000
    t = np.arange(n) * h * 1e-9
    y = 0.3 * np.sin(np.pi * t)
    sigma = -0.3 * np.pi**2 * np.sin(np.pi * t) - 1.0 / TUNED.mu  # qdd - u / mu, with u = 1
    noise = rng.normal(0.0, 2 * 2 * np.pi / 4096, n)

    def run(obs: object, meas: np.ndarray) -> np.ndarray:
        obs.reset(meas[0])  # type: ignore[attr-defined]
        return np.array([obs.propagate(h, 1.0, meas[k - 1], meas[k]) for k in range(1, n)])  # type: ignore[attr-defined]

    scores = {}
    for name, make in (("ehgo", lambda: Ehgo(TUNED, "foh")),
                       ("cascade", lambda: CascadeEso(TUNED.with_values(epsilon=2 * TUNED.epsilon), 2.0, "foh"))):
        clean, noisy = run(make(), y), run(make(), y + noise)
        settled = slice(4000, None)
        scores[name] = (np.sqrt(np.mean((clean[settled, 2] - sigma[1:][settled]) ** 2)),
                        np.std(noisy[settled, 2] - clean[settled, 2]))
    assert scores["cascade"][0] < 0.25 * scores["ehgo"][0]
    assert scores["cascade"][1] < 1.05 * scores["ehgo"][1]


def test_the_cascade_ratio_is_refused_where_it_is_not_positive():
    from ehgo_control.control.controllers import make_controller
    from ehgo_control.control.gain_files import controller_values

    values = controller_values("tuned")
    assert make_controller("cascade", {**values, "cascade_ratio": 3.0}) is not None
    with pytest.raises(ValueError, match="cascade_ratio"):
        make_controller("cascade", {**values, "cascade_ratio": 0.0})


@pytest.mark.parametrize("mode", ["ehgo", "cascade"])
def test_warm_solves_the_skipped_periods_ahead_so_a_running_loop_solves_none(mode, monkeypatch):
    """A wall-clock loop that skips periods must not stop to solve (and, the first time, to import scipy.linalg:
    0.3 s or more): warm() solves gaps of 1-10 periods before the loop, to the same numbers."""
    from ehgo_control.control import observer as obs_mod
    from ehgo_control.control.controller import WARM_PERIOD_NS

    g = JointGains(1.0, 2.0, 0.075, 40.0, 20.0, 30.0, 1.0, 15.0)
    warm = obs_mod.CascadeEso(g) if mode == "cascade" else Ehgo(g, "foh")
    cold = obs_mod.CascadeEso(g) if mode == "cascade" else Ehgo(g, "foh")
    assert warm.warm(WARM_PERIOD_NS) == obs_mod.WARM_GAPS and warm.warm(WARM_PERIOD_NS) == 0
    outs = [cold.propagate(k * WARM_PERIOD_NS, 0.3, 0.0, 0.01) for k in range(1, 11)]

    def refuse(*_a: object, **_k: object) -> None:
        raise AssertionError("solved in the loop")

    monkeypatch.setattr(obs_mod, "exact_discretisation", refuse)
    assert [warm.propagate(k * WARM_PERIOD_NS, 0.3, 0.0, 0.01) for k in range(1, 11)] == outs
