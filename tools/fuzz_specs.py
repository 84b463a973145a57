"""Seeded mutation fuzzer over the spec files that the analysis commands read.

Run from the repository root::

    python tools/fuzz_specs.py [--count 1500] [--seed 1] [--kinds dispersion,requirements,tune]
                               [--jobs 2] [--timeout 60] [--show] [--keep DIR]

Three kinds of input, each run through the commands that read it, in a copy
of ``examples/Space_Plane`` that ``flixpy run`` has built once
(:func:`prepare`); the mutant is written beside the file it comes from, so
that its relative paths mean what they mean there:

- ``dispersion``: the DISPERSION ANALYSIS files
  (``Dispersions/Dispersions_T*.Inp``), run as ``flixpy dispersions FILE
  --cases 2 --workers 1 --no-plots --grid 200 -o TMP.h5 -q``;
- ``requirements``: ``requirements.toml`` and ``requirements_classical.toml``,
  read by ``flixpy margins --require`` (T82, most mutants), ``flixpy
  dispersions --require`` and ``flixpy report --require`` (the T82 folder);
- ``tune``: ``tune.toml`` with ``[options] starts = 1, max_evaluations = 3``
  (so that a mutant runs in seconds while the file's options stay live), run
  as ``flixpy tune FILE Analysis_Models/T82/...Inp -j 1 -q`` (or T108), with
  ``--max-evaluations 3 --starts 1`` added when a mutation removed those keys
  (the full search takes a minute and is no finding).

The mutations are those of ``tools/fuzz_inputs.py`` (line, token and byte
level) and value-level ones for each kind (:data:`VALUE_OPS`): hostile
distributions and numbers on a dispersion line (NaN, 1e308, negative sigma,
truncation at 0, relative ranges that make a mass, an inertia or a frequency
zero or negative, vertex lines by the dozen), hostile keyword values (0 or
10**18 cases, seeds beyond 2**64, an Input File that is a folder, missing,
the file itself or a TOML file, a system or a parameter that does not
exist), and in TOML files a value replaced by a hostile one (nan, inf,
-1e308, 2**63 - 1, a string, a table, an empty list ...), a key renamed or
deleted, a table duplicated.

Each mutant runs through :func:`flixpy.cli.main` in a worker process
(``tools/fuzz_inputs.py``'s timeout, memory limit and descriptor capture) and
its outcome is classified (:func:`classify`): ``ok`` (exit 0), ``fail`` (exit
1 with the requirement verdicts on stdout and no error line: a design that
misses a requirement), ``error`` (exit 1 with exactly one ``flixpy: error:``
line naming the mutant -- for a dispersion file with its line, for TOML
files the line of a syntax error or the key; or naming another file and its
line, when the mutant sent the command there); anything else is a finding:
``internal``, ``traceback``, ``noise``, ``unlocated``, ``lines``, ``exit``,
``hang``, ``crash``, and ``case-internal`` (a dispersion case recorded as
failed with a Python exception's name instead of a message).  The prepared
copy is checked unchanged at the end (no command may write into it).
``tests/test_fuzz_specs.py`` runs a few dozen mutants in the test suite.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import multiprocessing
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fuzz_inputs", Path(__file__).with_name("fuzz_inputs.py"))
fi = sys.modules.setdefault("fuzz_inputs", importlib.util.module_from_spec(_spec))
if not hasattr(fi, "mutate"):
    _spec.loader.exec_module(fi)

Outcome = fi.Outcome
EXAMPLE = ROOT / "examples" / "Space_Plane"

#: kind -> the files mutated (relative to the example).
SOURCES = {
    "dispersion": ["Dispersions/Dispersions_T56.Inp", "Dispersions/Dispersions_T82.Inp",
                   "Dispersions/Dispersions_T108.Inp"],
    "requirements": ["requirements.toml", "requirements_classical.toml"],
    "tune": ["tune_fuzz.toml"],
}
KINDS = tuple(SOURCES)
FINDINGS = fi.FINDINGS + ("case-internal",)


# ------------------------------------------------------------------ the copy
def prepare(folder: Path) -> Path:
    """A copy of the example in ``folder`` with its systems files built
    (``flixpy run``) and ``tune_fuzz.toml``: ``tune.toml`` with one start of
    three evaluations.  Returns the copy's root."""
    from flixpy.cli import main

    ex = Path(folder) / "Space_Plane"
    if (ex / ".prepared").exists():
        return ex
    shutil.rmtree(ex, ignore_errors=True)
    shutil.copytree(EXAMPLE, ex, ignore=shutil.ignore_patterns("*.h5", "*_results.h5", "*.png"))
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            main(["run", str(ex)])
        except SystemExit as exc:
            if exc.code:
                raise RuntimeError(f"flixpy run {ex} failed ({exc.code})") from None
    text = (ex / "tune.toml").read_text()
    text = re.sub(r"(?m)^starts = \d+", "starts = 1", text)
    text = re.sub(r"(?m)^max_evaluations = \d+", "max_evaluations = 3", text)
    (ex / "tune_fuzz.toml").write_text(text)
    (ex / ".prepared").write_text("")
    return ex


