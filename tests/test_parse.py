"""Every dataset kind of the example parses into its typed object, and the
lexical variations real files contain are tolerated."""

import pytest

from flixpy import datasets as ds
from flixpy.inp import parse_file, parse_text

from conftest import T20_SEED as T20_INP, T82_SEED as T82_INP


@pytest.fixture(scope="module")
def t20():
    return parse_file(T20_INP)


@pytest.fixture(scope="module")
def t82():
    return parse_file(T82_INP)


def test_t20_dataset_kinds_and_titles(t20):
    kinds = [d.KIND for d in t20.datasets]
    assert kinds.count("batch") == 1
    assert kinds.count("interconnection") == 3
    assert kinds.count("Matlab conversion") == 5
    assert t20.find(ds.LQRDesign, "Pitch LQR Control Design") is not None
    assert t20.find("system modification", "Lateral Design Model").old.text == "Design Model with TVC"


def test_t82_every_kind_present(t82):
    kinds = {type(d) for d in t82.datasets}
    assert kinds == {ds.Batch, ds.HydraulicActuatorB, ds.Interconnection, ds.TransferFunctions,
                     ds.FlightVehicle, ds.MixingLogic, ds.ModalData, ds.MatlabConversion}


def test_batch_steps(t20):
    b = t20.batches[0]
    assert [s.title for s in b.retained] == [
        "Pitch State Weight Matrix Qc (4x4)", "Pitch Control Weight Matrix Rc",
        "Lateral State Weight Matrix Qc (6x6)", "Lateral Control Weight Matrix Rc (2x2)"]
    kinds = [s.kind for s in b.steps if s.kind != "retain"]
    assert kinds[:4] == ["flight vehicle", "mixing logic", "interconnection", "transfer functions"]
    assert kinds.count("Matlab conversion") == 5
    assert b.steps[4].line == 11          # "Flight Vehicle : ..." is line 11 of the file


def test_vehicle_fields_t20(t20):
    v = t20.find(ds.FlightVehicle, "Space-Plane Launch Vehicle at T=20 sec Design Model")
    assert v.mass_slug == 58979.6 and v.earth_radius_ft == 0.2089e8
    assert v.inertia_slugft2[1] == 0.7976e8
    assert v.cg_ft.tolist() == [-137.0, 0.0, 0.22]
    assert (v.velocity_ftps, v.qbar_psf) == (157.0, 28.0)
    assert v.euler_deg[1] == 89.8 and v.alpha_deg == 0.64
    assert v.attitude == "rate integral" and v.axes == "body"
    assert v.disturbance.kind == "gust" and v.disturbance.azimuth_deg == 45.0
    assert v.aero["Cz_alf"] == -0.0547 and v.aero["Cm_alfa"] == -0.0063 and v.aero["Cn_beta"] == 8.552e-4
    assert not v.twd and len(v.engines) == 6
    e = v.engines[1]
    assert (e.name, e.type, e.thrust_nominal_lb) == ("TVC Right", "Gimbaling", 408755.0)
    assert e.gimbal_ft.tolist() == [-173.5, 10.833, 0.0]
    assert v.gyros == [] and v.slosh == [] and v.n_bending == 0 and v.modal_title is None


def test_vehicle_fields_t82(t82):
    v = next(d for d in t82.datasets if isinstance(d, ds.FlightVehicle))
    assert v.twd and len(v.comments) == 5
    assert [(g.axis, g.kind) for g in v.gyros] == [("Roll", "Rate"), ("Pitch", "Rate"), ("Yaw", "Rate")]
    assert [(a.axis, a.kind) for a in v.accelerometers] == [("Y", "Acceleration"), ("Z", "Acceleration")]
    assert len(v.vanes) == 1
    lox, lh2 = v.slosh
    assert (lox.name, lox.mass_slug, lox.freq_y_1g_rps, lox.damping_z) == ("LOX", 12200.0, 2.1, 0.01)
    assert (lh2.name, lh2.mass_slug, lh2.freq_z_1g_rps) == ("LH2", 825.0, 2.4)
    assert v.n_bending == 5 and v.modal_title.text == "Space-Plane Launch Vehicle Pitch Flex Modes"


