"""Clusters of eigenvalues classified by their own perturbation bound (issue 23, item 1).

Every matrix is a real Jordan block of known eigenvalue ``mu`` and size k
(for ``mu = +-1e3 j`` the real block-Jordan form with 2x2 rotation blocks),
scaled by ``s`` (its eigenvalue ``s mu``, its coupling ``s``) and mixed by a
seeded random similarity of condition 10..100, alone or inside a
block-diagonal matrix with well-separated eigenvalues.  The truth is known by
construction; the checks are the bound's two claims:

* it holds: the true eigenvalue lies in a disk ``|z - l_i| <= r_i`` of the
  computed spectrum, in a connected union of disks holding at least as many
  computed eigenvalues as its multiplicity;
* the decision follows it: a union of disks off the imaginary axis is
  classified by the side the true eigenvalue is on; one that reaches the axis
  is undecided (``"axis"`` or ``"origin"``), never stable or unstable.
"""

import re

import numpy as np
import pytest
import scipy.linalg

from flixpy import System
from flixpy.analysis.damp import damp, damp_table
from flixpy.spectrum import spectrum

EIGENVALUES = (1.0, -1.0, 1e-2, -1e-2, 0.0, 1e3j)
SIZES = (1, 2, 3, 4, 5, 6)
SCALES = (1e-4, 1e-2, 1.0, 1e2, 1e4)
#: well-separated eigenvalues (times s) the blocks are embedded among
OTHERS = (-3.0, 5.0, -0.5 + 2j, -40.0)


def jordan(mu, k):
    """Real Jordan block: eigenvalue mu (and conj) of multiplicity k."""
    if complex(mu).imag == 0:
        return float(mu) * np.eye(k) + np.diag(np.ones(k - 1), 1)
    w = complex(mu).imag
    C = np.array([[0.0, w], [-w, 0.0]]) + complex(mu).real * np.eye(2)
    return np.kron(np.eye(k), C) + np.kron(np.diag(np.ones(k - 1), 1), np.eye(2))


def real_block(lam):
    lam = complex(lam)
    if lam.imag == 0:
        return np.array([[lam.real]])
    return np.array([[lam.real, lam.imag], [-lam.imag, lam.real]])


def mix(A0, seed):
    """V A0 V^-1, V with singular values from 1 to cond (10..100)."""
    n = A0.shape[0]
    rng = np.random.default_rng(seed)
    cond = 10.0 ** rng.uniform(1.0, 2.0)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    W, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V = U @ np.diag(np.geomspace(1.0, cond, n)) @ W.T
    if n > 1:
        assert np.linalg.cond(V) == pytest.approx(cond, rel=1e-6)
    return V @ A0 @ np.linalg.inv(V)


def components(lam, r):
    """Label of the connected union of disks |z - lam_i| <= r_i holding each."""
    n = lam.size
    label = np.arange(n)
    touch = np.abs(lam[:, None] - lam[None, :]) <= r[:, None] + r[None, :]
    changed = True
    while changed:                      # propagate the smallest label
        new = np.array([label[touch[i]].min() for i in range(n)])
        changed = bool(np.any(new != label))
        label = new
    return label


def true_side(mu):
    return "stable" if mu.real < 0 else "unstable" if mu.real > 0 else None