def snapshot(ex: Path) -> dict:
    """(size, mtime) of every file of the copy, to show that no run wrote into it."""
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in ex.rglob("*") if p.is_file()}


# ------------------------------------------------------------- value mutations
#: Distributions no dispersion means, and the edges of what it may mean.
HOSTILE_DISTRIBUTIONS = (
    "normal sigma NaN", "normal sigma nan%", "normal sigma inf", "normal sigma 1e308",
    "normal sigma -5%", "normal sigma 0", "normal sigma -0", "normal 3sigma 1e-320",
    "normal sigma 5% truncated at 0 sigma", "normal sigma 5% truncated at -3 sigma",
    "normal sigma 5% truncated at 1e-300 sigma", "normal sigma 5% truncated at 1e30 sigma",
    "normal sigma 5% truncated at 40 sigma", "normal sigma 1e30", "normal sigma 1e29%",
    "normal sigma 1e6%", "normal 3sigma 300%", "normal 2sigma 5%",
    "uniform -100% -100%", "uniform -100% 0%", "uniform -200% -100%", "uniform -1000% -150%",
    "uniform -100% +100%", "uniform -1e30 1e30", "uniform -1e308 1e308", "uniform 1 1",
    "uniform 5 -5", "uniform +-0", "uniform +-1e30", "uniform +-100%", "uniform +-150%",
    "uniform nan 1", "uniform -inf inf", "uniform 0 1e-320", "uniform -4.9e-324 4.9e-324",
    "vertex -100% +100%", "vertex -200% -100%", "vertex +-1e30", "vertex +-100%", "vertex 1 2",
    "normal", "uniform", "vertex", "", "poisson 3", "uniform 1", "normal sigma", "uniform 1%, 2",
)
#: Values of a keyword line.
HOSTILE_SETTINGS = {
    "Number of Cases": ("0", "-1", "1", "999999999999999999", "99999999999", "4294967297",
                        "1e3", "10.5", "9" * 40, "", "NaN"),
    "Base Seed": ("0", "-1", "18446744073709551616", "340282366920938463463374607431768211457",
                  "999999999999999999", "9" * 30, "1.5", "", "0x10"),
    "Loop Closure": ("0", "-1", "+2", "1e308", "", "-"),
    "Target Probability, Confidence": ("1 1", "0 0", "0.5", "nan 0.9", "0.99865 1e-320",
                                       "1e308 0.9", "0.999999999999999999 0.9", ""),
    "Frequency Points": ("0", "99", "100", "999999999999999999", "", "1e308"),
    "Input File": ("@SELF", "..", ".", "Dispersions_T82.Inp", "../requirements.toml", "../no_such.Inp",
                   "../Analysis_Models", "../Analysis_Models/T82/Space_Plane_T82.h5",
                   "../Analysis_Models/T82/Space_Plane_T82.Qdr",
                   "../System_Design/T82/Design_T82.Inp", "", "/dev/null", "/",
                   "../Analysis_Models/T108/Space_Plane_T108.Inp"),
    "System to Analyse": ("Open-Loop System at T=108 sec", "no such system", "",
                          "Closed-Loop Simulation System at T=82 sec", "Flight Control System",
                          "Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex"),
    "Requirements File": ("@SELF", "..", "../no_such.toml", "Dispersions_T82.Inp", "../tune.toml",
                          "../requirements_classical.toml", "", "/dev/null"),
}
#: Parameter lines that name what the input file does not have, or what no dispersion may change.
HOSTILE_PARAMETERS = (
    "flight vehicle  no_such_field : uniform -1 1", "flight vehicle 'No Such Vehicle' Iyy : uniform -1 1",
    "modal data      mode 99 frequency : uniform -10% 10%", "modal data mode 0 damping : uniform -1% 1%",
    "modal data mode -1 frequency : uniform -10% 10%",
    "modal data mode 999999999999999999999 frequency : uniform -10% 10%",
    "actuator        no_such : uniform -1 1", "actuator 'Nope' bandwidth : uniform -10% 10%",
    "flight vehicle  engine 99 thrust : uniform -1% 1%", "flight vehicle  engine 0 thrust : uniform -1% 1%",
    "flight vehicle  slosh XYZ frequency : uniform -1% 1%", "flight vehicle  mass : uniform -100% -100%",
    "flight vehicle  mass : uniform -200% -150%", "flight vehicle  mass : vertex -100% 100%",
    "flight vehicle  Ixx : uniform -100% -99.99999%", "flight vehicle  Izz : normal sigma 1e6%",
    "modal data      mode 1 frequency : uniform -100% -100%", "modal data mode 1 frequency : uniform -300% -200%",
    "modal data      mode 1 damping : uniform -1e6% -1e5%", "actuator bandwidth : uniform -100% -100%",
    "actuator bandwidth : uniform -1000% -900%", "flight vehicle  Xcg : uniform -1e30 1e30",
    "flight vehicle  Iyy : uniform -1e30 1e30", "flight vehicle  g : uniform -100% -100%",
    "flight vehicle  Iyy : uniform +-1e-300", "flight vehicle  Iyy : normal sigma 1e-300",
    "transfer functions Km_the : uniform -1 1", "system modification x : uniform -1 1",
)
_DIST_LINE = re.compile(rb"(?m)^((?:flight vehicle|modal data|actuator)[^:\n]*:)[^\n]*$")


