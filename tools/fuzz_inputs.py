"""Seeded mutation fuzzer over the example input files (issue 13, part B).

Run from the repository root::

    python tools/fuzz_inputs.py [--count 3000] [--seed 1] [--jobs 2] [--timeout 30]
                                [--show] [--keep DIR]

Each mutant is one of the corpus's ``.Inp`` files (the space-plane example's
fourteen files and the parser's test inputs, :func:`corpus`) with one to
three mutations at the line, token or byte level (:data:`OPERATORS`):
lines deleted, duplicated, swapped, moved or cut; numbers replaced with
hostile ones (0, -0, 1e308, 1e-320, NaN, 12-digit integers, nothing ...);
words changed (keywords, titles, headers); control characters, non-UTF-8
bytes, CRLF and CR line ends inserted; the file truncated.  Mutant ``i`` of
seed ``s`` is the same on every machine (``random.Random(f"{s}:{i}")``).

Every mutant is run as ``flixpy run FILE`` through :func:`flixpy.cli.main`
in a fresh folder (the input beside a copy of its retained-matrix ``.Qdr``),
and its outcome classified (:func:`classify`):

- ``ok``: exit 0 and every matrix of the systems file written is finite;
- ``error``: exit 1 with exactly one ``flixpy: error:`` line on stderr,
  naming the file and (but for the few whole-file errors of
  :data:`FILE_ONLY`) the line;
- anything else is a finding: ``internal`` (the catch-all "internal error"),
  ``traceback``, ``nonfinite`` (exit 0 with NaN/inf in an output),
  ``unlocated`` (an error line without the file or line), ``lines`` (not
  exactly one error line, or an error line with a control character),
  ``noise`` (warnings on stderr), ``exit`` (another exit status), ``hang``
  (over ``--timeout`` seconds) and ``crash`` (the worker process died).

The script prints the counts by outcome, then every finding with the mutant
that made it (``--show`` also prints the distinct error messages, numbers
masked); exit status 1 when there is a finding.  ``tests/test_fuzz_inputs.py``
runs a few hundred mutants of the same generator in the test suite.
"""

from __future__ import annotations

import argparse
import contextlib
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

# --------------------------------------------------------------------- corpus
def corpus(root: Path = ROOT) -> list[Path]:
    """The input files mutated: the example's and the test inputs (sorted)."""
    files = sorted((root / "examples" / "Space_Plane").glob("**/*.Inp"))
    files += sorted((root / "tests" / "data").glob("**/*.Inp"))
    return files


def companions(path: Path) -> list[Path]:
    """The files a run of ``path`` reads besides it: its retained-matrix ``.Qdr``."""
    qdr = path.with_suffix(".Qdr")
    return [qdr] if qdr.exists() else []


# ------------------------------------------------------------------ mutations
#: Numbers no input means, and non-numbers where a number goes.
HOSTILE_NUMBERS = (
    "0", "-0", "0.0", "-0.0", "1e308", "-1e308", "1.7976931348623157e308", "1e300", "-1e300",
    "1e-320", "-1e-320", "4.9e-324", "1e-300", "1e999", "1.0D+308", "NaN", "nan", "inf",
    "-Infinity", "999999999999", "-999999999999", "100000", "20000", "300000", "4294967297",
    "1e30", "-1e30", "9.9e29", "1e29", "-1e29", "1e15", "1e-30", "1e-300", "-1e-300", "3e-308",
    "9" * 40, "9" * 5000, "1" + "0" * 400, "-1", "1", "2", "", "+", "-", ".", "1e", "e5", "0x10",
    "1,5", "1.5.5", "--1",
)
#: Characters that have no place in a text input file, or that look like blanks.
CONTROL_CHARS = ("\x07", "\x0b", "\x0c", "\x1b", "\x7f", "\u2028", "\u2029", "\x85", "\u200b",
                 "\ufeff", "\u00a0", "\t", "\r", "\x00", "\u202e")
