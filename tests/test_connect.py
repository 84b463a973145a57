"""Tests of flixpy.programs.connect (INTERCONNECTION OF SYSTEMS)."""

import control
import numpy as np
import pytest

from flixpy.datasets import Connection, HydraulicActuatorB, Interconnection, Ref, Section
from flixpy.errors import FlixpyError
from flixpy.model import Matrix, System
from flixpy.programs.actuator import hydraulic_type_b
from flixpy.programs.connect import interconnect, via_matrix
from flixpy.systems_file import SystemsFile

S_POINTS = np.array([0.1j, 1j, 3j, 10j, 40j, 0.4 + 5j])


def freq(A, B, C, D, s):
    n = A.shape[0]
    return C @ np.linalg.solve(s * np.eye(n) - A, B) + D if n else np.array(D, dtype=complex)


def freq_sys(sys, s):
    return freq(sys.A, sys.B, sys.C, sys.D, s)


def random_system(title, n, m, p, seed, d=0.0, stable=True):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    if stable:
        A -= (np.abs(np.linalg.eigvals(A)).max() + 1.0) * np.eye(n)
    return System(title, A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                  d * rng.normal(size=(p, m)),
                  inputs=[f"{title} u{i + 1}" for i in range(m)],
                  states=[f"{title} x{i + 1}" for i in range(n)],
                  outputs=[f"{title} y{i + 1}" for i in range(p)])


def gain_system(title, k):
    k = np.atleast_2d(k)
    return System(title, np.zeros((0, 0)), np.zeros((0, k.shape[1])),
                  np.zeros((k.shape[0], 0)), k)


def reference(ds, systems, matrices):
    """Frequency response of the interconnection solved at each s directly:
    u = L G(s) u + Kin U,  Y = Kout G(s) u   (independent of close_loops)."""
    subs = [systems[r.text] for r in ds.subsystems]
    mo = np.cumsum([0] + [s.n_inputs for s in subs])
    po = np.cumsum([0] + [s.n_outputs for s in subs])
    Kin = np.zeros((mo[-1], ds.n_inputs))
    L = np.zeros((mo[-1], po[-1]))
    Kout = np.zeros((ds.n_outputs, po[-1]))
    for sec in ds.sections:
        k = sec.subsystem - 1
        for c in sec.connections:
            if sec.kind == "inputs":
                Kin[mo[k] + c.dest - 1, c.source - 1] += c.gain
            elif sec.kind == "outputs":
                Kout[c.dest - 1, po[k] + c.source - 1] += c.gain
            else:
                L[mo[sec.to_subsystem - 1] + c.dest - 1, po[k] + c.source - 1] += c.gain
        if sec.via is not None:
            M = sec.via_sign * via_matrix(sec.via.text, lambda n: matrices[n])
            r, cc = M.shape
            if sec.kind == "inputs":
                Kin[mo[k]:mo[k] + r, :cc] += M
            elif sec.kind == "outputs":
                Kout[:r, po[k]:po[k] + cc] += M
            else:
                m2 = sec.to_subsystem - 1
                L[mo[m2]:mo[m2] + r, po[k]:po[k] + cc] += M

    def at(s):
        Gs = np.zeros((po[-1], mo[-1]), dtype=complex)
        for i, S in enumerate(subs):
            Gs[po[i]:po[i + 1], mo[i]:mo[i + 1]] = freq_sys(S, s)
        u = np.linalg.solve(np.eye(mo[-1]) - L @ Gs, Kin)
        return Kout @ Gs @ u
    return at


def run(ds, systems, matrices=None):
    sf = SystemsFile(systems=list(systems.values()), matrices=list((matrices or {}).values()))
    return interconnect(ds, sf.system, sf.matrix)


def conn(src, dst, g=1.0, line=0):
    return Connection(source=src, dest=dst, gain=g, line=line)


def check_against_reference(ds, systems, matrices=None, rtol=1e-9):
    sys = run(ds, systems, matrices)
    ref = reference(ds, systems, matrices or {})
    for s in S_POINTS:
        np.testing.assert_allclose(freq_sys(sys, s), ref(s), rtol=rtol, atol=1e-12)
    return sys


