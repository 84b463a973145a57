"""Which maxima of |L| are resonance peaks, and of which mode (issue 23, item 3).

The loops are built as products of factors, so which factor makes each
maximum is known by construction and checked independently: a maximum is a
mode's resonance when dividing that mode's poles out of L (numpy polynomials
on a dense grid) removes it, and another factor's (a notch zero's) when
dividing that factor out removes it instead.
"""

import control
import numpy as np
import pytest

from flixpy.analysis.margins import margins
from flixpy.model import System


def tf_system(num, den):
    s = control.ss(control.tf(num, den))
    return System("L", s.A, s.B, s.C, s.D)


def quad(w0, zeta):
    """``s^2/w0^2 + 2 zeta s/w0 + 1``: a unit-gain second-order factor."""
    return np.array([1.0 / w0 ** 2, 2.0 * zeta / w0, 1.0])


def dense_maxima(factors_num, factors_den, w):
    """Local maxima of |prod num / prod den| (polynomials in s) on the grid w."""
    s = 1j * w
    v = np.ones(w.size, complex)
    for p in factors_num:
        v *= np.polyval(p, s)
    for p in factors_den:
        v /= np.polyval(p, s)
    a = np.abs(v)
    k = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] > a[2:])) + 1
    return w[k]


def pole(q):
    """The upper-half-plane root of a quadratic factor."""
    r = np.roots(q)
    return complex(r[np.argmax(r.imag)])


def test_notch_flank_below_a_slosh_mode_is_not_its_peak():
    # the T82 yaw shape: a lead 0.1 (s + 1)/(s/10 + 1)^2 times a light notch zero at
    # 2.97 rad/s, then a slosh mode at 3.145 rad/s (zeta 0.03).  Two maxima: one on
    # the notch's lower flank (2.31 rad/s, 9 half-bandwidths below the slosh mode) and
    # the slosh resonance (3.20 rad/s)
    lead, notch, lag, slosh = [0.1, 0.1], quad(2.97, 0.008), [0.1, 1.0], quad(3.145, 0.03)
    w = np.linspace(1.0, 5.0, 400001)
    both = dense_maxima([lead, notch], [lag, lag, slosh], w)
    assert both.size == 2 and 2.2 < both[0] < 2.4 and 3.15 < both[1] < 3.25
    no_slosh = dense_maxima([lead, notch], [lag, lag], w)
    no_notch = dense_maxima([lead], [lag, lag, slosh], w)
    assert not np.any(np.abs(no_slosh - both[1]) < 0.5)      # the slosh poles make the 2nd
    assert not np.any(no_notch < 3.0)                        # the notch zero makes the 1st
    lam = pole(slosh)
    assert abs(both[0] - lam.imag) > 6 * abs(lam.real)

    m = margins(tf_system(np.polymul(lead, notch), np.polymul(np.polymul(lag, lag), slosh)))
    maxima = [g.frequency for g in m.gain_maxima]
    for wm in both:
        assert np.min(np.abs(np.array(maxima) - wm)) < 1e-4
    (pk,) = m.peaks
    assert pk.frequency == pytest.approx(both[1], abs=1e-4)
    assert abs(pk.mode_eigenvalue - lam) < 1e-9 * abs(lam)
    assert pk.mode_damping == pytest.approx(0.03, rel=1e-9)


def test_one_mode_one_peak_beside_its_notch():
    # a flex dipole of the T0 pitch kind: pole 12.658 rad/s (zeta 0.0055), zero just
    # above it at 12.68 rad/s, on a falling 20/(s (s/5 + 1)^2).  |L| has the flex
    # resonance below the pole and a second maximum above the zero; without the
    # zero the second is gone, so the mode produces only the first
    bg_num, bg_den, zero, flex = [20.0], [np.array([1.0, 0.0]), [0.2, 1.0], [0.2, 1.0]], \
        quad(12.68, 0.005), quad(12.658, 0.0055)
    w = np.linspace(10.0, 16.0, 600001)
    both = dense_maxima([bg_num, zero], bg_den + [flex], w)
    assert both.size == 2 and both[0] < 12.658 < 12.68 < both[1]
    no_zero = dense_maxima([bg_num], bg_den + [flex], w)
    assert no_zero.size == 1 and abs(no_zero[0] - 12.658) < 0.1
    lam = pole(flex)
    assert abs(both[1] - lam.imag) < 6 * abs(lam.real)       # inside the band: one mode, one peak

    den = np.polymul(np.polymul(np.polymul(bg_den[0], bg_den[1]), bg_den[2]), flex)
    m = margins(tf_system(np.polymul(bg_num, zero), den))
    maxima = np.array([g.frequency for g in m.gain_maxima])
    for wm in both:
        assert np.min(np.abs(maxima - wm)) < 1e-4
    flex_peaks = [p for p in m.peaks if abs(p.frequency - 12.7) < 1.0]
    assert len(flex_peaks) == 1
    assert flex_peaks[0].frequency == pytest.approx(both[0], abs=1e-4)
    assert abs(flex_peaks[0].mode_eigenvalue - lam) < 1e-9 * abs(lam)


def test_two_identical_slosh_tanks_make_one_peak():
    # a double slosh pole (two identical tanks): the computed eigenvalues split by
    # ~1e-8 with residues of 1e7 that cancel; the pair is one mode with one peak
    lead, lag, slosh = [0.1, 0.1], [0.1, 1.0], quad(3.145, 0.03)
    m = margins(tf_system(lead, np.polymul(np.polymul(lag, lag), np.polymul(slosh, slosh))))
    w = np.linspace(2.0, 4.0, 200001)
    (wm,) = dense_maxima([lead], [lag, lag, slosh, slosh], w)
    (pk,) = m.peaks
    assert pk.frequency == pytest.approx(wm, abs=1e-4)
    assert abs(pk.mode_eigenvalue - pole(slosh)) < 1e-6