#: Byte sequences that are not UTF-8 (or a BOM in the middle of the file).
RAW_BYTES = (b"\xff", b"\xe9", b"\xc3", b"\x80", b"\xfe\xff", b"\xef\xbb\xbf", b"\xc0\xaf", b"\xed\xa0\x80")
#: Words put in place of a word: keywords and headers of other places, case changes, typos.
WORDS = ("Via", "Matrix", "System", "Subsystem", "Input", "Output", "Gain=", "Title", "Block",
         "Numer", "Denom", "Continuous", "Discrete", "Extract", "States", "MODE", "Number",
         "Definitions", "FLIGHT VEHICLE INPUT DATA ......", "BATCH MODE INSTRUCTIONS ......",
         "INTERCONNECTION OF SYSTEMS .....", "SYSTEM OF TRANSFER FUNCTIONS ...", "MODAL DATA ...",
         "Retain Matrix :", "Flight Vehicle :", "WITH TWD", "NO TWD", "Gimbaling", "Throttling",
         "Gust", "Force", "Torque", "None", ":", ",", "!", "=", "#", "+I100000", "+I20000",
         "-TVC", "Qc4", "Rc", "TVC", "I11")

_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?")
_WORD = re.compile(rb"[A-Za-z_][A-Za-z0-9_./()=-]*")


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _pick_line(rng: random.Random, lines: list[bytes]) -> int:
    """A line index, non-blank lines preferred."""
    full = [i for i, l in enumerate(lines) if l.strip()]
    return rng.choice(full or list(range(len(lines))))


def _delete_line(rng, data):
    lines = _lines(data)
    i = _pick_line(rng, lines)
    gone = lines.pop(i)
    return b"\n".join(lines), f"delete line {i + 1} {gone[:40]!r}"


def _duplicate_line(rng, data):
    lines = _lines(data)
    i = _pick_line(rng, lines)
    lines.insert(i, lines[i])
    return b"\n".join(lines), f"duplicate line {i + 1}"


def _swap_adjacent(rng, data):
    lines = _lines(data)
    i = _pick_line(rng, lines[:-1]) if len(lines) > 1 else 0
    if i + 1 < len(lines):
        lines[i], lines[i + 1] = lines[i + 1], lines[i]
    return b"\n".join(lines), f"swap lines {i + 1} and {i + 2}"


def _swap_any(rng, data):
    lines = _lines(data)
    i, j = _pick_line(rng, lines), _pick_line(rng, lines)
    lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines), f"swap lines {i + 1} and {j + 1}"


def _move_block(rng, data):
    lines = _lines(data)
    i = _pick_line(rng, lines)
    n = rng.randint(1, 12)
    block = lines[i:i + n]
    del lines[i:i + n]
    j = rng.randint(0, len(lines))
    lines[j:j] = block
    return b"\n".join(lines), f"move lines {i + 1}-{i + len(block)} to {j + 1}"


def _truncate(rng, data):
    cut = rng.randint(0, len(data))
    return data[:cut], f"truncate at byte {cut}"


def _truncate_line(rng, data):
    lines = _lines(data)
    i = _pick_line(rng, lines)
    cut = rng.randint(0, len(lines[i]))
    lines[i] = lines[i][:cut]
    return b"\n".join(lines), f"cut line {i + 1} at column {cut + 1}"


def _replace_number(rng, data):
    hits = list(_NUMBER.finditer(data))
    if not hits:
        return _delete_line(rng, data)
    m = rng.choice(hits)
    new = rng.choice(HOSTILE_NUMBERS).encode()
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + new + data[m.end():], f"line {line}: number {m.group()!r} -> {new!r}"


def _replace_numbers_of_line(rng, data):
    """Every number of one line made the same hostile number (a whole row of 1e308)."""
    lines = _lines(data)
    i = _pick_line(rng, lines)
    new = rng.choice(HOSTILE_NUMBERS).encode()
    lines[i] = _NUMBER.sub(lambda m: new, lines[i])
    return b"\n".join(lines), f"line {i + 1}: every number -> {new!r}"