def check(sp, truths):
    """truths: (true eigenvalue, multiplicity).  Returns the decided kinds."""
    lam, r = sp.eigenvalues, sp.radius
    assert np.all(np.isfinite(r)) and np.all(r >= 0)
    comp = components(lam, r)
    decided = []
    for mu, k in truths:
        mu = complex(mu)
        inside = np.abs(mu - lam) <= r
        assert inside.any(), f"true eigenvalue {mu} outside every disk: " \
            f"nearest {lam[np.argmin(np.abs(mu - lam))]}, radius {r[np.argmin(np.abs(mu - lam))]}"
        c = comp[np.flatnonzero(inside)[0]]
        members = comp == c
        need = k + (k if mu.imag != 0 and np.any(members & (np.abs(mu.conjugate() - lam) <= r))
                    else 0)
        assert members.sum() >= need, (mu, members.sum(), need)
        kinds = set(sp.kind[members])
        off_axis = np.all(np.abs(lam[members].real) > r[members])
        if off_axis:                    # one decision per union of disks: the true side
            assert kinds == {true_side(mu)}, (mu, kinds)
            decided.append(true_side(mu))
        else:                           # undecided: origin only where its own disk holds 0
            at_origin = np.abs(lam) <= r
            assert kinds <= {"axis", "origin"}, (mu, kinds)
            assert np.all(sp.kind[members & ~at_origin] == "axis"), (mu, kinds)
            if mu != 0:                 # a block off the origin is never neutral: the
                assert kinds == {"axis"}, (mu, kinds)   # verdict says marginal, not stable
                assert sp.verdict != "stable", (mu, sp.verdict)
    return decided


def case(mu, k, s, seed, embedded):
    A0 = s * jordan(mu, k)
    truths = [(s * mu, k)] + ([(s * np.conj(mu), k)] if complex(mu).imag else [])
    if embedded:
        A0 = scipy.linalg.block_diag(A0, *[real_block(s * e) for e in OTHERS])
        truths += [(s * e, 1) for e in OTHERS] + [(s * np.conj(e), 1) for e in OTHERS
                                                   if complex(e).imag]
    return mix(A0, seed), truths


@pytest.mark.parametrize("embedded", [False, True], ids=["alone", "embedded"])
@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("mu", EIGENVALUES, ids=lambda m: f"{m}")
def test_cluster_bound_holds_and_decides(mu, k, embedded):
    for n_s, s in enumerate(SCALES):
        seed = 1000 * k + 10 * n_s + (5 if embedded else 0) + int(EIGENVALUES.index(mu))
        A, truths = case(mu, k, s, seed, embedded)
        sp = spectrum(A)
        decided = check(sp, truths)
        if embedded:                    # the well-separated ones are always decided
            for e in OTHERS:
                i = int(np.argmin(np.abs(sp.eigenvalues - s * e)))
                assert sp.kind[i] == true_side(complex(e)), (e, s, sp.kind[i])
        # not vacuous: a block at +-1 is decided at every scale, one at +-0.01
        # of size <= 4 too (the bound of a 6-block at 0.01 reaches the origin)
        if complex(mu).imag == 0 and mu != 0 and (abs(mu) == 1 or k <= 4):
            assert decided and decided[0] == true_side(complex(s * mu)), (mu, k, s)
        if mu == 0:
            assert sp.count("origin") >= k
        if complex(mu).imag:
            assert sp.count("axis") >= 2 * k and sp.verdict != "stable"


def test_stable_jordan_block_in_the_damp_table():
    # issue 23: [[-1, 1, 0], [0, -1, 1], [0, 0, -1]] was "origin" x3, wn 0, tau inf
    A = np.array([[-1.0, 1, 0], [0, -1, 1], [0, 0, -1]])
    rows = damp(System("jordan", A, np.ones((3, 1)), np.ones((1, 3)), [[0]]))
    for r in rows:
        assert r.kind == "stable"
        assert r.frequency_rad_s == pytest.approx(1.0, rel=1e-4)
        assert r.damping == pytest.approx(1.0, rel=1e-4)
        assert r.time_constant_s == pytest.approx(1.0, rel=1e-4)
    text = damp_table(rows)
    assert "origin" not in text and "inf" not in text
    # the same block mixed and scaled: s = 1e3 -> wn 1e3, tau 1e-3
    A = mix(1e3 * jordan(-1.0, 3), seed=3)
    for r in damp(System("jordan", A, np.ones((3, 1)), np.ones((1, 3)), [[0]])):
        assert r.kind == "stable"
        assert r.frequency_rad_s == pytest.approx(1e3, rel=1e-3)
        assert r.damping == pytest.approx(1.0, rel=1e-3)