def _disp_distribution(rng, data):
    """A parameter line's distribution made hostile (one line, or every line)."""
    lines = list(_DIST_LINE.finditer(data))
    if not lines:
        return fi._delete_line(rng, data)
    new = rng.choice(HOSTILE_DISTRIBUTIONS).encode()
    if rng.random() < 0.15:
        out = _DIST_LINE.sub(lambda m: m.group(1) + b" " + new, data)
        return out, f"every distribution -> {new!r}"
    m = rng.choice(lines)
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + m.group(1) + b" " + new + data[m.end():], f"line {line}: distribution -> {new!r}"


def _disp_setting(rng, data):
    """A keyword line's value made hostile (or the line added when missing)."""
    key = rng.choice(sorted(HOSTILE_SETTINGS))
    new = rng.choice(HOSTILE_SETTINGS[key]).encode()
    pat = re.compile(rb"(?m)^(" + re.escape(key.split()[0]).encode() + rb"[^:\n]*:)[^\n]*$")
    m = pat.search(data)
    if m is None:
        first = data.find(b"\nflight vehicle")
        k = first if first >= 0 else len(data)
        return data[:k] + b"\n" + key.encode() + b" : " + new + data[k:], f"add '{key} : {new.decode()}'"
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + m.group(1) + b" " + new + data[m.end():], f"line {line}: {key} -> {new!r}"


def _disp_parameter(rng, data):
    """A parameter line put in place of one, or added."""
    new = rng.choice(HOSTILE_PARAMETERS).encode()
    lines = list(_DIST_LINE.finditer(data))
    if lines and rng.random() < 0.5:
        m = rng.choice(lines)
        line = data.count(b"\n", 0, m.start()) + 1
        return data[:m.start()] + new + data[m.end():], f"line {line} -> {new!r}"
    return data.rstrip(b"\n") + b"\n" + new + b"\n", f"add {new!r}"


def _disp_vertex_many(rng, data):
    """Many parameter lines made vertex lines: 2**m corners."""
    n = rng.choice((3, 24, 40, 64))          # 16 cases, or beyond the limit of cases of a run
    count = [0]

    def sub(m):
        count[0] += 1
        return m.group(1) + b" vertex -1% +1%" if count[0] <= n else m.group(0)
    return _DIST_LINE.sub(sub, data), f"the first {n} parameter lines -> vertex"


def _disp_title(rng, data):
    """The dataset title line changed (so that no dataset has the title the runs expect)."""
    lines = fi._lines(data)
    i = 1 if len(lines) > 1 else 0
    new = rng.choice((b"", b" ", b"x" * 300, b"Open-Loop System at T=82 sec", lines[i] + b" (copy)"))
    lines[i] = new
    return b"\n".join(lines), f"title -> {new[:40]!r}"