def _scale_number(rng, data):
    """A number made large or small by its exponent, keeping its digits."""
    hits = list(_NUMBER.finditer(data))
    if not hits:
        return _delete_line(rng, data)
    m = rng.choice(hits)
    exp = rng.choice((-330, -310, -200, 30, 150, 200, 300, 305, 308, 309))
    new = m.group().rstrip(b".") + f"e{exp}".encode() if b"e" not in m.group().lower() else \
        re.sub(rb"[eEdD][+-]?\d+", f"E{exp:+d}".encode(), m.group())
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + new + data[m.end():], f"line {line}: number {m.group()!r} -> {new!r}"


def _replace_word(rng, data):
    hits = list(_WORD.finditer(data))
    if not hits:
        return _delete_line(rng, data)
    m = rng.choice(hits)
    word = m.group()
    how = rng.randrange(4)
    if how == 0:
        new = rng.choice(WORDS).encode()
    elif how == 1:
        new = word.swapcase()
    elif how == 2:
        new = rng.choice(hits).group()          # another word of the file
    else:                                       # a typo
        k = rng.randrange(len(word))
        new = word[:k] + word[k + 1:] if rng.random() < 0.5 else word[:k] + b"x" + word[k:]
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + new + data[m.end():], f"line {line}: word {word[:30]!r} -> {new[:30]!r}"


def _delete_token(rng, data):
    hits = list(_NUMBER.finditer(data)) + list(_WORD.finditer(data))
    if not hits:
        return _delete_line(rng, data)
    m = rng.choice(hits)
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.start()] + data[m.end():], f"line {line}: delete token {m.group()[:30]!r}"


def _duplicate_token(rng, data):
    hits = list(_NUMBER.finditer(data)) + list(_WORD.finditer(data))
    if not hits:
        return _delete_line(rng, data)
    m = rng.choice(hits)
    line = data.count(b"\n", 0, m.start()) + 1
    return data[:m.end()] + b" " + m.group() + data[m.end():], f"line {line}: duplicate token {m.group()[:30]!r}"


def _change_title(rng, data):
    """A dataset title (the line after a header) emptied, made another title, or made long."""
    lines = _lines(data)
    heads = [i for i, l in enumerate(lines[:-1]) if re.match(rb"[A-Z][A-Z ,/&-]{6,}\s*\.{3,}", l)]
    if not heads:
        return _replace_word(rng, data)
    i = rng.choice(heads) + 1
    titles = [lines[h + 1] for h in heads]
    how = rng.randrange(4)
    new = (b"", rng.choice(titles), lines[i] * 40, b"! " + lines[i])[how]
    lines[i] = new
    return b"\n".join(lines), f"title line {i + 1} -> {new[:40]!r}"


def _insert_control(rng, data):
    ch = rng.choice(CONTROL_CHARS).encode("utf-8")
    k = rng.randint(0, len(data))
    line = data.count(b"\n", 0, k) + 1
    return data[:k] + ch + data[k:], f"line {line}: insert {ch!r}"


def _insert_bytes(rng, data):
    b = rng.choice(RAW_BYTES)
    k = rng.randint(0, len(data))
    line = data.count(b"\n", 0, k) + 1
    return data[:k] + b + data[k:], f"line {line}: insert bytes {b!r}"


def _flip_byte(rng, data):
    if not data:
        return data, "flip nothing (empty)"
    k = rng.randrange(len(data))
    new = bytes([data[k] ^ (1 << rng.randrange(8))])
    line = data.count(b"\n", 0, k) + 1
    return data[:k] + new + data[k + 1:], f"line {line}: byte {data[k:k + 1]!r} -> {new!r}"


def _line_ends(rng, data):
    """Some line ends made CRLF or CR (a file edited on two systems), or all of them."""
    lines = _lines(data)
    end = rng.choice((b"\r\n", b"\r", b"\n\r", b"\r\r\n"))
    share = rng.choice((0.1, 0.5, 1.0))
    out = b""
    for k, line in enumerate(lines):
        out += line
        if k < len(lines) - 1:
            out += end if rng.random() < share else b"\n"
    return out, f"{share:.0%} of line ends -> {end!r}"


