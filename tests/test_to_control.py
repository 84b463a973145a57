"""System.to_control / System.from_control on every system of the example.

The fourteen reference systems files (examples/Space_Plane/reference, which
tests/test_reference_outputs.py keeps equal to what the fourteen runs write)
hold 112 systems.  Each must convert; python-control itself is the judge of
the names: it must accept them, find every signal by its name
(``find_input`` etc.) and resolve ``"system.signal"`` specs in
``control.interconnect`` to the same system.  The round trip is exact.
"""

from __future__ import annotations

import numpy as np
import pytest

import control
from flixpy import FlixpyError, System
from flixpy.model import control_name, control_names
from flixpy.systems_file import load
from reference_outputs import REFERENCE

FILES = sorted(REFERENCE.glob("*.Qdr"))


def example_systems():
    return [(p.name, s) for p in FILES for s in load(p).systems.values()]


@pytest.fixture(scope="module")
def systems():
    out = example_systems()
    assert len(FILES) == 14
    return out


def test_every_example_system_converts(systems):
    assert len(systems) == 112       # 7 x 7 design + 7 x 9 analysis systems
    for fname, s in systems:
        where = f"{fname}: {s.title}"
        c = s.to_control()
        assert isinstance(c, control.StateSpace) and c.dt == 0, where
        for X in "ABCD":   # unchanged, bit for bit
            assert getattr(c, X).tobytes() == getattr(s, X).tobytes(), (where, X)
        for labels, names, find in ((s.inputs, c.input_labels, c.find_input),
                                    (s.states, c.state_labels, c.find_state),
                                    (s.outputs, c.output_labels, c.find_output)):
            assert len(names) == len(labels) == len(set(names)), where
            assert [find(n) for n in names] == list(range(len(names))), where
        assert c.flixpy_labels == {"title": s.title, "inputs": s.inputs, "states": s.states,
                                   "outputs": s.outputs}
        # python-control's own spec parser resolves every "system.signal"
        ic = control.interconnect([c], inplist=[f"{c.name}.{n}" for n in c.input_labels],
                                  outlist=[f"{c.name}.{n}" for n in c.output_labels])
        for X in "ABCD":   # interconnect adds B 0 C: equal up to rounding
            ref = getattr(s, X)
            np.testing.assert_allclose(getattr(ic, X), ref, rtol=0,
                                       atol=1e-15 * max(1.0, np.abs(ref).max()),
                                       err_msg=f"{where} {X}")
        back = System.from_control(c)
        assert back.title == s.title and back.equals(s), where
        for X in "ABCD":
            assert getattr(back, X).tobytes() == getattr(s, X).tobytes(), (where, X)


def test_example_names_stay_readable(systems):
    """Names are the labels, except for the dots python-control refuses."""
    changed = {}
    for _, s in systems:
        c = s.to_control()
        for labels, names in ((s.inputs, c.input_labels), (s.states, c.state_labels),
                              (s.outputs, c.output_labels)):
            for lab, name in zip(labels, names):
                if lab != name:
                    changed[lab] = name
                    assert "." in lab and "." not in name
                    assert name == " ".join(lab.replace(".", " ").split())
    assert changed["Accelerom # 1, (along Y), (ft/sec^2) Translat. Accelerat."] == \
        "Accelerom # 1, (along Y), (ft/sec^2) Translat Accelerat"
    assert changed["Engine # 1 accelerat. (rad/sec^2)"] == "Engine # 1 accelerat (rad/sec^2)"
    assert len(changed) == 8


@pytest.mark.parametrize("label,name", [
    ("Accelerom # 1, (along Y), (ft/sec^2) Translat. Accelerat.",
     "Accelerom # 1, (along Y), (ft/sec^2) Translat Accelerat"),
    ("Station 1.5 (ft)", "Station 1p5 (ft)"),
    ("e.g. a . b", "eg a b"),
    ("-Z accel", "minus Z accel"),
    ("x[0:2]", "x[0_2]"),
    ("  two\tblanks\n here ", "two blanks here"),
    ("...", ""),
])
def test_name_rule(label, name):
    assert control_name(label) == name


def test_hostile_labels_are_accepted_by_python_control():
    labels = ["a", "a", "a #2", ".", "", "-", "x[0:2]", "x[0]", "x[1]", "v.1", "v1", "-b.c"]
    names = control_names(labels, "u")
    assert len(set(names)) == len(labels)
    assert names[:3] == ["a", "a #3", "a #2"] and names[3] == "u[3]" and names[4] == "u[4]"
    s = System("T=82.5 s. case", -np.eye(1), np.ones((1, len(labels))), np.ones((1, 1)),
               np.zeros((1, len(labels))), inputs=labels)
    c = s.to_control()
    assert c.name == "T=82p5 s case"
    assert [c.find_input(n) for n in c.input_labels] == list(range(len(labels)))
    ic = control.interconnect([c], inplist=[f"{c.name}.{n}" for n in c.input_labels],
                              outlist=[f"{c.name}.{c.output_labels[0]}"])
    np.testing.assert_array_equal(ic.B, s.B)
    assert System.from_control(c).inputs == labels


def test_from_plain_python_control_systems():
    G = control.tf([2.0], [1.0, 3.0, 2.0])
    s = System.from_control(G, title="G")
    assert s.title == "G" and s.n_states == 2 and s.n_inputs == s.n_outputs == 1
    w = np.array([0.1, 1.0, 10.0])
    # B as a stack of matrices: numpy < 2 reads a 2-D right-hand side of a 3-D solve as vectors
    X = np.linalg.solve(1j * w[:, None, None] * np.eye(2) - s.A, np.broadcast_to(s.B, (w.size, 2, 1)))
    h = (s.C @ X + s.D)[:, 0, 0]
    np.testing.assert_allclose(h, 2.0 / ((1j * w) ** 2 + 3j * w + 2.0), rtol=1e-12)
    ss = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs="f", outputs="z",
                    states="q", name="lag")
    s = System.from_control(ss)
    assert (s.title, s.inputs, s.states, s.outputs) == ("lag", ["f"], ["q"], ["z"])
    assert System.from_control(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])).title == ""
    with pytest.raises(FlixpyError, match="discrete-time"):
        System.from_control(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1))
    with pytest.raises(FlixpyError, match="cannot make a state-space system"):
        System.from_control("not a system")
