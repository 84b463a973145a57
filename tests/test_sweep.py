"""Parameter sweep: bisection for the slosh-damping stability boundary and
the in-memory rebuild of an input file's batch with the vehicle changed."""

import shutil

import numpy as np
import pytest

from flixpy import FlixpyError, System
from flixpy.analysis.sim import stability
from flixpy.analysis.sweep import (Rebuilder, rebuild, slosh_damping_boundary, smallest_stable,
                                   with_slosh_damping)
from conftest import T82_INP

T82_CLOSED = "Closed-Loop Simulation System at T=82 sec"


def slosh_like(z, w=3.0, push=0.06):
    """A slosh pair whose effective damping is z - push / (2 w) (destabilizing coupling)."""
    A = np.array([[0.0, 1.0], [-w * w, -2 * z * w + push]])
    return System("slosh", A, np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((1, 1)))


def test_bisection_finds_boundary_geometric_and_arithmetic():
    exact = 0.06 / (2 * 3.0)
    for lo in (0.001, 0.0):
        calls = []

        def is_stable(z):
            calls.append(z)
            return stability(slosh_like(z)).stable

        status, z, (a, b) = smallest_stable(is_stable, lo, 0.05, rtol=1e-6)
        assert status == "boundary"
        assert a < exact <= b and b - a <= 1e-6 * b
        assert z == b and stability(slosh_like(z)).stable
        assert len(calls) < 60


def test_bisection_ends_of_range():
    assert smallest_stable(lambda z: True, 0.01, 0.05)[:2] == ("stable at lo", 0.01)
    assert smallest_stable(lambda z: False, 0.01, 0.05)[:2] == ("unstable at hi", None)


def t82_vehicle():
    from flixpy import datasets as ds
    from flixpy.inp import parse_file

    inp = parse_file(T82_INP)
    return next(d for d in inp.datasets if isinstance(d, ds.FlightVehicle))


def test_with_slosh_damping_copies():
    v = t82_vehicle()
    lox0 = next(s for s in v.slosh if s.name == "LOX")
    v2 = with_slosh_damping(v, "lox", 0.2)
    lox = next(s for s in v2.slosh if s.name == "LOX")
    lh2 = next(s for s in v2.slosh if s.name == "LH2")
    assert lox.damping_y == lox.damping_z == 0.2
    assert lh2 == next(s for s in v.slosh if s.name == "LH2")
    assert next(s for s in v.slosh if s.name == "LOX") == lox0      # original untouched
    assert with_slosh_damping(v, "LOX", 0.3, axes="y").slosh[0].damping_z == lox0.damping_z
    with pytest.raises(FlixpyError, match="it has: LOX, LH2"):
        with_slosh_damping(v, "RP1", 0.1)
    with pytest.raises(FlixpyError, match=">= 0"):
        with_slosh_damping(v, "LOX", -0.1)


@pytest.fixture
def t82_built(tmp_path):
    """A scratch copy of the T82 input, run."""
    from flixpy.runner import run_file

    inp = tmp_path / T82_INP.name
    shutil.copy(T82_INP, inp)
    result = run_file(inp, log=lambda m: None)
    return inp, result.systems


def test_rebuild_nominal_matches_run_and_damping_matters(t82_built):
    inp, sf = t82_built
    rb = Rebuilder(inp, until=T82_CLOSED)
    vehicle = rb.find(type(t82_vehicle()))
    nominal = rb.build(vehicle).system(T82_CLOSED)
    assert nominal.equals(sf.system(T82_CLOSED), rtol=1e-12, atol=1e-12)
    more = rb.build(with_slosh_damping(vehicle, "LOX", 0.3)).system(T82_CLOSED)
    assert not np.allclose(np.sort_complex(more.eigenvalues()),
                           np.sort_complex(nominal.eigenvalues()))
    same = rebuild(inp, with_slosh_damping(vehicle, "LOX", 0.3), until=T82_CLOSED)
    assert same.system(T82_CLOSED).equals(more)
    assert rb.builds == 2


def test_slosh_damping_boundary_on_t82(t82_built):
    inp, sf = t82_built
    r = slosh_damping_boundary(inp, None, "LOX", None, 0.001, 0.05, rtol=1e-2)
    assert r.closed_loop == T82_CLOSED and r.slosh == "LOX"
    assert r.nominal_damping == pytest.approx(0.01)
    # the nominal verdict is always given (issue 14: it was null), and right:
    # numpy's eigenvalues of the run's closed loop are all well left of 0
    ev = np.linalg.eigvals(sf.system(T82_CLOSED).A)
    assert ev.real.max() < -0.005
    assert r.nominal_stable is True
    assert r.status in ("boundary", "stable at lo", "unstable at hi")
    if r.status == "boundary":
        assert r.bracket[0] < r.damping and r.damping <= 0.05
    d = r.to_dict()
    assert d["evaluations"] and set(d["evaluations"][0]) == {"damping", "max_real", "stable"}