def _tabs_and_blanks(rng, data):
    lines = _lines(data)
    i = _pick_line(rng, lines)
    how = rng.randrange(3)
    lines[i] = (lines[i].replace(b" ", b"\t"), b"   " + lines[i] + b"   \t", lines[i].replace(b",", b" "))[how]
    return b"\n".join(lines), f"line {i + 1}: blanks changed ({how})"


def _long_line(rng, data):
    """A run of one character or token put into a line, up to and past the
    longest line an input may have (10000 characters)."""
    lines = _lines(data)
    i = _pick_line(rng, lines)
    fill = rng.choice((b" ", b"1", b".", b",", b"1 ", b", 1", b"A", b"-", b"#", b"0"))
    n = rng.choice((500, 4000, 9000, 12000)) // len(fill)
    k = rng.randint(0, len(lines[i]))
    lines[i] = lines[i][:k] + fill * n + lines[i][k:]
    return b"\n".join(lines), f"line {i + 1}: insert {fill!r} x {n} at column {k + 1}"


#: (operator, weight): line level, token level, byte level.
OPERATORS = (
    (_delete_line, 4), (_duplicate_line, 3), (_swap_adjacent, 2), (_swap_any, 1), (_move_block, 1),
    (_truncate, 1), (_truncate_line, 2), (_long_line, 1),
    (_replace_number, 10), (_replace_numbers_of_line, 3), (_scale_number, 4), (_replace_word, 5),
    (_delete_token, 3), (_duplicate_token, 2), (_change_title, 2),
    (_insert_control, 2), (_insert_bytes, 1), (_flip_byte, 1), (_line_ends, 1), (_tabs_and_blanks, 1),
)


def mutate(data: bytes, rng: random.Random, n: int | None = None) -> tuple[bytes, list[str]]:
    """``data`` with ``n`` (default: 1 to 3, mostly 1) random mutations; their descriptions."""
    if n is None:
        n = rng.choice((1, 1, 1, 1, 2, 2, 3))
    ops, weights = zip(*OPERATORS)
    done = []
    for _ in range(n):
        op = rng.choices(ops, weights)[0]
        data, what = op(rng, data)
        done.append(what)
    return data, done


@dataclass
class Mutant:
    """One mutated input: the corpus file it came from and what was done to it."""

    index: int
    source: Path
    data: bytes
    ops: list[str] = field(default_factory=list)

    def describe(self) -> str:
        try:
            src = self.source.relative_to(ROOT)
        except ValueError:
            src = self.source
        return f"#{self.index} {src}: " + "; ".join(self.ops)


def mutants(seed: int, count: int, files: list[Path] | None = None, start: int = 0):
    """Mutants ``start .. start+count-1`` of ``seed`` over ``files`` (default: :func:`corpus`)."""
    files = files if files is not None else corpus()
    cache: dict[Path, bytes] = {}
    for i in range(start, start + count):
        rng = random.Random(f"{seed}:{i}")
        src = rng.choice(files)
        if src not in cache:
            cache[src] = src.read_bytes()
        data, ops = mutate(cache[src], rng)
        yield Mutant(i, src, data, ops)


# ------------------------------------------------------------------- running
#: Errors about the whole file, which have no line to name.
FILE_ONLY = ("the file holds no datasets", "this is not a text file")

FINDINGS = ("internal", "traceback", "nonfinite", "unlocated", "lines", "noise", "exit", "hang", "crash")


class Hang(BaseException):
    """Raised by the per-mutant alarm (a BaseException: the CLI's catch-all does not catch it)."""


def _alarm(signum, frame):
    raise Hang()


@dataclass
class Outcome:
    kind: str            # "ok", "error" or one of FINDINGS
    detail: str          # the error line, or what is wrong
    seconds: float = 0.0


