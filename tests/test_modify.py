"""Tests of flixpy.programs.modify (CREATE A NEW SYSTEM FROM AN OLD SYSTEM)."""

import numpy as np
import pytest

from flixpy.datasets import Ref, SystemModification
from flixpy.errors import FlixpyError
from flixpy.model import System
from flixpy.programs.modify import modify


def old_system():
    rng = np.random.default_rng(1)
    n, m, p = 8, 3, 9
    return System("Design Model with TVC", rng.normal(size=(n, n)), rng.normal(size=(n, m)),
                  rng.normal(size=(p, n)), rng.normal(size=(p, m)),
                  inputs=[f"u{i}" for i in range(1, m + 1)],
                  states=[f"x{i}" for i in range(1, n + 1)],
                  outputs=[f"y{i}" for i in range(1, p + 1)],
                  source="vehicle", comments=["old comment"])


def dataset(**kw):
    d = dict(title="Pitch Design Model", file="Design_T20.Inp", line=129,
             old=Ref("Design Model with TVC", 131),
             operation="TRUNCATE OR REORDER THE SYSTEM INPUTS, STATES, AND OUTPUTS",
             inputs=[2], states=[3, 4, 7], outputs=[3, 4, 7],
             inputs_line=134, states_line=135, outputs_line=136,
             comments=[" The 3-state pitch rigid body system"])
    d.update(kw)
    return SystemModification(**d)


def test_pitch_extraction():
    old = old_system()
    new = modify(dataset(), old)
    s, i, o = [2, 3, 6], [1], [2, 3, 6]
    np.testing.assert_array_equal(new.A, old.A[np.ix_(s, s)])
    np.testing.assert_array_equal(new.B, old.B[np.ix_(s, i)])
    np.testing.assert_array_equal(new.C, old.C[np.ix_(o, s)])
    np.testing.assert_array_equal(new.D, old.D[np.ix_(o, i)])
    assert new.inputs == ["u2"] and new.states == ["x3", "x4", "x7"]
    assert new.outputs == ["y3", "y4", "y7"]
    assert new.title == "Pitch Design Model"
    assert new.comments == [" The 3-state pitch rigid body system"]
    assert "Design Model with TVC" in new.source


def test_reorder_and_keep_all():
    old = old_system()
    new = modify(dataset(inputs=None, states=[8, 1, 2], outputs=None, comments=[]), old)
    assert new.inputs == old.inputs and new.outputs == old.outputs
    assert new.states == ["x8", "x1", "x2"]
    np.testing.assert_array_equal(new.A, old.A[np.ix_([7, 0, 1], [7, 0, 1])])
    np.testing.assert_array_equal(new.D, old.D)
    assert new.comments == ["old comment"]


def test_keep_everything_is_identity():
    old = old_system()
    new = modify(dataset(inputs=None, states=None, outputs=None, title=old.title), old)
    assert new.equals(old)


@pytest.mark.parametrize("kw, line, text", [
    (dict(inputs=[4]), 134, "Extract Inputs: input 4 out of range 1..3"),
    (dict(states=[3, 0]), 135, "Extract States: state 0 out of range 1..8"),
    (dict(outputs=[3, 10]), 136, "Extract Outputs: output 10 out of range 1..9"),
    (dict(states=[3, 3]), 135, "listed more than once"),
    (dict(outputs=[]), 136, "empty"),
    (dict(operation="ADD A DELAY"), 129, "not supported"),
])
def test_errors(kw, line, text):
    with pytest.raises(FlixpyError) as e:
        modify(dataset(**kw), old_system())
    assert e.value.line == line
    assert text in str(e.value)
    assert str(e.value).startswith(
        f"Design_T20.Inp:{line}: system modification 'Pitch Design Model': ")