# ------------------------------------------------------------------ feedback
def test_unity_feedback_with_d_term_vs_control_feedback():
    P = random_system("P", 3, 1, 1, seed=2, d=1.0)
    k = 2.5
    K = gain_system("K", k)
    ds = Interconnection(
        title="loop", subsystems=[Ref("P", 3), Ref("K", 4)], n_inputs=1, n_outputs=1,
        sections=[Section("inputs", 1, connections=[conn(1, 1)]),
                  Section("link", 1, 2, connections=[conn(1, 1)]),
                  Section("link", 2, 1, connections=[conn(1, 1, -1.0)]),
                  Section("outputs", 1, connections=[conn(1, 1)])])
    sys = check_against_reference(ds, {"P": P, "K": K})
    ref = control.feedback(control.ss(P.A, P.B, P.C, P.D), k)
    np.testing.assert_allclose(sys.D, ref.D, rtol=1e-12)
    # closed form of the algebraic loop: D_cl = d / (1 + k d)
    d = P.D[0, 0]
    assert sys.D[0, 0] == pytest.approx(d / (1 + k * d), rel=1e-12)
    for s in S_POINTS:
        np.testing.assert_allclose(freq_sys(sys, s), ref(s), rtol=1e-9)
        p = freq_sys(P, s)[0, 0]
        assert freq_sys(sys, s)[0, 0] == pytest.approx(p / (1 + k * p), rel=1e-9)
    assert sys.states == P.states


def test_dynamic_controller_vs_control_interconnect():
    P = random_system("P", 4, 2, 3, seed=5, d=0.3)
    # python-control's interconnect cannot solve algebraic loops: controller D = 0
    Kc = random_system("C", 2, 3, 2, seed=6, d=0.0)
    ds = Interconnection(
        title="cl", subsystems=[Ref("P", 1), Ref("C", 2)], n_inputs=2, n_outputs=3,
        sections=[Section("inputs", 1, connections=[conn(1, 1), conn(2, 2, 0.5)]),
                  Section("link", 1, 2, via=Ref("I3", 7), via_sign=-1.0),
                  Section("link", 2, 1, via=Ref("I2", 8)),
                  Section("outputs", 1, via=Ref("I3", 9))])
    sys = check_against_reference(ds, {"P": P, "C": Kc})
    cp = control.ss(P.A, P.B, P.C, P.D, inputs=["pu1", "pu2"], outputs=["py1", "py2", "py3"],
                    name="P")
    cc = control.ss(Kc.A, Kc.B, Kc.C, Kc.D, inputs=["ce1", "ce2", "ce3"],
                    outputs=["cu1", "cu2"], name="C")
    sums = [control.summing_junction(inputs=[f"r{i}", f"cu{i}"], output=f"pu{i}",
                                     name=f"s{i}") for i in (1, 2)]
    neg = control.ss([], [], [], -np.eye(3), inputs=["py1", "py2", "py3"],
                     outputs=["ce1", "ce2", "ce3"], name="neg")
    scale = control.ss([], [], [], np.diag([1.0, 0.5]), inputs=["U1", "U2"],
                       outputs=["r1", "r2"], name="scale")
    ref = control.interconnect([cp, cc, neg, scale] + sums, inputs=["U1", "U2"],
                               outputs=["py1", "py2", "py3"])
    for s in S_POINTS:
        np.testing.assert_allclose(freq_sys(sys, s), ref(s), rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(sys.eigenvalues()),
                               np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-8)


def test_singular_algebraic_loop_names_the_signals():
    P = gain_system("Plant", 1.0)
    K = gain_system("Gain", 1.0)
    ds = Interconnection(
        title="bad", file="t.Inp", line=1, subsystems=[Ref("Plant", 3), Ref("Gain", 4)],
        n_inputs=1, n_outputs=1,
        sections=[Section("inputs", 1, connections=[conn(1, 1, 1.0, 6)], line=5),
                  Section("link", 1, 2, connections=[conn(1, 1, 1.0, 8)], line=7),
                  Section("link", 2, 1, connections=[conn(1, 1, 1.0, 10)], line=9),
                  Section("outputs", 1, connections=[conn(1, 1, 1.0, 12)], line=11)])
    with pytest.raises(FlixpyError) as e:
        run(ds, {"Plant": P, "Gain": K})
    msg = str(e.value)
    assert msg.startswith("t.Inp:8: interconnection 'bad': singular algebraic loop")
    for part in ("subsystem 1 'Plant' output 1 'Output 1'", "subsystem 2 'Gain' output 1",
                 "subsystem 1 'Plant' input 1 'Input 1'", "subsystem 2 'Gain' input 1"):
        assert part in msg
    # a near-singular loop (gain 1 + 1e-14) is reported too
    ds.sections[2].connections[0].gain = 1.0 + 1e-14
    with pytest.raises(FlixpyError, match="singular algebraic loop"):
        run(ds, {"Plant": P, "Gain": K})
    # but a loop gain of 0.999 is solved
    ds.sections[2].connections[0].gain = 0.999
    sys = run(ds, {"Plant": P, "Gain": K})
    assert sys.D[0, 0] == pytest.approx(1 / (1 - 0.999), rel=1e-9)