def classify(code, err: str, name: str, folder: Path) -> Outcome:
    """The outcome of ``flixpy run NAME`` that exited with ``code`` and printed ``err``."""
    lines = err.split("\n")        # not splitlines: U+2028 and friends are not line ends here
    if "Traceback" in err:
        return Outcome("traceback", err[-400:])
    if "internal error" in err:
        return Outcome("internal", next(l for l in lines if "internal error" in l))
    errors = [l for l in lines if l.startswith("flixpy: error:")]
    others = [l for l in lines if not l.startswith("flixpy: error:")]
    noisy = [l for l in others if re.search(r"Warning|Error\b|error:|illegal value|\*\*", l)]
    if noisy:
        return Outcome("noise", noisy[0])
    if code == 0 and f"{name}: nothing to run (" in err:
        return Outcome("ok", "nothing to run: no dataset that makes a system (a dispersion file)")
    if code == 0:
        return _check_outputs(folder, name)
    if code != 1:
        return Outcome("exit", f"exit status {code}: {err[-300:]}")
    if len(errors) != 1:
        return Outcome("lines", f"{len(errors)} error lines: {err[-300:]}")
    msg = errors[0][len("flixpy: error: "):]
    if any(ord(c) < 32 or 0x7f <= ord(c) < 0xa0 or c in "\u2028\u2029" for c in msg):
        return Outcome("lines", f"control character in {msg!r}")
    if not msg.startswith(f"{name}:"):
        return Outcome("unlocated", msg)
    if not re.match(rf"{re.escape(name)}:\d+: ", msg) and not any(f in msg for f in FILE_ONLY):
        return Outcome("unlocated", msg)
    return Outcome("error", msg)


def _check_outputs(folder: Path, name: str) -> Outcome:
    import numpy as np

    from flixpy.systems_file import load

    h5 = folder / Path(name).with_suffix(".h5")
    if not h5.exists():
        return Outcome("nonfinite", "exit 0 but no systems file written")
    sf = load(h5)
    for s in sf.systems.values():
        for m in ("A", "B", "C", "D"):
            if not np.all(np.isfinite(getattr(s, m))):
                return Outcome("nonfinite", f"system '{s.title}': {m} is not finite")
    for mx in sf.matrices.values():
        if not np.all(np.isfinite(mx.values)):
            return Outcome("nonfinite", f"matrix '{mx.name}' is not finite")
    return Outcome("ok", f"{len(sf.systems)} systems, {len(sf.matrices)} matrices")


#: Where the mutants run: memory when the machine has it (writes, and fsyncs, cost nothing).
_SCRATCH = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None


class _Native:
    text = ""


@contextlib.contextmanager
def _fd_capture():
    """What native code (LAPACK's error printer, HDF5) writes to file
    descriptors 1 and 2 meanwhile, in ``.text``."""
    got = _Native()
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = [os.dup(1), os.dup(2)]
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield got
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            got.text = tmp.read().decode("utf-8", "replace")