#: TOML values no requirement or tune file means.
HOSTILE_TOML = (
    "nan", "-nan", "inf", "-inf", "+inf", "0", "-0", "0.0", "-0.0", "1e308", "-1e308", "1.7976931348623157e308",
    "5e-324", "-5e-324", "1e-320", "9223372036854775807", "-9223372036854775808", "99999999999999999999999",
    "-1", "1", "2", "49", "50", "100", "101", "1e30", "1e15", "-1e15", "true", "false", '""', '" "', '"x"',
    '"inf"', '"\\u0007"', '"\\u2028"', "[]", "[[]]", "[1, 2]", "[0.0, 0.0]", "[2.0, 1.0]", "[-1.0, 1.0]",
    "[nan, 1.0]", "[0.0, inf]", "[1e308, 1e308]", "[-1e308, 1e308]", '["x"]', "{}", "{ from = 1.0 }",
    "1979-05-27", "0x10", "1_000",
)
_TOML_VALUE = re.compile(rb"(?m)(=\s*)([^\n#]*?)(\s*(?:#[^\n]*)?)$")
_TOML_NUMBER = re.compile(rb"(?<![\w.])[+-]?(?:\d[\d_]*\.?\d*(?:[eE][+-]?\d+)?|inf|nan)(?![\w.])")
_TOML_KEY = re.compile(rb"(?m)^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=|[{,]\s*([A-Za-z_][A-Za-z0-9_]*)\s*=")
TOML_KEYS = (b"gain_margin", b"phase_margin", b"closed_loop_max_real", b"disk_margin_alpha",
             b"delay_margin_s", b"peaks", b"gain_stabilized", b"from", b"to", b"increase_db",
             b"reduction_db", b"min_deg", b"modes", b"gain_db", b"phase_deg", b"below_db",
             b"condition", b"loop", b"title", b"default", b"override", b"requirements", b"inputs",
             b"open_loop", b"method", b"starts", b"seed", b"spread", b"max_evaluations", b"stall",
             b"softmin", b"digits", b"grid_points", b"conditions", b"dataset", b"gain", b"gains",
             b"block", b"field", b"bounds", b"factor", b"scale", b"design", b"weight", b"shape",
             b"system", b"t_end", b"dt", b"steps", b"pulses", b"output", b"measure", b"degrees",
             b"max", b"min", b"band", b"step_time", b"name", b"input", b"amplitude", b"start",
             b"duration", b"no_such_key")


def _toml_value(rng, data):
    """The value of a ``key = value`` line made hostile."""
    hits = [m for m in _TOML_VALUE.finditer(data) if m.group(2).strip()]
    if not hits:
        return fi._delete_line(rng, data)
    m = rng.choice(hits)
    new = rng.choice(HOSTILE_TOML).encode()
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start(2)] + new + data[m.end(2):], f"line {line}: value {m.group(2)[:30]!r} -> {new!r}"


def _toml_number(rng, data):
    """One number (inside arrays and inline tables too) made hostile."""
    hits = list(_TOML_NUMBER.finditer(data))
    if not hits:
        return _toml_value(rng, data)
    m = rng.choice(hits)
    new = rng.choice(HOSTILE_TOML[:32]).encode()
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + new + data[m.end():], f"line {line}: number {m.group()!r} -> {new!r}"


def _toml_key(rng, data):
    """A key renamed (to another known key, a typo) or its whole line deleted."""
    hits = list(_TOML_KEY.finditer(data))
    if not hits:
        return fi._delete_line(rng, data)
    m = rng.choice(hits)
    g = 1 if m.group(1) else 2
    line = data.count(b"\n", 0, m.start()) + 1
    if rng.random() < 0.25:
        lines = fi._lines(data)
        gone = lines.pop(line - 1)
        return b"\n".join(lines), f"delete line {line} {gone[:40]!r}"
    new = rng.choice(TOML_KEYS) if rng.random() < 0.7 else m.group(g).upper()
    return data[:m.start(g)] + new + data[m.end(g):], f"line {line}: key {m.group(g)!r} -> {new!r}"


def _toml_table(rng, data):
    """A table ([name] or [[name]] and its lines) duplicated, deleted or renamed."""
    heads = [m for m in re.finditer(rb"(?m)^\[\[?[^\]\n]*\]\]?[^\n]*$", data)]
    if not heads:
        return _toml_value(rng, data)
    i = rng.randrange(len(heads))
    start = heads[i].start()
    end = heads[i + 1].start() if i + 1 < len(heads) else len(data)
    block = data[start:end]
    how = rng.randrange(3)
    line = data.count(b"\n", 0, start) + 1
    if how == 0:
        return data[:end] + block + data[end:], f"duplicate table at line {line}"
    if how == 1:
        return data[:start] + data[end:], f"delete table at line {line}"
    new = rng.choice((b"[default]", b"[[override]]", b"[options]", b"[[free]]", b"[[goal]]",
                      b"[[lqr]]", b"[default.x]", b"[[default]]", b"[x]"))
    return data[:start] + new + data[heads[i].end():], f"line {line}: table -> {new!r}"


