"""Hostile input gets one located line, never an internal error (issue 13,
items 6-9 and 15): magnitudes no model can mean, an empty gain, sizes that
cannot be meant (refused before anything is allocated), a dataset without its
title, control characters, and vehicle errors at the line of their value.

Each case runs ``flixpy run`` on the pinned T20 design file with one line
changed and checks the exact message."""

import dataclasses
import tracemalloc

import numpy as np
import pytest

from cli_helper import run_cli
from conftest import T20_SEED, T82_SEED
from flixpy import datasets as ds
from flixpy.errors import FlixpyError
from flixpy.programs import call_program
from flixpy.runner import Rebuilder

TEXT = T20_SEED.read_text()
VEHICLE = "flight vehicle 'Space-Plane Launch Vehicle at T=20 sec Design Model'"
LIMITS = "the largest magnitude an input value may have (docs/input_format.md, 'Limits')"
SIZE_LIMIT = ("is beyond the limit of 5000 inputs, states or outputs of one system "
              "(set FLIXPY_MAX_SIGNALS to allow more)")


def line_of(text, fragment):
    for i, line in enumerate(text.split("\n"), start=1):
        if fragment in line:
            return i
    raise AssertionError(fragment)


def replaced(old, new, text=TEXT):
    assert text.count(old) >= 1, old
    return text.replace(old, new, 1)


def error_of(capsys, tmp_path, text=None, data=None):
    """The one error line of ``flixpy run`` on the T20 file changed to ``text`` (or bytes ``data``)."""
    p = tmp_path / "Design_T20.Inp"
    if data is not None:
        p.write_bytes(data)
    else:
        p.write_text(text)
    (tmp_path / "Design_T20.Qdr").write_text((T20_SEED.parent / "Design_T20.Qdr").read_text())
    code, out, err = run_cli(capsys, "run", p)
    assert code == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    msgs = [l for l in err.splitlines() if l.startswith("flixpy: error: ")]
    assert len(msgs) == 1, err
    return msgs[0][len("flixpy: error: "):]


# --- item 6: magnitudes, where they enter -------------------------------------------------
def test_huge_aero_coefficient(capsys, tmp_path):
    # was: internal error: LinAlgError: SVD did not converge
    text = replaced(":  0.0034, -0.0063, 0.0, 0.0, 0.0, 0.0, 0.0",
                    ":  0.0034, -0.0063, 0.0, 0.0, 1.7976931348623157e308, 0.0, 0.0")
    n = line_of(text, "Pitch: {Cmo")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: {VEHICLE}: aero pitch coefficients: "
        f"Cm_q = 1.7976931348623157e308 is beyond ±1e+30, {LIMITS}")


def test_huge_velocity(capsys, tmp_path):
    # was: internal error: OverflowError (V0 ** 2)
    text = replaced(":  0.5, 157.0, 28.0, 1576.0", ":  0.5, 1e300, 28.0, 1576.0")
    n = line_of(text, "Vehicle Mach Number")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: {VEHICLE}: flight condition line: Vo = 1e300 is beyond ±1e+30, {LIMITS}")


def test_subnormal_number(capsys, tmp_path):
    text = replaced("58979.6, 32.17, 0.2089E+08", "58979.6, 1e-320, 0.2089E+08")
    n = line_of(text, "Vehicle Mass")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: {VEHICLE}: vehicle mass line: '1e-320' underflows a double "
        "(the smallest nonzero magnitude is 2.2e-308; write 0 for zero)")


def test_number_that_reads_as_zero(capsys, tmp_path):
    text = replaced("Gain= 1.0 theta-integrator", "Gain= 1.0e-400 theta-integrator")
    n = line_of(text, "Gain= 1.0e-400")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: interconnection 'Augmented Pitch Design Model': gain: '1.0e-400' "
        "underflows a double (the smallest nonzero magnitude is 2.2e-308; write 0 for zero)")