def run_mutant(m: Mutant, timeout: float = 30.0) -> Outcome:
    """Run ``flixpy run`` on the mutant in a fresh folder and classify what it did."""
    from flixpy.cli import main

    folder = Path(tempfile.mkdtemp(prefix="flixpy-fuzz-", dir=_SCRATCH))
    try:
        for c in companions(m.source):
            shutil.copy(c, folder / c.name)
        path = folder / m.source.name
        path.write_bytes(m.data)
        out, err = io.StringIO(), io.StringIO()
        old = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, timeout)
        t0 = time.perf_counter()
        code = None
        try:
            with _fd_capture() as native, contextlib.redirect_stdout(out), \
                    contextlib.redirect_stderr(err):
                try:
                    main(["run", str(path)])
                except SystemExit as exc:
                    code = 0 if exc.code is None else exc.code
        except Hang:
            return Outcome("hang", f"over {timeout:g} s", time.perf_counter() - t0)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        seconds = time.perf_counter() - t0
        outcome = classify(code, err.getvalue() + native.text, m.source.name, folder)
        outcome.seconds = seconds
        return outcome
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# ------------------------------------------------------------- line patterns
def line_patterns():
    """(name, match function) of every pattern the parser applies to a line:
    the line terminals of every grammar, the header, definitions and number
    patterns, and the field patterns of the transformers."""
    from flixpy import datasets as ds, fortran, inp, linelexer, transform
    from flixpy.linelexer import _parser

    out = []
    for cls in ds.KINDS:
        for t in _parser(cls.GRAMMAR).terminals:
            out.append((f"grammar/{cls.GRAMMAR}.lark {t.name}",
                        re.compile(t.pattern.to_regexp(), re.S).fullmatch))
    for mod in (inp, linelexer, fortran):
        for name, v in vars(mod).items():
            if isinstance(v, re.Pattern):
                out.append((f"{mod.__name__}.{name}", v.match))
    src = Path(transform.__file__).read_text()
    for m in re.finditer(r're\.(match|fullmatch|search|split)\(r"((?:[^"\\]|\\.)*)"', src):
        rx = re.compile(m.group(2), re.I)
        out.append((f"flixpy.transform {m.group(2)[:40]}", getattr(rx, m.group(1))))
    return out


