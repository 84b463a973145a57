"""Linear simulation: exact ZOH/FOH discretization against scipy, control and
closed forms; signal builders; selecting signals by label or number."""

import numpy as np
import pytest
import scipy.signal

import control
from flixpy import FlixpyError, System
from flixpy.analysis.sim import (discretize, input_history, is_angle_label, modes, pulse,
                                 select, simulate, stability, step, time_grid)


def random_system(seed=0, n=5, m=2, p=3):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) - 2.0 * np.eye(n)
    return System("random", A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                  rng.normal(size=(p, m)))


def test_first_order_step_closed_form():
    tau, k = 0.7, 3.0
    s = System("lag", [[-1 / tau]], [[k / tau]], [[1.0]], [[0.0]])
    t = np.linspace(0, 5, 501)
    y = simulate(s, t, step(t, 0.0, 2.0).reshape(-1, 1))
    np.testing.assert_allclose(y[:, 0], 2 * k * (1 - np.exp(-t / tau)), rtol=1e-12, atol=1e-12)


def test_second_order_step_closed_form():
    wn, z = 3.0, 0.2
    s = System("osc", [[0, 1], [-wn ** 2, -2 * z * wn]], [[0], [wn ** 2]], [[1, 0]], [[0]])
    t = np.arange(0, 10, 0.01)
    y = simulate(s, t, np.ones((t.size, 1)))[:, 0]
    wd = wn * np.sqrt(1 - z * z)
    exact = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z * z) * np.sin(wd * t))
    np.testing.assert_allclose(y, exact, atol=1e-11)


