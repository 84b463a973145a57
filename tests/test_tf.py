"""Tests of flixpy.programs.tf (SYSTEM OF TRANSFER FUNCTIONS)."""

import numpy as np
import pytest

from flixpy.datasets import Gain3, TFBlock, TransferFunctions
from flixpy.errors import FlixpyError
from flixpy.programs.tf import realize, realize_block

S_POINTS = np.array([0.3j, 1j, 2.5j, 7j, 30j, 0.5 + 2j, -0.2 + 11j])


def freq(sys, s):
    """C (sI - A)^-1 B + D."""
    n = sys.n_states
    return sys.C @ np.linalg.solve(s * np.eye(n) - sys.A, sys.B) + sys.D


def tf(num, den):
    return lambda s: np.polyval(num, s) / np.polyval(den, s)


def G(to, source, gain, line=0):
    return Gain3(to=to, source=source, gain=gain, line=line)


def integrator():
    return TransferFunctions(
        title="Integrator", file="Design_T20.Inp", line=119,
        blocks=[TFBlock(1, [0.0, 1.0], [1.0, 0.0], line=122)],
        from_inputs=[G(1, 1, 1.0, 126)], to_outputs=[G(1, 1, 1.0, 128)])


def gust():
    return TransferFunctions(
        title="Wind Gust Shaping", file="Space_Plane_T82.Inp", line=113,
        blocks=[TFBlock(1, [0.0, 0.0, 0.36], [1.0, 0.6, 0.36], line=116)],
        from_inputs=[G(1, 1, 1.0, 120)], to_outputs=[G(1, 1, 1.0, 123)])


FCS_BLOCKS = {
    1: ([0.0, 1.0], [1.0, 0.0]),
    2: ([0.0, 20.0], [1.0, 20.0]),
    3: ([1.0, 0.14, 196.0], [1.0, 14.0, 196.0]),
    4: ([0.0, 20.0], [1.0, 20.0]),
    5: ([0.0, 1.0], [1.0, 0.0]),
    6: ([0.5, 1.0], [0.2, 1.0]),
    7: ([0.0, 20.0], [1.0, 20.0]),
}
FCS_IN = [(1, 2, 1.0), (2, 2, -0.073), (2, 5, -1.1), (2, 7, -0.544),
          (4, 1, -0.113), (4, 4, -0.358), (4, 3, -0.084), (4, 6, -0.578), (4, 8, 1.45),
          (5, 3, 1.0), (6, 1, -0.01), (6, 4, -0.16), (6, 3, -0.057), (6, 6, -2.0),
          (6, 8, 2.2)]
FCS_BLK = [(2, 1, -0.05), (3, 2, 1.0), (6, 5, -0.02), (7, 6, 1.0)]   # integrators gains != 0
FCS_OUT = [(1, 4, 1.0), (2, 3, 1.0), (3, 7, 1.0)]


def fcs(order=None):
    nums = order or list(FCS_BLOCKS)
    return TransferFunctions(
        title="Flight Control System", file="Space_Plane_T82.Inp", line=393,
        blocks=[TFBlock(k, *FCS_BLOCKS[k], line=397 + k) for k in nums],
        from_inputs=[G(*t, line=420 + i) for i, t in enumerate(FCS_IN)],
        from_blocks=[G(*t, line=436 + i) for i, t in enumerate(FCS_BLK)],
        to_outputs=[G(*t, line=442 + i) for i, t in enumerate(FCS_OUT)],
        input_labels=[f"in {i}" for i in range(1, 9)],
        output_labels=["DP", "DQ", "DR"])


def test_integrator():
    sys = realize(integrator())
    assert (sys.n_states, sys.n_inputs, sys.n_outputs) == (1, 1, 1)
    assert sys.states == ["TF Block #1 state 1"]
    assert sys.inputs == ["Input 1"] and sys.outputs == ["Output 1"]
    for s in S_POINTS:
        assert freq(sys, s)[0, 0] == pytest.approx(1 / s, rel=1e-12)
    assert sys.title == "Integrator"
    assert "transfer functions 'Integrator'" in sys.source


def test_gust_filter():
    sys = realize(gust())
    h = tf([0.36], [1.0, 0.6, 0.36])
    for s in S_POINTS:
        assert freq(sys, s)[0, 0] == pytest.approx(h(s), rel=1e-12)
    np.testing.assert_allclose(sorted(sys.eigenvalues(), key=lambda z: z.imag),
                               sorted(np.roots([1, 0.6, 0.36]), key=lambda z: z.imag))