def scan_patterns(length: int, threshold: float = 0.01, files=None, starts=None):
    """Patterns that take more than ``threshold`` seconds on a line of
    ``length`` characters: the start of a corpus line (0 to 4 words) and a
    run of one character or token that none of them expects at its end.
    A pattern whose neighbouring parts can match the same text costs time
    quadratic in the line's length there.  ``starts``: the line starts to
    try instead.  Returns [(seconds, pattern, line start, run)]."""
    starts = set(starts or ())
    for path in ([] if starts else files or corpus()):
        for line in path.read_text(errors="replace").split("\n"):
            words = line.split()
            for k in range(min(4, len(words)) + 1):
                starts.add(" ".join(words[:k]))
                starts.add(" ".join(words[:k]) + " ")
    fills = (" ", "1", ".", ",", "a", "A", "#", ":", "=", "0", "-", " 1", "1 ", ". ", "e", "A ")
    patterns = line_patterns()
    slow = {}
    for start in sorted(starts):
        for fill in fills:
            for end in ("x", "!"):
                text = start + fill * ((length - len(start)) // len(fill)) + end
                for name, fn in patterns:
                    seconds = min(_timed(fn, text) for _ in range(2))
                    if seconds > threshold and seconds > slow.get(name, (0.0,))[0]:
                        slow[name] = (seconds, start, fill)
    return sorted(((t, name, start, fill) for name, (t, start, fill) in slow.items()), reverse=True)


def _timed(fn, text) -> float:
    t0 = time.perf_counter()
    fn(text)
    return time.perf_counter() - t0


# ------------------------------------------------------------------ the script
def _worker_init():
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        import resource
        gib = 4 << 30        # a mutant that allocates without limit fails, not the machine
        resource.setrlimit(resource.RLIMIT_AS, (gib, resource.getrlimit(resource.RLIMIT_AS)[1]))
    except (ImportError, ValueError, OSError):
        pass


def _task(args):
    seed, index, timeout = args
    m = next(mutants(seed, 1, start=index))
    return index, run_mutant(m, timeout)


def mask(message: str) -> str:
    """A message with its line numbers, numbers and quoted text masked, for counting kinds."""
    msg = re.sub(r"^[^:]*:\d+: ", "FILE:N: ", message)
    msg = re.sub(r"'[^']*'", "'…'", msg)
    return re.sub(r"\d+(\.\d+)?(e[+-]?\d+)?", "N", msg)


def run_pool(task, args_of, count: int, jobs: int, timeout: float, progress=None, *,
             initializer=None, maxtasksperchild: int = 100, every: int = 100):
    """Outcomes of mutants 0..count-1: {index: Outcome}, ``task(args_of(i))`` giving
    ``(i, Outcome)`` in ``jobs`` forked workers (``initializer``, default
    :func:`_worker_init`).  A worker that dies is a ``crash`` of the mutant it ran; one
    that stops answering a ``hang``, and the pool is made again for the rest.  Progress
    every ``every`` mutants."""
    results: dict[int, Outcome] = {}
    pending = list(range(count))
    ctx = multiprocessing.get_context("fork")
    t0 = time.perf_counter()
    while pending:
        with ctx.Pool(jobs, initializer=initializer or _worker_init,
                      maxtasksperchild=maxtasksperchild) as pool:
            futures = {i: pool.apply_async(task, (args_of(i),)) for i in pending}
            stuck = None
            for i in pending:
                try:
                    _, results[i] = futures[i].get(timeout=timeout * 2 + 60)
                except multiprocessing.TimeoutError:
                    stuck = i
                    results[i] = Outcome("hang", f"worker did not answer in {timeout * 2 + 60:g} s")
                    break
                except Exception as exc:       # the worker died (segfault, out of memory)
                    results[i] = Outcome("crash", f"{type(exc).__name__}: {exc}")
                if progress and len(results) % every == 0:
                    rate = len(results) / (time.perf_counter() - t0)
                    progress(f"{len(results)}/{count} mutants, {rate:.2f}/s, "
                             f"ETA {(count - len(results)) / rate:.0f} s")
            pool.terminate()
        pending = [i for i in pending if i not in results] if stuck is not None else []
    return results


def run_many(seed: int, count: int, jobs: int, timeout: float, progress=None):
    """Outcomes of mutants 0..count-1 of ``seed``: {index: Outcome} (:func:`run_pool`)."""
    return run_pool(_task, lambda i: (seed, i, timeout), count, jobs, timeout, progress)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=3000, help="number of mutants (default 3000)")
    ap.add_argument("--seed", type=int, default=1, help="seed (default 1)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per mutant (default 30)")
    ap.add_argument("--show", action="store_true", help="print the distinct error messages too")
    ap.add_argument("--keep", type=Path, metavar="DIR", help="write the mutants with findings to DIR")
    ap.add_argument("--patterns", action="store_true",
                    help="instead: time every line pattern on long lines that fail it (quadratic ones)")
    args = ap.parse_args(argv)
    if args.patterns:
        from flixpy.limits import MAX_LINE_LENGTH

        slow = scan_patterns(MAX_LINE_LENGTH)
        print(f"{len(line_patterns())} line patterns on lines of {MAX_LINE_LENGTH} characters: "
              f"{len(slow)} over 0.01 s")
        for seconds, name, start, fill in slow:
            print(f"  {seconds:.3f} s  {name}  ({start!r} + {fill!r} ...)")
        return 1 if slow else 0
    log = lambda s: print(s, file=sys.stderr, flush=True)     # noqa: E731
    t0 = time.perf_counter()
    results = run_many(args.seed, args.count, args.jobs, args.timeout, progress=log)
    elapsed = time.perf_counter() - t0
    counts = Counter(o.kind for o in results.values())
    print(f"{args.count} mutants of seed {args.seed} in {elapsed:.0f} s "
          f"({args.jobs} jobs, timeout {args.timeout:g} s):")
    for kind in ("ok", "error") + FINDINGS:
        print(f"  {kind:10s} {counts.get(kind, 0):6d}")
    slow = sorted(results.items(), key=lambda kv: -kv[1].seconds)[:3]
    print("slowest: " + ", ".join(f"#{i} {o.seconds:.2f} s" for i, o in slow))
    messages = Counter(mask(o.detail) for o in results.values() if o.kind == "error")
    print(f"distinct error messages (numbers and quoted text masked): {len(messages)}")
    if args.show:
        for msg, n in messages.most_common():
            print(f"  {n:5d}  {msg}")
    findings = sorted(i for i, o in results.items() if o.kind in FINDINGS)
    for i in findings:
        m = next(mutants(args.seed, 1, start=i))
        print(f"{results[i].kind}: {m.describe()}\n    {results[i].detail}")
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            (args.keep / f"{i:05d}_{m.source.name}").write_bytes(m.data)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