# ------------------------------------------------------------------ Via Matrix
def test_via_stored_matrix_and_identity():
    P = random_system("Vehicle", 5, 4, 6, seed=9, d=0.1)
    tvc = Matrix("TVC", "Mixing Logic", np.arange(1.0, 7.0).reshape(3, 2))
    ds = Interconnection(
        title="Design Model with TVC", subsystems=[Ref("Vehicle", 3)],
        n_inputs=3, n_outputs=5,
        sections=[Section("inputs", 1, via=Ref("TVC", 5)),
                  Section("inputs", 1, connections=[conn(3, 4, 2.0)]),
                  Section("outputs", 1, via=Ref("I4", 7), via_sign=-1.0),
                  Section("outputs", 1, connections=[conn(6, 5, 1.0)])])
    sys = check_against_reference(ds, {"Vehicle": P}, {"TVC": tvc})
    Kin = np.zeros((4, 3))
    Kin[:3, :2] = tvc.values
    Kin[3, 2] = 2.0
    Kout = np.zeros((5, 6))
    Kout[:4, :4] = -np.eye(4)
    Kout[4, 5] = 1.0
    np.testing.assert_allclose(sys.A, P.A)
    np.testing.assert_allclose(sys.B, P.B @ Kin)
    np.testing.assert_allclose(sys.C, Kout @ P.C)
    np.testing.assert_allclose(sys.D, Kout @ P.D @ Kin)
    assert sys.inputs == ["Input 1", "Input 2", "Input 3"]


def test_via_matrix_errors():
    P = random_system("Vehicle", 2, 4, 3, seed=1)
    mats = {"TVC": Matrix("TVC", "t", np.ones((3, 2))), "I11": Matrix("I11", "x", np.eye(2))}
    base = dict(title="Design Model with TVC", file="Design_T20.Inp", line=100,
                subsystems=[Ref("Vehicle", 103)], n_inputs=2, n_outputs=3)
    ds = Interconnection(**base, sections=[Section("inputs", 1, via=Ref("TVX", 118), line=117)])
    with pytest.raises(FlixpyError) as e:
        run(ds, {"Vehicle": P}, mats)
    assert str(e.value).startswith(
        "Design_T20.Inp:118: interconnection 'Design Model with TVC': "
        "Via Matrix +TVX: no matrix named TVX (did you mean 'TVC'?")
    sf = SystemsFile(systems=[P], matrices=[Matrix("TVC", "t", np.ones((3, 2)))])
    ds.sections[0].via = Ref("ABC", 118)
    with pytest.raises(FlixpyError) as e:
        interconnect(ds, sf.system, sf.matrix)
    assert str(e.value) == ("Design_T20.Inp:118: interconnection 'Design Model with TVC': "
                            "Via Matrix +ABC: no matrix named ABC (known: TVC)")
    ds = Interconnection(**base, sections=[Section("outputs", 1, via=Ref("I4", 120),
                                                   via_sign=-1.0, line=119)])
    with pytest.raises(FlixpyError) as e:
        run(ds, {"Vehicle": P}, mats)
    assert str(e.value).startswith("Design_T20.Inp:120: interconnection 'Design Model with "
                                   "TVC': Via Matrix -I4 is 4x4")
    assert "there are 3 system outputs and 3 subsystem 1 'Vehicle' outputs" in str(e.value)
    ds = Interconnection(**{**base, "n_inputs": 1},
                         sections=[Section("inputs", 1, via=Ref("TVC", 121))])
    with pytest.raises(FlixpyError, match=r"Design_T20.Inp:121: .*TVC is 3x2"):
        run(ds, {"Vehicle": P}, mats)