def test_fcs_cascade_by_hand():
    sys = realize(fcs())
    assert (sys.n_states, sys.n_inputs, sys.n_outputs) == (8, 8, 3)
    assert sys.outputs == ["DP", "DQ", "DR"]
    g = {k: tf(*v) for k, v in FCS_BLOCKS.items()}
    for s in S_POINTS:
        H = np.zeros((3, 8), dtype=complex)
        # roll: block 4 from inputs
        for (b, i, k) in FCS_IN:
            if b == 4:
                H[0, i - 1] += g[4](s) * k
        # pitch: block1 = 1/s * in2 ; block2 = g2 (sum inputs - 0.05*block1); block 3 = g3 * block2
        for (b, i, k) in FCS_IN:
            if b == 2:
                H[1, i - 1] += g[3](s) * g[2](s) * k
            if b == 1:
                H[1, i - 1] += g[3](s) * g[2](s) * (-0.05) * g[1](s) * k
        # yaw: block 5 = 1/s in3; block 6 = g6 (sum inputs - 0.02 block5); block 7 = g7 * block6
        for (b, i, k) in FCS_IN:
            if b == 6:
                H[2, i - 1] += g[7](s) * g[6](s) * k
            if b == 5:
                H[2, i - 1] += g[7](s) * g[6](s) * (-0.02) * g[5](s) * k
        np.testing.assert_allclose(freq(sys, s), H, rtol=1e-10, atol=1e-13)


def test_block_order_in_list_does_not_matter():
    a = realize(fcs())
    b = realize(fcs(order=[3, 1, 7, 2, 5, 4, 6]))
    assert a.equals(b)


def test_biproper_block_and_algebraic_loop():
    # y1 = (s+2)/(s+1) * (u + 0.5 y2),  y2 = 3 * y1  (static block): loop through D
    ds = TransferFunctions(
        title="loop", blocks=[TFBlock(1, [1.0, 2.0], [1.0, 1.0]), TFBlock(2, [3.0], [1.0])],
        from_inputs=[G(1, 1, 1.0)], from_blocks=[G(1, 2, 0.5), G(2, 1, 1.0)],
        to_outputs=[G(1, 1, 1.0), G(2, 2, 1.0)])
    sys = realize(ds)
    assert sys.n_states == 1
    for s in S_POINTS:
        g1 = (s + 2) / (s + 1)
        y1 = g1 / (1 - 1.5 * g1)
        np.testing.assert_allclose(freq(sys, s)[:, 0], [y1, 3 * y1], rtol=1e-10)


def test_singular_algebraic_loop():
    ds = TransferFunctions(
        title="bad loop", file="x.Inp", line=10,
        blocks=[TFBlock(1, [2.0], [1.0], line=12), TFBlock(2, [0.5], [1.0], line=14)],
        from_inputs=[G(1, 1, 1.0, 16)], from_blocks=[G(1, 2, 1.0, 18), G(2, 1, 1.0, 19)],
        to_outputs=[G(1, 1, 1.0, 21)])
    with pytest.raises(FlixpyError) as e:
        realize(ds)
    msg = str(e.value)
    assert msg.startswith("x.Inp:18: transfer functions 'bad loop': singular algebraic loop")
    assert "#1" in msg and "#2" in msg


def test_labels_fix_the_counts():
    ds = integrator()
    ds.input_labels = ["a", "b"]
    ds.output_labels = ["y"]
    sys = realize(ds)
    assert sys.n_inputs == 2 and sys.inputs == ["a", "b"]
    np.testing.assert_array_equal(sys.B[:, 1], 0.0)


def test_realize_block_canonical_form():
    A, B, C, D = realize_block([2.0, 3.0, 4.0], [2.0, 6.0, 10.0])
    np.testing.assert_allclose(A, [[0, 1], [-5, -3]])
    np.testing.assert_allclose(B, [[0], [1]])
    np.testing.assert_allclose(D, [[1.0]])
    # (2s^2+3s+4)/(2s^2+6s+10) = 1 + (-3s - 6)/(2s^2+6s+10) -> C = [-3, -1.5]
    np.testing.assert_allclose(C, [[-3.0, -1.5]])
    # numerator longer with leading zeros is fine
    A2, B2, C2, D2 = realize_block([0.0, 0.0, 1.0], [1.0, 1.0])
    assert D2[0, 0] == 0 and C2[0, 0] == 1.0


@pytest.mark.parametrize("mutate, line, text", [
    (lambda d: setattr(d.blocks[0], "numerator", [1.0, 0.0, 0.0]), 122, "improper"),
    (lambda d: setattr(d.blocks[0], "denominator", [0.0, 1.0]), 122, "leading denominator"),
    (lambda d: d.blocks.append(TFBlock(1, [1.0], [1.0], line=130)), 130, "defined twice"),
    (lambda d: d.blocks.append(TFBlock(3, [1.0], [1.0], line=131)), 131, "#2 is missing"),
    (lambda d: d.from_inputs.append(G(2, 1, 1.0, 127)), 127, "no TF Block #2"),
    (lambda d: d.to_outputs.append(G(1, 5, 1.0, 129)), 129, "no TF Block #5"),
    (lambda d: d.from_blocks.append(G(1, 4, 1.0, 133)), 133, "no TF Block #4"),
    (lambda d: setattr(d, "domain", "Discrete, Sampling Period = 0.01"), 119, "not supported"),
    (lambda d: setattr(d, "input_labels", ["only"]) or d.from_inputs.append(G(1, 2, 1.0, 140)),
     140, "out of range 1..1"),
])
def test_errors_are_located(mutate, line, text):
    ds = integrator()
    mutate(ds)
    with pytest.raises(FlixpyError) as e:
        realize(ds)
    assert e.value.line == line, str(e.value)
    assert text in str(e.value)
    assert str(e.value).startswith(f"Design_T20.Inp:{line}: transfer functions 'Integrator': ")