def test_double_integrator_ramp_is_exact_with_foh():
    # x'' = u, u = t (linear: FOH reproduces it exactly): x = t^3 / 6
    s = System("dint", [[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    t = np.linspace(0, 4, 41)
    y = simulate(s, t, t.reshape(-1, 1), method="foh")[:, 0]
    np.testing.assert_allclose(y, t ** 3 / 6, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method,interp", [("zoh", False), ("foh", True)])
def test_matches_scipy_lsim(method, interp):
    s = random_system()
    t = np.linspace(0, 6, 601)
    rng = np.random.default_rng(1)
    u = np.cumsum(rng.normal(size=(t.size, 2)), axis=0) * 0.1
    x0 = rng.normal(size=5)
    _, y_ref, _ = scipy.signal.lsim((s.A, s.B, s.C, s.D), u, t, X0=x0, interp=interp)
    y = simulate(s, t, u, x0=x0, method=method)
    np.testing.assert_allclose(y, y_ref, rtol=1e-9, atol=1e-9)


def test_matches_control_forced_response():
    s = random_system(seed=3, n=4, m=1, p=2)
    t = np.linspace(0, 8, 801)
    u = np.sin(1.3 * t) + pulse(t, 2.0, 1.5, 0.5)
    resp = control.forced_response(control.ss(s.A, s.B, s.C, s.D), T=t, U=u)
    y = simulate(s, t, u, method="foh")
    np.testing.assert_allclose(y.T, np.atleast_2d(resp.outputs), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("method", ["zoh", "foh"])
def test_discretize_against_the_modal_closed_form(method):
    # A = V diag(l) V^-1: Phi = V e^(l dt) V^-1, G1 = V (e^(l dt) - 1)/l V^-1 B and the
    # ramp response G2 = V (e^(l dt) - 1 - l dt)/(l^2 dt) V^-1 B, element by element
    s = random_system(seed=5)
    dt = 0.05
    lam, V = np.linalg.eig(s.A)
    Vi = np.linalg.inv(V)
    e = np.exp(lam * dt)
    Phi_ref = (V * e) @ Vi
    G1_ref = (V * ((e - 1) / lam)) @ Vi @ s.B
    G2_ref = (V * ((e - 1 - lam * dt) / (lam ** 2 * dt))) @ Vi @ s.B
    Phi, G1, G2 = discretize(s.A, s.B, dt, method)
    np.testing.assert_allclose(Phi, Phi_ref.real, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(G1, G1_ref.real, rtol=1e-12, atol=1e-13)
    if method == "zoh":
        assert not G2.any()
    else:
        np.testing.assert_allclose(G2, G2_ref.real, rtol=1e-11, atol=1e-13)


def test_zoh_square_pulse_exact():
    # a pulse of 5 s through a lag: exact exponential charge and discharge
    s = System("lag", [[-2.0]], [[2.0]], [[1.0]], [[0.0]])
    t = np.arange(0, 12.0001, 0.1)
    y = simulate(s, t, pulse(t, 1.0, 5.0, 30.0))[:, 0]
    exact = np.where(t < 1, 0, np.where(t < 6, 30 * (1 - np.exp(-2 * (t - 1))),
                                        30 * (1 - np.exp(-10)) * np.exp(-2 * (t - 6))))
    np.testing.assert_allclose(y, exact, atol=1e-10)


def test_unstable_and_static_systems():
    s = System("unst", [[0.5]], [[1.0]], [[1.0]], [[0.0]])
    t = np.linspace(0, 2, 201)
    y = simulate(s, t, np.ones(t.size))[:, 0]
    np.testing.assert_allclose(y, 2 * (np.exp(0.5 * t) - 1), rtol=1e-11)
    g = System("gain", np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[4.0]])
    np.testing.assert_allclose(simulate(g, t, np.ones(t.size))[:, 0], 4.0)


def test_return_states_and_shapes():
    s = random_system()
    t = time_grid(1.0, 0.1)
    assert t.size == 11 and t[-1] == pytest.approx(1.0)
    y, x = simulate(s, t, np.zeros((11, 2)), return_states=True)
    assert y.shape == (11, 3) and x.shape == (11, 5)


def test_bad_requests():
    s = random_system()
    t = np.linspace(0, 1, 11)
    with pytest.raises(FlixpyError, match="expected \\(11, 2\\)"):
        simulate(s, t, np.zeros((11, 3)))
    with pytest.raises(FlixpyError, match="uniformly spaced"):
        simulate(s, np.array([0, 0.1, 0.3]), np.zeros((3, 2)))
    with pytest.raises(FlixpyError, match="zoh"):
        simulate(s, t, np.zeros((11, 2)), method="rk4")
    with pytest.raises(FlixpyError, match="positive"):
        time_grid(10, 0)
    with pytest.raises(FlixpyError, match="duration"):
        pulse(t, 0, -1)


def test_step_and_pulse_builders():
    t = np.arange(0, 10.001, 0.5)
    s = step(t, 2.0, 3.0)
    assert s[t < 2].sum() == 0 and np.all(s[t >= 2] == 3.0)
    p = pulse(t, 1.0, 5.0, 30.0)
    assert np.all(p[(t >= 1) & (t < 6)] == 30) and p[(t < 1) | (t >= 6)].sum() == 0
    assert np.count_nonzero(p) == 10          # 5 s at 0.5 s


def labelled():
    return System("cl", -np.eye(2), np.ones((2, 4)), np.ones((3, 2)), np.zeros((3, 4)),
                  inputs=["Roll Attitude Command (rad)", "Pitch Attitude Command (rad)",
                          "Yaw Attitude Command (rad)", "Wind-Gust Velocity Disturbance (ft/sec)"],
                  outputs=["Roll Attitude (phi) (radians)", "Pitch Attitude (thet) (radians)",
                           "Rate-Gyro # 1, Roll Rate (Body) (rad/sec)"])


def test_select_by_number_label_and_piece():
    s = labelled()
    assert select(s, [1, "3", "pitch attitude (thet) (radians)"]) == [0, 2, 1]
    assert select(s, "Wind-Gust", which="inputs") == [3]
    assert select(s, ["  Roll   Attitude Command (rad) "], which="inputs") == [0]


def test_select_errors_list_close_labels():
    s = labelled()
    with pytest.raises(FlixpyError, match="did you mean 2 'Pitch Attitude \\(thet\\)"):
        select(s, ["Pitch Atitude (thet)"])
    with pytest.raises(FlixpyError, match="matches 3 inputs"):
        select(s, ["Command"], which="inputs")
    with pytest.raises(FlixpyError, match="1..3"):
        select(s, [4])
    with pytest.raises(FlixpyError, match="1-based"):
        select(s, [0])


def test_input_history_and_angle_labels():
    s = labelled()
    t = np.arange(0, 3.001, 1.0)
    u = input_history(s, t, steps=[(2, 0.5, 1.0)], pulses=[("Wind-Gust", 30, 1.0, 1.0)])
    np.testing.assert_array_equal(u[:, 1], [0, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(u[:, 3], [0, 30, 0, 0])
    assert is_angle_label("Pitch Attitude Command (rad)")
    assert is_angle_label("Roll Rate (Body) (rad/sec)")
    assert is_angle_label("Roll Attitude (phi) (radians)")
    assert not is_angle_label("Wind-Gust Velocity Disturbance (ft/sec)")
    assert not is_angle_label("Radar altitude (ft)")


def test_modes_and_stability_ignore_origin():
    # an integrator (altitude), a slosh-like pair and a real pole
    w, z = 3.0, 0.01
    A = np.zeros((4, 4))
    A[1:3, 1:3] = [[0, 1], [-w * w, -2 * z * w]]
    A[3, 3] = -5.0
    s = System("m", A, np.zeros((4, 1)), np.zeros((1, 4)), np.zeros((1, 1)))
    md = modes(s)
    assert len(md) == 2
    assert md[0].damping == pytest.approx(z) and md[0].frequency_rad_s == pytest.approx(w)
    st = stability(s)
    assert st.stable and st.neutral == 1 and st.max_real == pytest.approx(-z * w)
    A[3, 3] = 0.2
    st = stability(System("u", A, np.zeros((4, 1)), np.zeros((1, 4)), np.zeros((1, 1))))
    assert not st.stable and st.unstable == 1


def test_step_metrics_belong_to_the_commanded_outputs(capsys):
    """A pitch-attitude step moves roll only by coupling: roll gets its peak,
    not an "overshoot" of a near-zero final value (issue 21: 'roll overshoot
    1610 %'); pitch attitude gets the stepinfo figures, checked against
    python-control's step_info on the same samples."""
    import json

    import control
    from cli_helper import run_cli
    from flixpy.analysis.sim import commanded_outputs, is_command_label
    from flixpy.model import System
    from flixpy.systems_file import SystemsFile, save

    # roll and pitch attitude loops, lightly coupled: roll ends near zero
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-4.0, -2.0, 0.05, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -9.0, -3.0]])
    B = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 0.0], [0.0, 9.0]])
    C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0]])
    s = System("CL", A, B, C, np.zeros((3, 2)),
               inputs=["Roll Attitude Command (rad)", "Pitch Attitude Command (rad)"],
               outputs=["Roll Attitude (phi) (radians)", "Roll Rate (p-body) (rad/sec)",
                        "Pitch Attitude (thet) (radians)"])
    assert is_command_label(s.inputs[1]) and not is_command_label("Wind-Gust Velocity")
    assert commanded_outputs(s, [1]) == {2: 1}
    assert commanded_outputs(s, [0, 1]) == {0: 0, 2: 1}
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cl.h5"
        save(SystemsFile([s]), path)
        code, so, err = run_cli(capsys, "sim", path, "CL", "--step", "2=0.01", "--t-end", 10,
                                "--json")
    assert code == 0, err
    roll, rate, pitch = json.loads(so)["outputs"]
    assert roll["commanded_by"] is None and pitch["commanded_by"] == 2
    assert roll["stepinfo"]["overshoot"] is None and roll["stepinfo"]["rise_time"] is None
    assert roll["stepinfo"]["peak"] == pytest.approx(roll["peak"])
    t = np.arange(1001) * 0.01
    y = control.forced_response(control.ss(A, B, C, 0), t, np.vstack(
        [np.zeros_like(t), 0.01 * np.ones_like(t)])).outputs[2]
    ref = control.step_info(y, t)
    assert pitch["stepinfo"]["overshoot"] == pytest.approx(ref["Overshoot"], rel=1e-6)