def _toml_override(rng, data):
    """An [[override]] table with a hostile selector or value added."""
    cond = rng.choice(('"T=82 sec"', '["T=82 sec", "T=108 sec"]', "82", "[]", '""', "true", "1.5"))
    loop = rng.choice(('"pitch"', "2", "0", "-1", "99", '"no such loop"', "[]", "9223372036854775807"))
    key, val = rng.choice((("disk_margin_alpha", rng.choice(HOSTILE_TOML)),
                           ("phase_margin", "false"), ("peaks", "false"),
                           ("gain_margin", "[ { increase_db = 6.0, reduction_db = 6.0 } ]"),
                           ("gain_stabilized", "[ { from = 1e300, to = inf } ]"),
                           ("gain_stabilized", "[ { from = 0.0, to = 5e-324 } ]"),
                           ("closed_loop_max_real", rng.choice(HOSTILE_TOML))))
    text = f"\n[[override]]\ncondition = {cond}\nloop = {loop}\n{key} = {val}\n".encode()
    return data.rstrip(b"\n") + b"\n" + text, f"add [[override]] condition={cond} loop={loop} {key}={val}"


def _tune_free(rng, data):
    """A [[free]] table with hostile bounds or names added."""
    what = rng.choice(('gain = "Km_the"', 'gain = "no_such_gain"', 'block = "Pitch Low-Pass"\nfield = "wn"',
                       'block = "Pitch Low-Pass"\nfield = "no_such"', 'block = 99\nfield = "wn"',
                       'block = 0\nfield = "wn"', 'gains = []', 'gains = ["Km_the", "Km_the"]',
                       'block = "Pitch Notch"\nfield = "zeta_den"'))
    lim = rng.choice(("factor = [0.5, 2.0]", "factor = [0.0, 0.0]", "factor = [-1.0, 2.0]",
                      "factor = [2.0, 0.5]", "factor = [1e308, 1e308]", "factor = [0.0, inf]",
                      "bounds = [nan, 1.0]", "bounds = [-inf, inf]", "bounds = [1.0, 1.0]",
                      "bounds = [-1e308, 1e308]", "bounds = [0.0, 1e-320]", "bounds = [5.0]",
                      "bounds = [1e30, 1e31]", "scale = \"log\"", "factor = 2.0", ""))
    cond = rng.choice(('conditions = ["T=82 sec"]', 'conditions = ["T=108 sec"]', "", 'conditions = []',
                       'conditions = ["no such"]'))
    text = f'\n[[free]]\n{cond}\ndataset = "Flight Control System"\n{what}\n{lim}\n'.encode()
    return data.rstrip(b"\n") + b"\n" + text, f"add [[free]] {what!r} {lim!r} {cond!r}"


def _tune_goal(rng, data):
    """A [[goal]] table with hostile times or signals added."""
    t_end, dt = rng.choice((("40.0", "0.02"), ("1e308", "0.02"), ("40.0", "5e-324"), ("1e-300", "1e-300"),
                            ("20000.0", "0.02"), ("40.0", "40.0"), ("40.0", "100.0"), ("0.0", "0.02")))
    out = rng.choice(("1", "0", "99", "-1", '"Roll Attitude"', '"no such output"', "9223372036854775807"))
    inp = rng.choice(("4", "0", "99", "-1", '"no such input"', "9223372036854775807"))
    amp = rng.choice(("30.0", "0.0", "1e308", "nan", "-1e30"))
    meas = rng.choice(('"peak"', '"settling_time"', '"overshoot"', '"x"'))
    lim = rng.choice(("max = 6.0", "min = 4.0\nmax = 6.0", "max = 1e-300", "max = 1e308", "min = 6.0\nmax = 4.0"))
    text = (f'\n[[goal]]\nconditions = ["T=82 sec", "T=108 sec"]\nsystem = "Closed-Loop Simulation System"\n'
            f"t_end = {t_end}\ndt = {dt}\npulses = [ {{ input = {inp}, amplitude = {amp}, start = 1.0, "
            f"duration = 5.0 }} ]\noutput = {out}\nmeasure = {meas}\n{lim}\n").encode()
    return data.rstrip(b"\n") + b"\n" + text, f"add [[goal]] t_end={t_end} dt={dt} in={inp} out={out} amp={amp} {meas}"