def test_large_transfer_function_coefficient_is_a_coefficient(capsys, t20_copy):
    # a coefficient may be a high power of a frequency: beyond 1e30 is fine when the block is
    t20_copy.write_text(t20_copy.read_text().replace("Numer  0.0  1.0\nDenom  1.0  0.0",
                                                     "Numer  0.0  2.4e30\nDenom  1.0  0.0"))
    code, out, err = run_cli(capsys, "run", t20_copy, "--dataset", "Integrator")
    assert code == 0, err
    import flixpy
    s = flixpy.open_systems(t20_copy.with_suffix(".h5")).system("Integrator")
    assert (s.A.tolist(), s.B.tolist(), s.C.tolist(), s.D.tolist()) == ([[0.0]], [[1.0]], [[2.4e30]], [[0.0]])


def t82_vehicle_rebuilder():
    from flixpy.model import SystemsFile
    rb = Rebuilder(T82_SEED, until="Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex",
                   retained=SystemsFile())
    return rb, rb.find(ds.FlightVehicle)


def test_magnitudes_of_a_dataset_made_in_python():
    # a sweep or dispersion changes datasets in Python, past the parser: the program checks too
    rb, vehicle = t82_vehicle_rebuilder()
    fast = dataclasses.replace(vehicle, velocity_ftps=1e300)
    with pytest.raises(FlixpyError) as info:
        rb.build(fast)
    assert str(info.value) == (
        f"Space_Plane_T82.Inp:{vehicle.value_lines['velocity_ftps']}: flight vehicle '{vehicle.title}': "
        f"velocity_ftps = 1e+300 is beyond ±1e+30, {LIMITS}")
    aero = dataclasses.replace(vehicle.aero, pitch={**vehicle.aero.pitch, "Cm_q": np.nan})
    with pytest.raises(FlixpyError) as info:
        rb.build(dataclasses.replace(vehicle, aero=aero))
    assert str(info.value) == (
        f"Space_Plane_T82.Inp:{vehicle.value_lines['aero.pitch']}: flight vehicle '{vehicle.title}': "
        f"aero.pitch['Cm_q'] = nan is beyond ±1e+30, {LIMITS}")


def test_products_that_overflow_are_refused_before_the_linear_algebra():
    # within the magnitudes, a tiny divisor: the gust angle (gust / V0) times q S b Cl_beta overflows
    rb, vehicle = t82_vehicle_rebuilder()
    with pytest.raises(FlixpyError) as info:
        rb.build(dataclasses.replace(vehicle, velocity_ftps=1e-300, qbar_psf=1e30))
    assert str(info.value) == (
        f"Space_Plane_T82.Inp:{vehicle.line}: flight vehicle '{vehicle.title}': the equation of "
        "'Roll Rate (p-body) (rad/sec)' overflows: its coefficients are products of the dataset's "
        "values beyond the range of a double (check the magnitudes of the values; "
        "docs/input_format.md, 'Limits')")


class _Ctx:
    def log(self, line):
        pass


@pytest.mark.parametrize("exc, what", [
    (np.linalg.LinAlgError("SVD did not converge"), "LinAlgError: SVD did not converge"),
    (OverflowError(34, "Numerical result out of range"),
     "OverflowError: (34, 'Numerical result out of range')"),
    (MemoryError(), "not enough memory"),
])
def test_numerical_failure_inside_a_program_is_located(exc, what):
    d = ds.TransferFunctions(title="Filter", file="f.Inp", line=7)

    def program(dataset, ctx):
        raise exc

    with pytest.raises(FlixpyError) as info:
        call_program(program, d, _Ctx())
    assert str(info.value) == (
        f"f.Inp:7: transfer functions 'Filter': the transfer functions program failed numerically "
        f"({what}): the dataset's values are beyond what double precision can compute with "
        "(check their magnitudes; docs/input_format.md, 'Limits')")