# ------------------------------------------------------------------ structure
def test_same_subsystem_twice_gives_independent_copies():
    P = random_system("Act", 2, 1, 1, seed=3)
    ds = Interconnection(
        title="two", subsystems=[Ref("Act", 1), Ref("Act", 2)], n_inputs=2, n_outputs=2,
        sections=[Section("inputs", 1, connections=[conn(1, 1)]),
                  Section("inputs", 2, connections=[conn(2, 1)]),
                  Section("outputs", 1, connections=[conn(1, 1)]),
                  Section("outputs", 2, connections=[conn(1, 2)])],
        input_labels=["c1", "c2"], output_labels=["d1", "d2"])
    sys = check_against_reference(ds, {"Act": P})
    assert sys.n_states == 4
    np.testing.assert_allclose(sys.A, np.kron(np.eye(2), P.A))
    assert sys.states == ["Act x1 [1]", "Act x2 [1]", "Act x1 [2]", "Act x2 [2]"]
    assert sys.inputs == ["c1", "c2"] and sys.outputs == ["d1", "d2"]
    for s in S_POINTS:
        np.testing.assert_allclose(freq_sys(sys, s), freq_sys(P, s)[0, 0] * np.eye(2),
                                   rtol=1e-10, atol=1e-14)


def test_augmented_pitch_model_pattern():
    P = random_system("Pitch Design Model", 3, 1, 3, seed=4)
    integ = System("Integrator", [[0.0]], [[1.0]], [[1.0]], [[0.0]])
    ds = Interconnection(
        title="Augmented Pitch Design Model",
        subsystems=[Ref("Pitch Design Model", 142), Ref("Integrator", 143)],
        n_inputs=1, n_outputs=4,
        sections=[Section("inputs", 1, connections=[conn(1, 1)]),
                  Section("outputs", 1, connections=[conn(1, 1), conn(2, 2), conn(3, 3)]),
                  Section("outputs", 2, connections=[conn(1, 4)]),
                  Section("link", 1, 2, connections=[conn(1, 1)])])
    sys = check_against_reference(ds, {"Pitch Design Model": P, "Integrator": integ})
    A = np.zeros((4, 4))
    A[:3, :3] = P.A
    A[3, :3] = P.C[0]
    np.testing.assert_allclose(sys.A, A)
    np.testing.assert_allclose(sys.C, np.eye(4)[:, :] @ np.vstack([
        np.hstack([P.C, np.zeros((3, 1))]), [0, 0, 0, 1]]))


def actuator():
    return hydraulic_type_b(HydraulicActuatorB(
        title="TVC Actuator", Kav=1.5, Kact=90.0, Kt=0.35e7, R=2.48, Ie=690.0, Be=16500.0,
        Kb=27160.0, Kl=0.35e7, Tc=0.1266, Kdpf=0.2e-6, Kfb=0.403))


def six_actuators_dataset():
    secs = []
    for k in range(1, 7):
        secs.append(Section("inputs", k, connections=[conn(k, 1), conn(6 + k, 2)]))
        secs.append(Section("outputs", k, connections=[conn(1, k), conn(3, 6 + k)]))
    return Interconnection(title="System of Six TVC Actuators",
                           subsystems=[Ref("TVC Actuator", 44 + k) for k in range(1, 7)],
                           sections=secs, n_inputs=12, n_outputs=12)