def _tune_option(rng, data):
    """An [options] value made hostile."""
    key = rng.choice(("method", "starts", "seed", "spread", "max_evaluations", "stall", "softmin",
                      "digits", "grid_points"))
    values = HOSTILE_TOML
    if key in ("max_evaluations", "stall"):       # a search of 2**63 evaluations is long, not wrong
        values = [v for v in values if not re.fullmatch(r"\d{3,}", v)]
    new = rng.choice(values).encode()
    m = re.search(rb"(?m)^" + key.encode() + rb"\s*=[^\n]*$", data)
    if m is None:
        k = data.find(b"[options]")
        if k < 0:
            return data + b"\n[options]\n" + key.encode() + b" = " + new + b"\n", f"add [options] {key} = {new!r}"
        k += len(b"[options]")
        return data[:k] + b"\n" + key.encode() + b" = " + new + data[k:], f"add {key} = {new!r}"
    return data[:m.start()] + key.encode() + b" = " + new + data[m.end():], f"[options] {key} -> {new!r}"


#: kind -> (operator, weight) of the value-level mutations.
VALUE_OPS = {
    "dispersion": ((_disp_distribution, 6), (_disp_setting, 6), (_disp_parameter, 4),
                   (_disp_vertex_many, 1), (_disp_title, 1)),
    "requirements": ((_toml_value, 5), (_toml_number, 6), (_toml_key, 3), (_toml_table, 2),
                     (_toml_override, 3)),
    "tune": ((_toml_value, 5), (_toml_number, 5), (_toml_key, 3), (_toml_table, 2), (_tune_free, 3),
             (_tune_goal, 2), (_tune_option, 4)),
}


def mutate(kind: str, data: bytes, rng: random.Random) -> tuple[bytes, list[str]]:
    """``data`` with one to three mutations: value-level ones of ``kind``
    (:data:`VALUE_OPS`) two times in three, else those of ``fuzz_inputs``."""
    n = rng.choice((1, 1, 1, 1, 2, 2, 3))
    ops, weights = zip(*VALUE_OPS[kind])
    done = []
    for _ in range(n):
        if rng.random() < 2 / 3:
            data, what = rng.choices(ops, weights)[0](rng, data)
        else:
            data, more = fi.mutate(data, rng, 1)
            what = more[0]
        done.append(what)
    return data, done


@dataclass
class Mutant:
    """One mutated spec file and the command that reads it."""

    index: int
    kind: str
    source: str                 # relative to the example
    data: bytes
    command: str                # dispersions, margins, report, tune
    condition: str = "T82"      # the condition a tune or report runs on
    ops: list = field(default_factory=list)

    def describe(self) -> str:
        return f"#{self.index} {self.kind} {self.source} ({self.command} {self.condition}): " + "; ".join(self.ops)


def mutants(seed: int, count: int, kinds=KINDS, start: int = 0):
    """Mutants ``start .. start+count-1`` of ``seed`` (the same everywhere)."""
    cache: dict[str, bytes] = {}
    for i in range(start, start + count):
        rng = random.Random(f"specs:{seed}:{i}")
        kind = kinds[i % len(kinds)]
        src = rng.choice(SOURCES[kind])
        if src not in cache:
            path = EXAMPLE / src if kind != "tune" else EXAMPLE / "tune.toml"
            data = path.read_bytes()
            if kind == "tune":
                data = re.sub(rb"(?m)^starts = \d+", b"starts = 1", data)
                data = re.sub(rb"(?m)^max_evaluations = \d+", b"max_evaluations = 3", data)
            cache[src] = data
        command = {"dispersion": "dispersions", "tune": "tune"}.get(kind) or \
            rng.choices(("margins", "dispersions", "report"), (7, 2, 1))[0]
        condition = rng.choice(("T82", "T108")) if kind == "tune" else "T82"
        data, ops = mutate(kind, cache[src], rng)
        yield Mutant(i, kind, src, data, command, condition, ops)


# ------------------------------------------------------------------- running
def argv_of(m: Mutant, path: Path, ex: Path, tmp: Path) -> list[str]:
    """The command line that reads mutant ``m`` written at ``path``."""
    fast = ["--cases", "2", "--workers", "1", "--no-plots", "--grid", "200", "-o", str(tmp / "out.h5"), "-q"]
    if m.kind == "dispersion":
        return ["dispersions", str(path)] + fast
    if m.kind == "tune":
        inp = ex / "Analysis_Models" / m.condition / f"Space_Plane_{m.condition}.Inp"
        argv = ["tune", str(path), str(inp), "-j", "1", "-q"]
        if not re.search(rb"(?m)^\[options\][^\[]*^max_evaluations = 3\b", m.data) or \
                not re.search(rb"(?m)^starts = 1\b", m.data):
            # a mutation removed the table or the keys that keep the search short: the full
            # search (2 starts x 450 evaluations, a minute) is no finding; the command
            # line's limits keep it short
            argv += ["--max-evaluations", "3", "--starts", "1"]
        return argv
    if m.command == "margins":
        return ["margins", str(ex / "Analysis_Models/T82/Space_Plane_T82.h5"), "Open-Loop System at T=82 sec",
                "--grid", "200", "--require", str(path)]
    if m.command == "dispersions":
        return ["dispersions", str(ex / "Dispersions/Dispersions_T82.Inp"), "--require", str(path)] + fast
    return ["report", str(ex / "Analysis_Models/T82"), "-o", str(tmp / "r.html"), "--grid", "200",
            "--t-end", "5", "-j", "1", "--require", str(path)]