# --- item 7: an empty gain ------------------------------------------------------------------
def test_empty_gain(capsys, tmp_path):
    # was: VisitError ... 'NoneType' object has no attribute 'group', over three lines
    text = replaced("System Output 1 from Subsystem 1, Output 1, Gain= 1.0 theta",
                    "System Output 1 from Subsystem 1, Output 1, Gain= ")
    n = line_of(text, "System Output 1 from Subsystem 1, Output 1, Gain=")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: interconnection 'Augmented Pitch Design Model': gain: expected a number, found ''")


# --- item 8: sizes that cannot be meant, refused before allocating ---------------------------
def _peak_mib(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2 ** 20
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("n", [20000, 100000])
def test_huge_identity_via_matrix(capsys, tmp_path, n):
    # was: 3.2 GB and 9.6 s before a clean error (20000), MemoryError of 74 GiB (100000)
    text = replaced("Via Matrix +I11", f"Via Matrix +I{n}")
    line = line_of(text, f"Via Matrix +I{n}")
    got = []
    peak = _peak_mib(lambda: got.append(error_of(capsys, tmp_path, text)))
    assert got[0] == (
        f"Design_T20.Inp:{line}: interconnection 'Design Model with TVC': Via Matrix +I{n} is {n}x{n}: "
        f"it needs {n} system outputs and {n} subsystem 1 'Space-Plane Launch Vehicle at T=20 sec "
        "Design Model' outputs, but there are 11 system outputs and 11 subsystem 1 'Space-Plane "
        "Launch Vehicle at T=20 sec Design Model' outputs")
    assert peak < 100, f"{peak:.0f} MiB allocated"   # the identity (3.2 GB at 20000) is never made


def test_huge_wiring_index(capsys, tmp_path):
    # was: MemoryError (7 TiB)
    text = replaced("System Input 1 to Subsystem 1, Input 1, Gain= 1.0 Delta Command",
                    "System Input 999999999999 to Subsystem 1, Input 1, Gain= 1.0 Delta Command")
    n = line_of(text, "System Input 999999999999")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: interconnection 'Augmented Pitch Design Model': "
        f"System Input 999999999999 {SIZE_LIMIT}")


def test_huge_transfer_function_index(capsys, tmp_path):
    text = replaced("Block #, from Input #, Gain\n  1  1  1.00000", "Block #, from Input #, Gain\n  1  6000  1.00000")
    n = line_of(text, "  1  6000  1.00000")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: transfer functions 'Integrator': wiring line index 6000 {SIZE_LIMIT}")


def test_index_with_more_digits_than_any_size(capsys, tmp_path):
    digits = "9" * 5000               # Python refuses to convert more than 4300 digits
    text = replaced("Subsystem 1, Output 1 to Subsystem 2, Input 1, Gain= 1.0000 theta",
                    f"Subsystem 1, Output {digits} to Subsystem 2, Input 1, Gain= 1.0000 theta")
    n = line_of(text, "Subsystem 1, Output 999")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: interconnection 'Augmented Pitch Design Model': Output: "
        f"'{'9' * 37}...' has more than 18 digits, more than any count or index can be")


def many_blocks(k):
    """The T20 file with the Integrator made of k integrator blocks in a chain."""
    blocks = "".join(f"TF. Block # {i} (1/s)   Order of Numer, Denom=  0  1\nNumer  0.0  1.0\nDenom  1.0  0.0\n"
                     for i in range(1, k + 1))
    wiring = "".join(f"  {i + 1}  {i}  1.0\n" for i in range(1, k))
    old = TEXT[TEXT.index("TF. Block # 1 (1/s)"):TEXT.index("Outpt #, from Block #, Gain")]
    new = (blocks + "Block #, from Input #, Gain\n  1  1  1.00000\n"
           + ("Block #, from Block #, Gain\n" + wiring if wiring else ""))
    return TEXT.replace(old, new, 1)


