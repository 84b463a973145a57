"""flixpy.parameters: a number of a typed dataset addressed by kind, title and field.

The values read are checked against the text of the example's T82 input file (the numbers
as printed there), a change makes a copy and leaves the parsed dataset alone, and a change
reaches the rebuilt model (checked on the model itself: the slosh mode's eigenvalue damping,
the actuator's position-loop pole)."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from flixpy import datasets as ds
from flixpy.errors import FlixpyError
from flixpy.parameters import apply, fields, resolve
from flixpy.runner import Rebuilder

T82 = Path(__file__).resolve().parents[1] / "examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp"
OPEN = "Open-Loop System at T=82 sec"
FCS = "Flight Control System at T=82 sec"


@pytest.fixture(scope="module")
def rb():
    return Rebuilder(T82, until=OPEN)


# (kind, title, field, value as printed in Space_Plane_T82.Inp)
PRINTED = [
    ("flight vehicle", None, "Xcg", -139.0),
    ("flight vehicle", None, "Zcg", 0.22),
    ("flight vehicle", None, "mass", 47460.0),
    ("flight vehicle", None, "Iyy", 7.1412e7),
    ("flight vehicle", None, "Qbar", 470.0),
    ("flight vehicle", None, "Cm_alfa", -0.0063),
    ("flight vehicle", None, "cz_ALF", -0.0588),
    ("flight vehicle", None, "Cn_beta", 0.0007),
    ("flight vehicle", None, "engine 3 thrust", 438502.0),
    ("flight vehicle", None, "engine 6 Ygimb", -5.4160),
    ("flight vehicle", None, "engine 2 Dyn", -5.0),
    ("flight vehicle", None, "slosh LOX damping", 0.01),
    ("flight vehicle", None, "slosh LOX mass", 12200.0),
    ("flight vehicle", None, "slosh LH2 frequency", 2.40),
    ("flight vehicle", None, "slosh 2 Xsl", -88.8),
    ("modal data", None, "mode 2 frequency", 21.4),
    ("modal data", None, "mode 2 damping", 0.005),
    ("modal data", None, "mode 1 gen_mass", 9000.0),
    ("modal data", None, "mode 1 shape Gyro No 2 sigma_y", -0.025744),
    ("modal data", None, "mode 2 shape TVC Engine No: 1 phi_z", -0.71645),
    ("actuator", "TVC Actuator", "Kact", 90.0),
    ("actuator", None, "Kfb", 0.403),
    ("actuator", None, "bandwidth", 1.5 * 90.0 * 0.403),
    # the flight control system's numbers, read from the file's text here (the tuner sets them)
    ("transfer functions", FCS, "gain Km_q", lambda t: wiring(t, "Input", 2, 5, "Km_q")),
    ("transfer functions", FCS, "block 2 from input 5", lambda t: wiring(t, "Input", 2, 5)),
    ("transfer functions", FCS, "block 4 from block 9", lambda t: wiring(t, "Block", 4, 9)),
    ("transfer functions", FCS, "output 3 from block 7", lambda t: wiring(t, "Outpt", 3, 7)),
    ("transfer functions", FCS, "block 3 numer 2", lambda t: coefficient(t, 3, "Numer", 2)),
    ("transfer functions", FCS, "block 2 denom 2", lambda t: coefficient(t, 2, "Denom", 2)),
]


def fcs_text(text):
    start = text.index("\n" + FCS + "\n")
    return text[start:text.index("INTERCONNECTION OF SYSTEMS", start)]


def wiring(text, section, to, src, label=None):
    """The gain of the wiring line 'to src gain [label]' in the FCS section named
    'Block #, from Input #' / 'Block #, from Block #' / 'Outpt #, from Block #'."""
    body = fcs_text(text)
    head = {"Input": "Block #, from Input #", "Block": "Block #, from Block #",
            "Outpt": "Outpt #, from Block #"}[section]
    lines = body[body.index(head):].splitlines()[1:]
    for line in lines:
        parts = line.split()
        if len(parts) < 3 or not parts[0].isdigit():
            break
        if (int(parts[0]), int(parts[1])) == (to, src) and (label is None or parts[3:4] == [label]):
            return float(parts[2])
    raise AssertionError("no such line")


def coefficient(text, block, which, j):
    body = fcs_text(text)
    at = body.index(f"TF. Block # {block} ")
    line = next(l for l in body[at:].splitlines() if l.startswith(which))
    return float(line.split()[j])


@pytest.mark.parametrize("kind,title,field,printed", PRINTED)
def test_a_field_reads_the_number_printed_in_the_file(rb, kind, title, field, printed):
    if callable(printed):
        printed = printed(T82.read_text())
    p = resolve(rb.inp, kind, title, field)
    d = rb.inp.find(p.cls, p.title)
    assert p.get(d) == pytest.approx(printed, rel=1e-12)
    new = p.set(d, 2.5 * printed)
    assert p.get(new) == pytest.approx(2.5 * printed, rel=1e-12)
    assert p.get(d) == pytest.approx(printed, rel=1e-12)            # the file's dataset unchanged
    assert p.get(rb.inp.find(p.cls, p.title)) == pytest.approx(printed, rel=1e-12)


def test_every_listed_field_resolves(rb):
    for d in rb.inp.datasets:
        if d.KIND in ("flight vehicle", "modal data", "actuator", "transfer functions"):
            names = fields(d)
            assert names
            for name in names:
                if name.startswith("slosh") and name.split()[-1] in ("frequency", "damping"):
                    continue                                         # y = z here, fine either way
                p = resolve(rb.inp, d.KIND, d.title, name)
                assert math.isfinite(p.get(d))


def test_a_change_copies_only_what_it_changes(rb):
    v = rb.find(ds.FlightVehicle)
    p = resolve(rb.inp, "flight vehicle", None, "Xcg")
    new = p.set(v, -140.0)
    assert v.cg_ft[0] == -139.0 and new.cg_ft[0] == -140.0
    assert new.engines is v.engines                                  # untouched parts shared
    q = resolve(rb.inp, "flight vehicle", None, "engine 3 thrust")
    new2 = q.set(v, 1.0)
    assert v.engines[2].thrust_nominal_lb == 438502.0 and new2.engines[2].thrust_nominal_lb == 1.0
    assert new2.engines[0] is v.engines[0]


def test_slosh_damping_reaches_the_model(rb):
    """The LOX damping multiplies the LOX slosh velocities in the slosh equations
    (``eta'' + 2 zeta w eta' + w^2 eta = ...``): the rebuilt vehicle's A changes only in
    the columns of the two LOX slosh velocity states, affinely in zeta, and the LOX
    slosh eigenvalues lose damping as zeta drops."""
    v = rb.find(ds.FlightVehicle)
    p = resolve(rb.inp, "flight vehicle", None, "slosh LOX damping")
    A = {z: rb.build(p.set(v, z)).system(v.title).A for z in (0.0, 0.002, 0.01)}
    states = rb.nominal.system(v.title).states
    cols = [i for i, s in enumerate(states) if s.startswith("LOX Slosh Velocity")]
    assert len(cols) == 2
    dA0, dA1 = A[0.0] - A[0.01], A[0.002] - A[0.01]
    other = np.delete(np.arange(len(states)), cols)
    assert np.all(dA0[:, other] == 0) and np.all(dA1[:, other] == 0)
    assert np.abs(dA0[:, cols]).max() > 0
    np.testing.assert_allclose(dA1, 0.8 * dA0, rtol=1e-12, atol=1e-12 * np.abs(dA0).max())
    np.testing.assert_array_equal(A[0.01], rb.nominal.system(v.title).A)

    def least_slosh_damping(Am):
        lam = np.linalg.eigvals(Am)
        lam = lam[(lam.imag > 1.0) & (lam.imag < 6.0)]
        return min(-lam.real / abs(lam))

    assert least_slosh_damping(A[0.0]) < least_slosh_damping(A[0.002]) < least_slosh_damping(A[0.01])


def test_actuator_bandwidth_scales_the_position_loop(rb):
    """bandwidth = Kav Kact Kfb: setting it to 1.2 x nominal multiplies Kact by 1.2."""
    a = rb.find(ds.HydraulicActuatorB)
    p = resolve(rb.inp, "actuator", None, "bandwidth")
    new = p.set(a, 1.2 * 1.5 * 90.0 * 0.403)
    assert new.Kact == pytest.approx(1.2 * 90.0, rel=1e-14)
    assert (new.Kav, new.Kfb) == (a.Kav, a.Kfb)


def test_apply_groups_the_changes_of_one_dataset(rb):
    ps = [resolve(rb.inp, "flight vehicle", None, f) for f in ("Xcg", "Cm_alfa")]
    ps.append(resolve(rb.inp, "actuator", None, "Kact"))
    new = apply(rb.inp, [(ps[0], -139.5), (ps[1], -0.007), (ps[2], 99.0)])
    assert len(new) == 2
    veh = next(d for d in new if isinstance(d, ds.FlightVehicle))
    assert veh.cg_ft[0] == -139.5 and veh.aero.pitch["Cm_alfa"] == -0.007


@pytest.mark.parametrize("kind,title,field,message", [
    ("flight vehicle", None, "Xgc", "has no field 'Xgc' (did you mean 'Xcg'"),
    ("flight vehicle", None, "engine 7 thrust", "no engine 7 (it has 6)"),
    ("flight vehicle", None, "engine 2 thrust_min", "an engine's fields are"),
    ("flight vehicle", None, "slosh RP1 damping", "no slosh mode 'RP1'"),
    ("modal data", None, "mode 9 frequency", "no mode 9"),
    ("modal data", None, "mode 1 shape Gyro No 9 sigma_y", "no shape at 'Gyro No 9' (did you mean"),
    ("transfer functions", None, "gain Km_q", "has 2 transfer functions datasets"),
    ("transfer functions", FCS, "gain Km_zz", "no field 'gain Km_zz'"),
    ("transfer functions", FCS, "block 2 from input 9", "no such wiring line"),
    ("interconnection", None, "Xcg", "no numbers of this kind of dataset"),
    ("actuator", "No Such Actuator", "Kact", "no actuator dataset titled 'No Such Actuator'"),
])
def test_an_address_that_does_not_exist_is_one_located_error(rb, kind, title, field, message):
    with pytest.raises(FlixpyError) as e:
        resolve(rb.inp, kind, title, field, line=12, file="d.Inp")
    assert message in str(e.value)
    assert str(e.value).startswith("d.Inp:12: ")


def test_a_value_outside_the_field_is_refused(rb):
    v = rb.find(ds.FlightVehicle)
    with pytest.raises(FlixpyError, match="must be positive"):
        resolve(rb.inp, "flight vehicle", None, "slosh LOX mass").set(v, -1.0)
    with pytest.raises(FlixpyError, match="must not be negative"):
        resolve(rb.inp, "flight vehicle", None, "slosh LOX damping").set(v, -1e-3)


def test_parameters_are_plain_data():
    """A Parameter pickles (it goes to worker processes) and compares by value."""
    import pickle

    rb = Rebuilder(T82, until=OPEN)
    p = resolve(rb.inp, "modal data", None, "mode 1 shape Gyro No 2 sigma_y")
    assert pickle.loads(pickle.dumps(p)) == p
    assert dataclasses.is_dataclass(p)
