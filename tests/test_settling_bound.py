"""settling_bound: the settling time of a step response from the modes, in
closed form where it is exact, and None where nothing settles."""

import math

import numpy as np
import pytest

from flixpy import System
from flixpy.analysis.sim import settling_bound


def test_first_order_lag_is_exact():
    # y = a (1 - exp(-t / tau)): within 2 % of a from tau ln(50) on
    tau = 3.0
    lag = System("lag", [[-1 / tau]], [[1 / tau]], [[1.0]], [[0.0]])
    (b,) = settling_bound(lag, [2.5], [0])
    assert b == pytest.approx(tau * math.log(50.0), rel=1e-9)
    (b5,) = settling_bound(lag, [2.5], [0], band=0.05)
    assert b5 == pytest.approx(tau * math.log(20.0), rel=1e-9)


def test_second_order_bound_is_the_envelope():
    # wn = 2, zeta = 0.2: |y - 1| <= exp(-zeta wn t) / sqrt(1 - zeta^2), and the
    # modal sum is exactly that envelope
    wn, z = 2.0, 0.2
    sys_ = System("osc", [[0, 1], [-wn ** 2, -2 * z * wn]], [[0], [wn ** 2]], [[1, 0]], [[0]])
    (b,) = settling_bound(sys_, [1.0], [0])
    assert b == pytest.approx(math.log(50.0 / math.sqrt(1 - z * z)) / (z * wn), rel=1e-6)


def test_what_does_not_settle():
    unstable = System("u", [[0.1]], [[1.0]], [[1.0]], [[0.0]])
    assert settling_bound(unstable, [1.0], [0]) == [None]
    undamped = System("o", [[0, 1], [-4, 0]], [[0], [1]], [[1, 0]], [[0]])
    assert settling_bound(undamped, [1.0], [0]) == [None]
    # an integrator the step drives: a ramp; beside it a lag that settles
    A = np.array([[0.0, 0.0], [0.0, -1.0]])
    ramp = System("r", A, [[1.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]])
    got = settling_bound(ramp, [1.0], [0, 1])
    assert got[0] is None and got[1] == pytest.approx(math.log(50.0), rel=1e-9)
    # an output whose final value is 0 has no relative band
    zero = System("z", [[-1.0]], [[1.0]], [[0.0]], [[0.0]])
    assert settling_bound(zero, [1.0], [0]) == [None]