def test_block_count_beyond_the_limit(capsys, tmp_path, monkeypatch):
    # the 300k-block transfer function (671 GiB) in small: the limit is configurable
    monkeypatch.setenv("FLIXPY_MAX_SIGNALS", "13")       # the T20 vehicle has 13 inputs
    text = many_blocks(14)
    n = line_of(text, "TF. Block # 14 ")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: transfer functions 'Integrator': block number 14 is beyond the limit "
        "of 13 inputs, states or outputs of one system (set FLIXPY_MAX_SIGNALS to allow more)")


def test_limit_is_configurable(capsys, t20_copy, monkeypatch):
    t20_copy.write_text(many_blocks(14))
    monkeypatch.setenv("FLIXPY_MAX_SIGNALS", "14")
    code, out, err = run_cli(capsys, "run", t20_copy, "--dataset", "Integrator")
    assert code == 0, err
    import flixpy
    assert flixpy.open_systems(t20_copy.with_suffix(".h5")).system("Integrator").n_states == 14


@pytest.mark.parametrize("value", ["abc", "0", "-5", "1" * 30])
def test_limit_setting_that_is_not_a_size(capsys, t20_copy, monkeypatch, value):
    monkeypatch.setenv("FLIXPY_MAX_SIGNALS", value)
    code, out, err = run_cli(capsys, "run", t20_copy)
    assert code == 1
    assert err.splitlines()[-2:-1] == [
        f"flixpy: error: FLIXPY_MAX_SIGNALS={value[:40]!r}: expected a whole number >= 1"]


# --- item 9: a dataset without its title ----------------------------------------------------
def test_comment_where_the_title_goes(capsys, tmp_path):
    # was: "line 2: expected the dataset title ..." without the file or the dataset kind
    text = replaced("Batch for Space-Plane Control Design at T=20 sec\n", "")
    assert error_of(capsys, tmp_path, text) == (
        "Design_T20.Inp:2: expected the title of the batch dataset on the line after its header "
        "(line 1), found the comment '! This batch set creates Pitch and La...'")


def test_dataset_without_a_title(capsys, tmp_path):
    text = TEXT + "SYSTEM OF TRANSFER FUNCTIONS ...\n"
    n = len(TEXT.split("\n"))
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: the transfer functions dataset ends before its title line")


# --- item 15: control characters, and vehicle errors at their value's line -------------------
@pytest.mark.parametrize("char, shown", [
    ("\u2028", "line separator U+2028"),
    ("\u2029", "paragraph separator U+2029"),
    ("\x85", "control character U+0085"),
    ("\x7f", "control character U+007F"),
    ("\x07", "control character U+0007"),
    ("\u202e", "invisible formatting character U+202E (RIGHT-TO-LEFT OVERRIDE)"),
    ("\u200b", "invisible formatting character U+200B (ZERO WIDTH SPACE)"),
])
def test_control_character_is_named_not_echoed(capsys, tmp_path, char, shown):
    text = replaced("Title 2 Integrator", f"Title 2 Integ{char}rator")
    n = line_of(text, "Title 2 Integ")
    msg = error_of(capsys, tmp_path, data=text.encode("utf-8"))
    assert msg == f"Design_T20.Inp:{n}: this does not look like a text input file: {shown} at column 14"
    assert char not in msg


def test_dos_end_of_file_mark_is_dropped(capsys, t20_copy):
    t20_copy.write_bytes(t20_copy.read_bytes() + b"\x1a")
    code, out, err = run_cli(capsys, "run", t20_copy)
    assert code == 0, err


def test_inertia_error_at_the_inertia_line(capsys, tmp_path):
    text = replaced(":  0.392E+7, 0.7976E+8, 0.79E+8, 0.0, 0.0, 0.0", ":  -0.392E+7, 0.7976E+8, 0.79E+8, 0.0, 0.0, 0.0")
    n = line_of(text, "Moments and products of Inertias")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: {VEHICLE}: the inertia matrix is not positive definite "
        "(Ixx, Iyy, Izz, Ixy, Ixz, Iyz = -3.92e+06, 7.976e+07, 7.9e+07, 0, 0, 0)")