def test_t82_six_actuators_in_parallel():
    act = actuator()
    systems = {"TVC Actuator": act}
    sys = check_against_reference(six_actuators_dataset(), systems, rtol=1e-8)
    assert (sys.n_states, sys.n_inputs, sys.n_outputs) == (24, 12, 12)
    for s in S_POINTS:
        Ga = freq_sys(act, s)
        H = freq_sys(sys, s)
        np.testing.assert_allclose(H[:6, :6], Ga[0, 0] * np.eye(6), rtol=1e-9, atol=1e-18)
        np.testing.assert_allclose(H[:6, 6:], Ga[0, 1] * np.eye(6), rtol=1e-9, atol=1e-18)
        np.testing.assert_allclose(H[6:, 6:], Ga[2, 1] * np.eye(6), rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(sys.D[6:, 6:], np.eye(6) / 690.0)
    assert sys.states[4] == "Piston displacement x_p (ft) [2]"


def test_t82_vehicle_actuator_load_torque_loop():
    """Vehicle-like system whose load-torque outputs depend directly on the
    nozzle accelerations (TWD), closed with two copies of the six-actuator
    system whose accelerations depend directly on the load torques."""
    act = actuator()
    six = run(six_actuators_dataset(), {"TVC Actuator": act})
    six.title = "System of Six TVC Actuators"
    rng = np.random.default_rng(11)
    n, m, p = 6, 25, 30           # inputs: 12 deflections, 12 accelerations, gust
    A = rng.normal(size=(n, n))
    A -= (np.abs(np.linalg.eigvals(A)).max() + 1) * np.eye(n)
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    D = np.zeros((p, m))
    D[18:30, 12:24] = -690.0 * (0.3 * np.eye(12) + 0.01 * rng.normal(size=(12, 12)))
    D[:18, :] = 0.1 * rng.normal(size=(18, m))
    veh = System("Vehicle", A, B, C, D)
    secs = [Section("inputs", 2, connections=[conn(i, i) for i in range(1, 7)]),
            Section("inputs", 3, connections=[conn(6 + i, i) for i in range(1, 7)]),
            Section("inputs", 1, connections=[conn(13, 25)]),
            Section("link", 2, 1, connections=[conn(i, i) for i in range(1, 7)]
                    + [conn(6 + i, 12 + i) for i in range(1, 7)]),
            Section("link", 3, 1, connections=[conn(i, 6 + i) for i in range(1, 7)]
                    + [conn(6 + i, 18 + i) for i in range(1, 7)]),
            Section("link", 1, 2, connections=[conn(18 + i, 6 + i) for i in range(1, 7)]),
            Section("link", 1, 3, connections=[conn(24 + i, 6 + i) for i in range(1, 7)]),
            Section("outputs", 1, via=Ref("I18", 1)),
            Section("outputs", 2, connections=[conn(i, 18 + i) for i in range(1, 7)]),
            Section("outputs", 3, connections=[conn(i, 24 + i) for i in range(1, 7)])]
    ds = Interconnection(title="Plant Model", subsystems=[
        Ref("Vehicle", 1), Ref("System of Six TVC Actuators", 2),
        Ref("System of Six TVC Actuators", 3)], sections=secs, n_inputs=13, n_outputs=30)
    systems = {"Vehicle": veh, "System of Six TVC Actuators": six}
    sys = check_against_reference(ds, systems, rtol=1e-7)
    assert sys.n_states == 6 + 24 + 24


def test_lookup_and_index_errors_are_located():
    P = random_system("P", 2, 2, 2, seed=1)
    base = dict(title="ic", file="f.Inp", line=1, n_inputs=2, n_outputs=2)
    ds = Interconnection(**base, subsystems=[Ref("P", 3), Ref("Q", 4)])
    with pytest.raises(FlixpyError) as e:
        run(ds, {"P": P})
    assert str(e.value).startswith("f.Inp:4: interconnection 'ic': no system titled 'Q'")
    cases = [
        (Section("inputs", 3, line=20), 20, "no subsystem 3"),
        (Section("link", 1, 5, line=21), 21, "no subsystem 5"),
        (Section("inputs", 1, connections=[conn(3, 1, 1.0, 23)], line=22), 23,
         "System Input 3 (Definitions of Inputs = 2) out of range 1..2"),
        (Section("inputs", 1, connections=[conn(1, 3, 1.0, 24)]), 24,
         "subsystem 1 'P' input 3 out of range 1..2"),
        (Section("outputs", 1, connections=[conn(5, 1, 1.0, 25)]), 25,
         "subsystem 1 'P' output 5 out of range 1..2"),
        (Section("link", 1, 1, connections=[conn(1, 9, 1.0, 26)]), 26, "input 9"),
    ]
    for sec, line, text in cases:
        ds = Interconnection(**base, subsystems=[Ref("P", 3)], sections=[sec])
        with pytest.raises(FlixpyError) as e:
            run(ds, {"P": P})
        assert e.value.line == line, str(e.value)
        assert text in str(e.value)


def test_unconnected_inputs_are_zero_and_unrouted_outputs_dropped():
    P = random_system("P", 3, 3, 3, seed=8, d=1.0)
    ds = Interconnection(title="x", subsystems=[Ref("P", 1)], n_inputs=1, n_outputs=1,
                         sections=[Section("inputs", 1, connections=[conn(1, 2)]),
                                   Section("outputs", 1, connections=[conn(3, 1)])])
    sys = run(ds, {"P": P})
    np.testing.assert_allclose(sys.B, P.B[:, [1]])
    np.testing.assert_allclose(sys.C, P.C[[2], :])
    np.testing.assert_allclose(sys.D, P.D[[2]][:, [1]])