_EXCEPTION = re.compile(r"^[A-Z]\w*(Error|Exception|Warning|Interrupt)\b")


def classify(code, out: str, err: str, m: Mutant, path: Path, results: Path | None = None) -> Outcome:
    """The outcome of the command of mutant ``m`` (written at ``path``)."""
    lines = err.split("\n")
    if "Traceback" in err:
        return Outcome("traceback", err[-400:])
    if "internal error" in err:
        return Outcome("internal", next(l for l in lines if "internal error" in l))
    errors = [l for l in lines if l.startswith("flixpy: error:")]
    others = [l for l in lines if not l.startswith("flixpy: error:")]
    noisy = [l for l in others if re.search(r"Warning|Error\b|error:|illegal value|\*\*", l)]
    if noisy:
        return Outcome("noise", noisy[0])
    if code not in (0, 1):
        return Outcome("exit", f"exit status {code}: {err[-300:]}")
    if not errors:
        bad = _case_errors(results)
        if bad:
            return Outcome("case-internal", bad)
        if code == 0:
            return Outcome("ok", "")
        if re.search(r"\bFAIL\b|NOT SHOWN|missed|FAILS?", out):
            return Outcome("fail", "a requirement failed")
        return Outcome("lines", f"exit 1 without an error line or a FAIL: {err[-300:]}")
    if len(errors) != 1:
        return Outcome("lines", f"{len(errors)} error lines: {err[-300:]}")
    msg = errors[0][len("flixpy: error: "):]
    if any(ord(c) < 32 or 0x7f <= ord(c) < 0xa0 or c in "\u2028\u2029" for c in msg):
        return Outcome("lines", f"control character in {msg!r}")
    for name in (str(path), path.name):
        if msg.startswith(f"{name}:"):
            rest = msg[len(name) + 1:]
            if m.kind == "dispersion" and not re.match(r"\d+: ", rest) \
                    and not any(f in rest for f in fi.FILE_ONLY + ("no dispersion dataset",)):
                return Outcome("unlocated", msg)
            return Outcome("error", msg)
    if re.match(r"[^:]+:\d+: ", msg):          # another file, at its line (where the mutant sent it)
        return Outcome("error", msg)
    if re.match(r"[^:]+\.toml: ", msg):        # another TOML file (a Requirements File), its key named
        return Outcome("error", msg)
    return Outcome("unlocated", msg)


def _case_errors(results: Path | None) -> str:
    """The first failed-case message of a results file that is a Python exception's name."""
    if results is None or not results.exists():
        return ""
    import h5py

    with h5py.File(results, "r") as f:
        if "cases/error" not in f:
            return ""
        for e in set(f["cases/error"][()]):
            text = e.decode() if isinstance(e, bytes) else str(e)
            if _EXCEPTION.match(text):
                return f"failed case: {text[:300]}"
    return ""


def run_mutant(m: Mutant, ex: Path, timeout: float = 60.0) -> Outcome:
    """Write mutant ``m`` beside its source in the copy ``ex``, run its command, classify."""
    from flixpy.cli import main

    tmp = Path(tempfile.mkdtemp(prefix="flixpy-fuzzspec-", dir=fi._SCRATCH))
    src = ex / m.source
    path = src.with_name(f"fz{m.index}_{os.getpid()}_{src.name}")
    try:
        path.write_bytes(m.data.replace(b"@SELF", path.name.encode()))   # the file itself
        argv = argv_of(m, path, ex, tmp)
        out, err = io.StringIO(), io.StringIO()
        old = signal.signal(signal.SIGALRM, fi._alarm)
        signal.setitimer(signal.ITIMER_REAL, timeout)
        t0 = time.perf_counter()
        code = None
        try:
            with fi._fd_capture() as native, contextlib.redirect_stdout(out), \
                    contextlib.redirect_stderr(err):
                try:
                    main(argv)
                except SystemExit as exc:
                    code = 0 if exc.code is None else exc.code
        except fi.Hang:
            return Outcome("hang", f"over {timeout:g} s", time.perf_counter() - t0)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        seconds = time.perf_counter() - t0
        results = tmp / "out.h5" if m.command == "dispersions" else None
        outcome = classify(code, out.getvalue(), err.getvalue() + native.text, m, path, results)
        outcome.seconds = seconds
        return outcome
    finally:
        path.unlink(missing_ok=True)
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------ the script
_EX: Path | None = None