def test_semisimple_repeated_eigenvalues_are_decided():
    # six identical engines: -20 six times, not defective, next to a slow pole
    A0 = scipy.linalg.block_diag(-20.0 * np.eye(6), [[-0.01]], real_block(-0.3 + 5j))
    sp = spectrum(mix(A0, seed=11))
    assert list(sp.kind) == ["stable"] * 9 and sp.verdict == "stable"
    assert np.all(sp.radius < 1e-9)


def test_equal_defective_blocks_among_many_poles():
    # six identical 2-blocks at -1 (equal actuators with a double pole) among 160
    # simple poles in [-5, -0.1], mixed by a random similarity (cond ~ 500)
    rng = np.random.default_rng(0)
    others = rng.uniform(-5.0, -0.1, 160)
    A0 = scipy.linalg.block_diag(*[jordan(-1.0, 2)] * 6, np.diag(others))
    V = rng.standard_normal((172, 172))
    sp = spectrum(V @ A0 @ np.linalg.inv(V))
    check(sp, [(-1.0, 12)] + [(e, 1) for e in others])
    assert sp.verdict == "stable" and sp.n_origin == 0 and sp.n_axis == 0
    assert sp.max_real == pytest.approx(others.max(), rel=1e-6)


def test_a_matrix_bounded_as_one_cluster_is_undecided_never_stable():
    # 20 equal defective 2-blocks at -1 among 160 poles, similarity of condition
    # ~500: no smaller cluster can be isolated at this backward error, and
    # Henrici's bound for the whole matrix holds 0 for every eigenvalue
    rng = np.random.default_rng(0)
    for c in (3, 6, 10):                # the draws of the cases before it
        rng.uniform(-5.0, -0.1, 160)
        rng.standard_normal((2 * c + 160, 2 * c + 160))
    others = rng.uniform(-5.0, -0.1, 160)
    A0 = scipy.linalg.block_diag(*[jordan(-1.0, 2)] * 20, np.diag(others))
    V = rng.standard_normal((200, 200))
    sp = spectrum(V @ A0 @ np.linalg.inv(V))
    check(sp, [(-1.0, 40)] + [(e, 1) for e in others])
    assert sp.verdict != "stable" and sp.n_origin < 200


@pytest.mark.parametrize("mu", [1e-2, -1e-2])
@pytest.mark.parametrize("s", [1e-4, 1.0, 1e4])
def test_a_block_whose_bound_reaches_the_origin_is_undecided_not_neutral(mu, s):
    # a 6-block at +-0.01 s: its bound ~ (2 eps)^(1/6) s holds 0, so no disk can tell it
    # from an integrator; the mean of its eigenvalues (exactly mu s, a first-order
    # quantity) can.  Before: "origin" x6 and the verdict "stable" for an unstable block.
    A = mix(s * jordan(mu, 6), 7)
    sp = spectrum(A)
    assert np.any(np.abs(sp.eigenvalues) <= sp.radius)      # the bound reaches the origin
    assert set(sp.kind) == {"axis"} and sp.verdict == "marginal"


def test_an_undecided_cluster_prints_on_the_axis_in_the_damp_table():
    """A 6-block at +0.01 under a similarity: its bound reaches the axis, so every member
    is 'imaginary axis' (undecided).  Each row must read as such: real part 0 and the
    printed imaginary part matching wn = |Im|.  The table zeroed each part against the
    member's own radius: one row printed '0.0127198  imaginary axis' (off the axis) and
    others '0' with wn 0.00157 (an eigenvalue 0 of natural frequency 0.00157)."""
    k = 6
    A = mix(1e-2 * np.eye(k) + np.eye(k, k=1), seed=0)
    rows = damp(System("undecided", A, np.ones((k, 1)), np.ones((1, k)), [[0]]))
    assert [r.kind for r in rows] == ["axis"] * k
    lines = damp_table(rows).splitlines()[1:]
    for r, line in zip(rows, lines):
        m = re.match(r"^\s*(\S+)(?: ([+-]\S+)j)?\s+imaginary axis\s+(\S+)\s", line)
        assert m, line
        assert float(m.group(1)) == 0.0, line
        im = float(m.group(2)) if m.group(2) else 0.0
        assert abs(im) == pytest.approx(float(m.group(3)), rel=1e-5), line
