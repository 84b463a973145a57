"""spectrum() made cheap (issue 24's margins call it several times per case):
the T82 loop matrices (six identical engines and actuators: clusters of
repeated, non-defective eigenvalues) are decided from the eigenvectors alone,
with no Schur form, and the decisions are those of the pseudospectral machinery.
"""

import numpy as np
import pytest
import scipy.linalg

import flixpy.spectrum as S
from conftest import T82_INP

OPEN = "Open-Loop System at T=82 sec"


@pytest.fixture(scope="module")
def t82(tmp_path_factory):
    """[(name, matrix)]: every system's A of the T82 run and the three loops'
    L.A and L.A - L.B L.C."""
    import shutil

    import flixpy
    from flixpy.analysis.loops import loop_transfer
    from flixpy.runner import run_file

    d = tmp_path_factory.mktemp("t82")
    inp = d / T82_INP.name
    shutil.copy(T82_INP, inp)
    run_file(inp, log=lambda m: None)
    f = flixpy.open_systems(inp.with_suffix(".h5"))
    out = [(t, np.asarray(f.system(t).A, dtype=float)) for t in f.titles]
    ol = f.system(OPEN)
    for loop in (1, 2, 3):
        L = loop_transfer(ol, loop)
        out += [(f"loop {loop} L.A", np.asarray(L.A)), (f"loop {loop} L.A-BC", np.asarray(L.A - L.B @ L.C))]
    return out


def loops(t82):
    return [(name, M) for name, M in t82 if name.startswith("loop")]


def test_t82_loops_need_no_schur_form(t82, monkeypatch):
    """Their clusters are decided by the eigenvectors' first-order bound: a
    Schur form (the old code computed one per matrix) is never formed."""
    def no_schur(*args, **kwargs):
        raise AssertionError("a Schur form was computed")

    monkeypatch.setattr(scipy.linalg, "schur", no_schur)
    for name, M in loops(t82):
        sp = S.spectrum(M, vectors=False)
        assert sp.n_axis == 0 and sp.n_origin == 0, name


def test_kinds_are_those_of_the_full_machinery(t82, monkeypatch):
    """The cheap certificates change radii, never kinds: with both cheap paths
    disabled (every cluster through the pseudospectral circles) the kinds of
    every T82 system and loop are the same."""
    fast = {name: S.spectrum(M, vectors=False) for name, M in t82}
    full_cluster = S._cluster_radius
    monkeypatch.setattr(S, "_semisimple_radius", lambda *a, **k: None)
    monkeypatch.setattr(S, "_cluster_radius",
                        lambda schur, members, lam, eta, accept=None:
                        full_cluster(schur, members, lam, eta))
    for name, M in t82:
        slow = S.spectrum(M, vectors=False)
        np.testing.assert_array_equal(fast[name].kind, slow.kind, err_msg=name)
        np.testing.assert_array_equal(fast[name].eigenvalues, slow.eigenvalues, err_msg=name)


def test_far_from_the_axis_the_kind_is_the_side(t82):
    """Independent of the bounds: an eigenvalue whose real part is beyond 1e-4
    (the radii of those are below 1e-5) is stable or unstable by its sign."""
    for name, M in t82:
        lam = np.linalg.eigvals(M)
        sp = S.spectrum(M, vectors=False)
        far = np.abs(sp.eigenvalues.real) > 1e-4
        want = np.where(sp.eigenvalues.real[far] > 0, "unstable", "stable")
        np.testing.assert_array_equal(sp.kind[far], want, err_msg=name)
        assert np.sum(lam.real > 1e-4) == sp.n_unstable, name
        assert sp.radius[far].max() < 1e-5, name


def test_radii_hold_under_backward_errors(t82):
    """Every eigenvalue of ``Ab + E``, ``|E|_F = 2 eps |Ab|_F`` in random
    directions, lies in a disk of the computed eigenvalues' radii."""
    rng = np.random.default_rng(7)
    for name, M in loops(t82):
        Ab, _ = S.balance(M)
        sp = S.spectrum(M, vectors=False)
        eta = S.BACKWARD_ERROR * np.finfo(float).eps * np.linalg.norm(Ab, "fro")
        for _ in range(3):
            E = rng.standard_normal(Ab.shape)
            mu = np.linalg.eigvals(Ab + E * (eta / np.linalg.norm(E, "fro")))
            excess = (np.abs(mu[:, None] - sp.eigenvalues[None, :]) - sp.radius[None, :]).min(axis=1)
            assert np.all(excess <= 0.0), name


def _first_order(A):
    Ab, _ = S.balance(A)
    lam, yl, xr, kappa = S._eig(Ab)
    return lam, yl, xr, kappa, S.TOL_FACTOR * np.finfo(float).eps * np.linalg.norm(Ab, "fro")


def test_semisimple_radius_of_one_eigenvalue_is_its_first_order_bound():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6))
    lam, yl, xr, kappa, fo = _first_order(A)
    for i in range(6):
        assert S._semisimple_radius(xr, yl, np.array([i]), fo) == pytest.approx(kappa[i] * fo, rel=1e-10)


def test_semisimple_radius_refuses_a_defective_cluster():
    """A Jordan block's computed eigenvectors are nearly parallel: no
    first-order bound from them; a repeated non-defective eigenvalue gets one
    (here ``kappa_c = 1``: orthonormal eigenvectors of a symmetric matrix)."""
    J = np.diag([-1.0] * 3) + np.diag([1.0, 1.0], 1)
    A = scipy.linalg.block_diag(J, np.diag([-1.0, -1.0, -1.0]), [[-5.0]])
    lam, yl, xr, kappa, fo = _first_order(A)
    near = np.flatnonzero(np.abs(lam + 1.0) < 1e-3)
    block = near[np.abs(xr[:3, near]).sum(axis=0) > 0.5]        # the Jordan block's copies
    assert block.size == 3
    assert S._semisimple_radius(xr, yl, block, fo) is None
    diag = near[np.abs(xr[3:6, near]).sum(axis=0) > 0.5]
    assert S._semisimple_radius(xr, yl, diag, fo) == pytest.approx(fo, rel=1e-9)