def test_modal_data(t82):
    m = t82.find(ds.ModalData, "Space-Plane Launch Vehicle Pitch Flex Modes")
    assert [mode.freq_rps for mode in m.modes] == [12.6, 21.4, 30.5, 47.0, 62.0]
    assert len(m.modes[0].shapes) == 14
    assert m.modes[0].shapes["TVC Engine No: 1"][2] == 0.83223
    assert m.modes[4].shapes["Slosh LH2"][4] == -0.029881


def test_actuator(t82):
    a = t82.find(ds.HydraulicActuatorB, "TVC Actuator")
    assert (a.Kav, a.Kact, a.Kt, a.R, a.Ie, a.Be) == (1.5, 90.0, 0.35e7, 2.48, 690.0, 16500.0)
    assert (a.Kb, a.Kl, a.Tc, a.Kdpf, a.Kfb, a.compensator_order) == (27160.0, 0.35e7, 0.1266, 0.2e-6, 0.403, 0)


def test_transfer_functions(t82, t20):
    g = t82.find(ds.TransferFunctions, "Wind Gust Shaping")
    assert g.domain == "Continuous"
    assert g.blocks[0].numerator == [0.0, 0.0, 0.36] and g.blocks[0].denominator == [1.0, 0.6, 0.36]
    assert [(x.to, x.source, x.gain) for x in g.from_inputs] == [(1, 1, 1.0)]
    fcs = t82.find(ds.TransferFunctions, "Flight Control System at T=82 sec")
    assert len(fcs.blocks) == 7 and len(fcs.input_labels) == 8 and len(fcs.output_labels) == 3
    assert (fcs.from_inputs[1].to, fcs.from_inputs[1].source, fcs.from_inputs[1].gain) == (2, 2, -0.073)
    assert [(x.to, x.source) for x in fcs.from_blocks] == [(2, 1), (3, 2), (6, 5), (7, 6)]
    integ = t20.find(ds.TransferFunctions, "Integrator")
    assert integ.blocks[0].comment == "(1/s)"


def test_system_modification(t20):
    m = t20.find(ds.SystemModification, "Pitch Design Model")
    assert (m.inputs, m.states, m.outputs) == ([2], [3, 4, 7], [3, 4, 7])
    assert m.comments == ["The 3-state pitch rigid body system is extracted from the coupled RB system above"]


def test_interconnection(t82, t20):
    aug = t20.find(ds.Interconnection, "Augmented Pitch Design Model")
    assert [r.text for r in aug.subsystems] == ["Pitch Design Model", "Integrator"]
    assert aug.n_inputs == 1 and aug.n_outputs == 4
    kinds = [(s.kind, s.subsystem, s.to_subsystem) for s in aug.sections]
    assert kinds == [("inputs", 1, None), ("outputs", 1, None), ("outputs", 2, None), ("link", 1, 2)]
    assert aug.sections[1].connections[1].source == 2 and aug.sections[1].connections[1].dest == 2
    cl = t82.find(ds.Interconnection, "Closed-Loop Simulation System at T=82 sec")
    assert cl.sections[0].via.text == "I3" and cl.sections[0].via_sign == -1.0
    link = [s for s in cl.sections if s.kind == "link" and s.subsystem == 1][0]
    assert link.connections[6].gain == -0.008 and link.connections[6].source == 16
    plant = t82.find(ds.Interconnection, "Plant Model at T=82 sec, Vehicle/ Actuators")
    assert [r.text for r in plant.subsystems].count("System of Six TVC Actuators") == 2


