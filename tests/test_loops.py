"""Loop-at-a-time closure against python-control's feedback."""

import numpy as np
import pytest

from flixpy import FlixpyError, System
from flixpy.analysis.freq import freq_response
from flixpy.analysis.loops import close_other_loops, loop_index, loop_transfer

control = pytest.importorskip("control")


def example(seed=0, with_d=True):
    rng = np.random.default_rng(seed)
    n = 12
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.0 * np.eye(n)
    B = rng.standard_normal((n, 3))
    C = rng.standard_normal((3, n))
    D = 0.2 * rng.standard_normal((3, 3)) if with_d else np.zeros((3, 3))
    return System("Open-Loop System at T=82 sec", A, B, C, D,
                  inputs=["Roll TVC Demand", "Pitch TVC Demand", "Yaw TVC Demand"],
                  outputs=["DP_TVC", "DQ_TVC", "DR_TVC"])


def fr(sysm, w):
    return freq_response(sysm.A, sysm.B, sysm.C, sysm.D, w)[:, 0, 0]


@pytest.mark.parametrize("sign", [+1, -1])
@pytest.mark.parametrize("loop", [1, 2, 3])
def test_close_other_loops_vs_control_feedback(loop, sign):
    sysm = example()
    P = control.ss(sysm.A, sysm.B, sysm.C, sysm.D)
    K = np.eye(3)
    K[loop - 1, loop - 1] = 0.0                       # close the other loops only
    # control.feedback(P, K, sign): u = r + sign * K y
    CL = control.feedback(P, control.ss([], [], [], K), sign=sign)
    w = np.logspace(-2, 2, 200)
    ref = np.moveaxis(np.asarray(control.frequency_response(CL, w).complex), -1, 0)
    ref = ref[:, loop - 1, loop - 1]
    G = close_other_loops(sysm, loop, closure_sign=sign)
    assert (G.n_inputs, G.n_outputs, G.n_states) == (1, 1, 12)
    assert G.inputs == [sysm.inputs[loop - 1]] and G.outputs == [sysm.outputs[loop - 1]]
    np.testing.assert_allclose(fr(G, w), ref, rtol=1e-10, atol=1e-13)
    # same closed-loop eigenvalues when the remaining loop is closed too
    full = control.feedback(P, control.ss([], [], [], np.eye(3)), sign=sign)
    L = loop_transfer(sysm, loop, closure_sign=sign)
    Acl = L.A - L.B @ L.C / (1.0 + L.D[0, 0])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)),
                               np.sort_complex(np.linalg.eigvals(full.A)), rtol=1e-9, atol=1e-10)


def test_loop_transfer_is_minus_sign_times_g():
    sysm = example(1)
    w = np.logspace(-1, 1, 20)
    np.testing.assert_allclose(fr(loop_transfer(sysm, "pitch"), w),
                               -fr(close_other_loops(sysm, 2), w), rtol=1e-14)
    np.testing.assert_allclose(fr(loop_transfer(sysm, 2, closure_sign=-1), w),
                               fr(close_other_loops(sysm, 2, closure_sign=-1), w), rtol=1e-14)


def test_loop_index_names():
    sysm = example()
    assert [loop_index(sysm, k) for k in (1, 2, 3)] == [0, 1, 2]
    assert [loop_index(sysm, k) for k in ("roll", "Pitch", " YAW ")] == [0, 1, 2]
    assert loop_index(sysm, "pitch tvc demand") == 1
    assert loop_index(sysm, "3") == 2
    for bad in (0, 4, "bank", True, 1.5):
        with pytest.raises(FlixpyError):
            loop_index(sysm, bad)
    two = System("two", -np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(FlixpyError, match="no loop named"):
        loop_index(two, "yaw")


def test_errors():
    sysm = example()
    with pytest.raises(FlixpyError, match="closure_sign"):
        close_other_loops(sysm, 1, closure_sign=2)
    wide = System("wide", -np.eye(2), np.ones((2, 3)), np.ones((2, 2)), np.zeros((2, 3)))
    with pytest.raises(FlixpyError, match="one input and one output per loop"):
        close_other_loops(wide, 1)
    sing = example()
    sing.D = np.eye(3)                                 # I - D singular for loops 2, 3
    with pytest.raises(FlixpyError, match="singular"):
        close_other_loops(sing, 1)


def test_no_other_loops():
    s1 = System("siso", [[-1.0]], [[1.0]], [[2.0]], [[0.5]])
    G = close_other_loops(s1, 1)
    assert G.equals(System(G.title, [[-1.0]], [[1.0]], [[2.0]], [[0.5]],
                           inputs=s1.inputs, outputs=s1.outputs, states=s1.states))