def test_velocity_error_at_the_velocity_line(capsys, tmp_path):
    text = replaced(":  0.5, 157.0, 28.0, 1576.0", ":  0.5, 0.0, 28.0, 1576.0")
    n = line_of(text, "Vehicle Mach Number")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: {VEHICLE}: trim velocity must be positive (alpha, beta and aero terms "
        "divide by V0), got 0.0 ft/s")


def test_gravity_error_at_the_gravity_line(capsys, tmp_path):
    # T82 has slosh modes, whose frequencies are given at 1 g; was: internal error: ValueError
    text = T82_SEED.read_text()
    old = text[text.index("Vehicle Mass"):].split("\n", 1)[0]
    mass, g, re_ = old.rsplit(":", 1)[1].split(",")
    text = text.replace(old, old.rsplit(":", 1)[0] + f":  {mass.strip()}, -32.17, {re_.strip()}", 1)
    n = line_of(text, "Vehicle Mass")
    p = tmp_path / "Space_Plane_T82.Inp"
    p.write_text(text)
    code, out, err = run_cli(capsys, "run", p)
    assert code == 1
    title = next(l for l in text.split("\n")[n - 12:n] if "with Slosh and Flex" in l)
    assert err.splitlines()[-2] == (
        f"flixpy: error: Space_Plane_T82.Inp:{n}: flight vehicle '{title.strip()}': gravity g must be "
        "positive to scale the slosh frequencies (given at 1 g), got -32.17")


def test_control_character_from_the_command_line_is_escaped(capsys, t20_copy):
    code, out, err = run_cli(capsys, "run", t20_copy, "--dataset", "Integ\x07rator\u202e")
    assert code == 1
    assert err.split("\n")[-3] == (
        "flixpy: error: Design_T20.Inp: no dataset titled 'Integ\\x07rator\\u202e' "
        "(did you mean 'Integrator'?)")


def test_line_longer_than_any_input_line(capsys, tmp_path):
    text = replaced("Title 2 Integrator", "Title 2 Integrator" + " " * 10000 + "x")
    n = line_of(text, "Title 2 Integrator")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: a line of 10019 characters: no input line is longer than 10000")


def test_direction_listed_twice_at_its_line(capsys, tmp_path):
    # was located at the flight vehicle's header
    text = replaced("R-dot Yaw Acceleration About Z Axis", "P-dot Yaw Acceleration About Z Axis")
    n = line_of(text, "P-dot Yaw Acceleration")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: mixing logic 'Mixing Logic for the Space-Plane at T=20 sec': "
        "control direction P-dot is listed twice")


def test_identity_with_more_digits_than_any_size(capsys, tmp_path):
    text = replaced("Via Matrix +I11", "Via Matrix +I" + "9" * 5000)
    line = line_of(text, "Via Matrix +I999")
    n = "9" * 17 + "..."
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{line}: interconnection 'Design Model with TVC': Via Matrix +I{'9' * 20}... is "
        f"{n}x{n}: it needs {n} system outputs and {n} subsystem 1 'Space-Plane Launch Vehicle at T=20 sec "
        "Design Model' outputs, but there are 11 system outputs and 11 subsystem 1 'Space-Plane Launch "
        "Vehicle at T=20 sec Design Model' outputs")


def test_euler_kinematics_singular_at_the_attitude_line(capsys, tmp_path):
    # was: internal error: ValueError from physics.rigid
    text = replaced("Body Axes Output, Attitude=Rate Integral", "Body Axes Output, Attitude=Euler Angles")
    text = replaced(":  0.0, 89.8, 0.0, 0.0, 0.0, 0.0", ":  0.0, 90.0, 0.0, 0.0, 0.0, 0.0", text)
    n = line_of(text, "Vehicle Attitude Euler Angles")
    assert error_of(capsys, tmp_path, text) == (
        f"Design_T20.Inp:{n}: {VEHICLE}: Euler-angle kinematics are singular at theta0 = ±90 deg "
        "(Attitude=Euler Angles; the pitch attitude Thet_o is 90 deg)")