def test_lqr(t20):
    q = t20.find(ds.LQRDesign, "Pitch LQR Control Design")
    assert q.plant.text == "Augmented Pitch Design Model"
    assert (q.q_name.text, q.q_title) == ("Qc4", "Pitch State Weight Matrix Qc (4x4)")
    assert (q.r_name.text, q.r_title) == ("Rc", "Pitch Control Weight Matrix Rc")
    assert (q.gain_name, q.gain_title) == ("Kq_t20", "Pitch LQR State-Feedback Controller")
    assert "Laub" in q.method and q.criterion.endswith("Matrix C")


def test_mixing_and_conversion(t82):
    mx = t82.find(ds.MixingLogic, "Mixing Logic for the Space-Plane Launch Vehicle at T=82 sec")
    assert mx.matrix_name == "TVC"
    assert mx.vehicle.text == "Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex"
    assert [c for c, _ in mx.directions] == ["P-dot", "Q-dot", "R-dot"]
    conv = [d for d in t82.datasets if isinstance(d, ds.MatlabConversion)]
    assert conv[0].what == "System" and conv[0].filename == "actuator.m"
    tvc = [c for c in conv if c.what == "Matrix"][0]
    assert tvc.matrix_name == "TVC" and tvc.filename == ""


# --- lexical tolerance ------------------------------------------------------------
SMALL = """BATCH MODE INSTRUCTIONS ..............
A Batch
! comment
Transf-Function : Lag
SYSTEM OF TRANSFER FUNCTIONS ...
Lag
! a first-order lag
Continuous
TF. Block # 1  2/(s+3)      Order of Numer, Denom=  0  1
Numer  0.0  {num}
Denom  1.0  {den}
Block #, from Input #, Gain
  1  1  1.00000
Outpt #, from Block #, Gain
  1,1,{gain}
"""


@pytest.mark.parametrize("num,den,gain,value", [
    ("2.0", "3.0", "1.0", (2.0, 3.0, 1.0)),
    ("0.2D+01", "3.", ".5", (2.0, 3.0, 0.5)),
    ("2E0", "0.3e+1", "+1", (2.0, 3.0, 1.0)),
])
def test_fortran_numbers(num, den, gain, value):
    inp = parse_text(SMALL.format(num=num, den=den, gain=gain), "small.Inp")
    tf = inp.find(ds.TransferFunctions, "Lag")
    assert (tf.blocks[0].numerator[1], tf.blocks[0].denominator[1], tf.to_outputs[0].gain) == value


def test_crlf_tabs_trailing_blanks_blank_lines():
    text = SMALL.format(num="2.0", den="3.0", gain="1.0")
    messy = "\r\n".join(line.replace("  ", "\t") + "   " for line in text.split("\n"))
    messy = messy.replace("Continuous", "\r\nContinuous")     # an extra blank line
    a = parse_text(text, "a.Inp").find(ds.TransferFunctions, "Lag")
    b = parse_text(messy, "b.Inp").find(ds.TransferFunctions, "Lag")
    strip = lambda items: [{k: v for k, v in vars(x).items() if k != "line"} for x in items]
    for part in ("blocks", "from_inputs", "to_outputs"):
        assert strip(getattr(a, part)) == strip(getattr(b, part))
    assert b.blocks[0].line == a.blocks[0].line + 1     # the extra blank line counts
    assert b.comments == ["a first-order lag"]


def test_header_dots_any_length_and_title_whitespace():
    text = SMALL.format(num="2.0", den="3.0", gain="1.0").replace(
        "SYSTEM OF TRANSFER FUNCTIONS ...", "SYSTEM OF TRANSFER FUNCTIONS.................").replace(
        "\nLag\n! a", "\n  Lag   \n! a")
    inp = parse_text(text, "c.Inp")
    assert inp.find("transfer functions", "Lag") is not None
    assert inp.batches[0].steps[0].kind == "transfer functions"


def test_line_numbers_in_tokens(t20):
    d = t20.find(ds.Interconnection, "Design Model with TVC")
    assert d.sections[0].via.text == "TVC"
    assert T20_INP.read_text().split("\n")[d.sections[0].via.line - 1].startswith("Via Matrix +TVC")