def _worker_init():
    fi._worker_init()
    # a pool's workers are daemonic, and a daemonic process may not start the
    # processes 'flixpy dispersions' runs its cases in: this one may (it waits for them)
    multiprocessing.current_process()._config["daemon"] = False


def _task(args):
    seed, index, kinds, timeout = args
    m = next(mutants(seed, 1, kinds, start=index))
    return index, run_mutant(m, _EX, timeout)


def run_many(seed: int, count: int, kinds, jobs: int, timeout: float, ex: Path, progress=None):
    """Outcomes of mutants 0..count-1: {index: Outcome} (``fuzz_inputs.run_pool``)."""
    global _EX
    _EX = ex
    return fi.run_pool(_task, lambda i: (seed, i, kinds, timeout), count, jobs, timeout, progress,
                       initializer=_worker_init, maxtasksperchild=50, every=50)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=1500, help="number of mutants (default 1500)")
    ap.add_argument("--seed", type=int, default=1, help="seed (default 1)")
    ap.add_argument("--kinds", default=",".join(KINDS),
                    help="the kinds, comma-separated (default: " + ",".join(KINDS) + ")")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per mutant (default 60)")
    ap.add_argument("--work", type=Path, help="folder for the prepared copy of the example "
                    "(default: a temporary folder; an existing prepared copy is reused)")
    ap.add_argument("--show", action="store_true", help="print the distinct error messages too")
    ap.add_argument("--keep", type=Path, metavar="DIR", help="write the mutants with findings to DIR")
    args = ap.parse_args(argv)
    kinds = tuple(k for k in args.kinds.split(",") if k)
    unknown = [k for k in kinds if k not in SOURCES]
    if unknown or not kinds:
        ap.error(f"--kinds: unknown {unknown} (known: {', '.join(KINDS)})")
    log = lambda s: print(s, file=sys.stderr, flush=True)     # noqa: E731
    work = args.work or Path(tempfile.mkdtemp(prefix="flixpy-fuzzspecs-"))
    work.mkdir(parents=True, exist_ok=True)
    ex = prepare(work)
    before = snapshot(ex)
    t0 = time.perf_counter()
    results = run_many(args.seed, args.count, kinds, args.jobs, args.timeout, ex, progress=log)
    elapsed = time.perf_counter() - t0
    changed = sorted(str(p.relative_to(ex)) for p, v in snapshot(ex).items() if before.get(p) != v)
    changed += sorted(str(p.relative_to(ex)) for p in before if not p.exists())
    by_kind = {k: Counter() for k in kinds}
    for i, o in results.items():
        by_kind[kinds[i % len(kinds)]][o.kind] += 1
    print(f"{args.count} mutants of seed {args.seed} in {elapsed:.0f} s "
          f"({args.jobs} jobs, timeout {args.timeout:g} s):")
    cols = ("ok", "fail", "error") + FINDINGS
    width = {c: max(len(c), 5) for c in cols}
    print(f"  {'kind':14s}" + " ".join(f"{c:>{width[c]}s}" for c in cols))
    for k in kinds:
        print(f"  {k:14s}" + " ".join(f"{by_kind[k].get(c, 0):{width[c]}d}" for c in cols))
    slow = sorted(results.items(), key=lambda kv: -kv[1].seconds)[:3]
    print("slowest: " + ", ".join(f"#{i} {o.seconds:.2f} s" for i, o in slow))
    messages = Counter(fi.mask(o.detail) for o in results.values() if o.kind == "error")
    print(f"distinct error messages (numbers and quoted text masked): {len(messages)}")
    if args.show:
        for msg, n in messages.most_common():
            print(f"  {n:5d}  {msg}")
    if changed:
        print("the prepared copy changed: " + ", ".join(changed[:10]))
    findings = sorted(i for i, o in results.items() if o.kind in FINDINGS)
    for i in findings:
        m = next(mutants(args.seed, 1, kinds, start=i))
        print(f"{results[i].kind}: {m.describe()}\n    {results[i].detail}")
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            (args.keep / f"{i:05d}_{Path(m.source).name}").write_bytes(m.data)
    return 1 if findings or changed else 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
