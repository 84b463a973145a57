"""Every flixpy module and name that README.md and docs/*.md mention exists
(issue 23, "Docs that drifted").

Read from the pages' code blocks and inline code:

- dotted names ``flixpy.a.b.c``: the longest importable module prefix, then
  each further part an attribute of what precedes it;
- the imports of every ```python block (and of inline code that is an
  import): ``import flixpy.x``, ``from flixpy.x import a, b`` (each name an
  attribute or a submodule), and relative imports resolved against the file
  the block says it belongs to (a fence ```` ```python file=flixpy/x.py ````);
- ``alias.name`` in a block, where the block bound ``alias`` to a flixpy
  module by an import (``from flixpy import datasets as ds`` ... ``ds.FlightVehicle``);
- inline code that names a module by its last part (``programs.call_program``,
  ``rigid.vehicle_inertia``): the name exists in a flixpy module of that name.

A page may show code that it adds to flixpy (docs/adding_a_dataset_kind.md adds
``flixpy/programs/static_gain.py`` and the class ``StaticGain`` to ``flixpy/datasets.py``):
what the top level of a ``file=`` block defines, and a module such a block is the
whole of, count as existing on that page.

Also: inline ``NAME = value`` of a flixpy constant has the constant's value
(``CHECK_TOL = 1e-9``), a heading that names a source file names one that
exists, and the two statements issue 23 found drifted (what ``call_program``
catches; the frequency-response check's tolerance) say what the code does.
"""

from __future__ import annotations

import ast
import importlib
import re
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

FENCE = re.compile(r"^```([^\n]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
INLINE = re.compile(r"(`+)(?!`)(.+?)(?<!`)\1(?!`)", re.DOTALL)
DOTTED = re.compile(r"(?<![\w./-])flixpy(?:\.[A-Za-z_]\w*)+")
SHORT = re.compile(r"(?<![\w./-])([a-z_][a-z0-9_]*)((?:\.[A-Za-z_]\w*)+)")
#: ``name.ext`` in inline code is a file, not a module's attribute
FILE_SUFFIXES = {"py", "lark", "toml", "md", "json", "csv", "h5", "hdf5", "Qdr", "qdr", "Inp",
                 "inp", "m", "mat", "png", "html", "txt", "log"}


def flixpy_modules_by_last_part() -> dict[str, list[str]]:
    """``{"lqr": ["flixpy.programs.lqr", "flixpy.tuning.lqr"], ...}`` from the source tree."""
    out: dict[str, list[str]] = {}
    for f in sorted((ROOT / "flixpy").rglob("*.py")):
        parts = f.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":            # runs the command line when imported
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) > 1:
            out.setdefault(parts[-1], []).append(".".join(parts))
    return out


def _relative_name(p: Path) -> str:
    return str(p.relative_to(ROOT))


def split_page(text: str):
    """The page's fenced blocks as ``(info string, body, line)`` and its
    inline code spans as ``(text, line)``."""
    blocks, prose, last = [], [], 0
    for m in FENCE.finditer(text):
        prose.append((text[last:m.start()], text.count("\n", 0, last) + 1))
        blocks.append((m.group(1).strip(), m.group(2), text.count("\n", 0, m.start(2)) + 1))
        last = m.end()
    prose.append((text[last:], text.count("\n", 0, last) + 1))
    spans = []
    for chunk, first in prose:
        for m in INLINE.finditer(chunk):
            spans.append((m.group(2), first + chunk.count("\n", 0, m.start())))
    return blocks, spans


def block_module(info: str) -> str | None:
    """The module a ```python block belongs to (``file=flixpy/x.py``), or None."""
    m = re.search(r"\bfile=(\S+)\.py\b", info)
    return m.group(1).replace("/", ".") if m else None


def _module(name: str) -> types.ModuleType | None:
    """``name`` imported, or None when no such module exists (an error inside
    an existing module is raised: it is not a missing name)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (name == exc.name or name.startswith(exc.name + ".")):
            return None
        raise


def resolve(dotted: str, created: frozenset = frozenset()) -> str | None:
    """None when ``dotted`` names a module or an object (or what the page
    itself creates, ``created``); else what is missing."""
    if any(dotted == c or dotted.startswith(c + ".") for c in created):
        return None
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        obj = _module(".".join(parts[:k]))
        if obj is not None:
            break
    else:
        return f"no module {parts[0]}"
    for j in range(k, len(parts)):
        if hasattr(obj, parts[j]):
            obj = getattr(obj, parts[j])
        elif isinstance(obj, types.ModuleType) and _module(f"{obj.__name__}.{parts[j]}") is not None:
            obj = importlib.import_module(f"{obj.__name__}.{parts[j]}")
        else:
            return f"{'.'.join(parts[:j])} has no {parts[j]!r}"
    return None


def _absolute(node: ast.ImportFrom, package: str | None) -> str | None:
    """The module an ImportFrom names; None when relative without a package."""
    if not node.level:
        return node.module
    if package is None:
        return None
    base = package.split(".")[:-node.level]
    return ".".join(base + ([node.module] if node.module else []))


def names_in_code(code: str, package: str | None):
    """``(dotted name, line offset, how)`` for the flixpy names a piece of
    Python mentions; unparsable code is read for dotted names only."""
    found = [(m.group(0), code.count("\n", 0, m.start()), "named")
             for m in DOTTED.finditer(code)]
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return found
    aliases = {}                              # name bound by an import -> dotted flixpy name
    for node in ast.walk(tree):
        line = getattr(node, "lineno", 1) - 1
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "flixpy":
                    found.append((a.name, line, "imported"))
                    if a.asname:
                        aliases[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(node, package)
            if module is None:
                found.append((f"{'.' * node.level}{node.module or ''}", line,
                              "a relative import in a block that names no file=flixpy/....py"))
                continue
            if module.split(".")[0] != "flixpy":
                continue
            found.append((module, line, "imported from"))
            for a in node.names:
                if a.name != "*":
                    found.append((f"{module}.{a.name}", line, "imported"))
                    aliases[a.asname or a.name] = f"{module}.{a.name}"
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases):
            target = aliases[node.value.id]
            if isinstance(_module(target), types.ModuleType):
                found.append((f"{target}.{node.attr}", node.lineno - 1, f"used as {node.value.id}.{node.attr}"))
    return found


def created_by(blocks) -> frozenset:
    """What the page's ``file=flixpy/....py`` blocks add to flixpy: their
    top-level classes, functions and assignments, and a module that does not
    exist yet (the block is the whole new file)."""
    made = set()
    for info, body, _ in blocks:
        module = block_module(info)
        if module is None or module.split(".")[0] != "flixpy":
            continue
        if _module(module) is None:
            made.add(module)
        try:
            tree = ast.parse(body)
        except SyntaxError:
            continue
        for node in tree.body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                made.add(f"{module}.{node.name}")
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                    if isinstance(t, ast.Name):
                        made.add(f"{module}.{t.id}")
    return frozenset(made)


def mentions(page: Path):
    """``(dotted name, line, how)`` for every flixpy name the page mentions,
    and what the page itself adds to flixpy (:func:`created_by`)."""
    blocks, spans = split_page(page.read_text(encoding="utf-8"))
    out = []
    for info, body, line in blocks:
        if info.split()[:1] in (["python"], ["py"], ["pycon"]):
            out += [(n, line + k, how) for n, k, how in names_in_code(body, block_module(info))]
        else:
            out += [(m.group(0), line + body.count("\n", 0, m.start()), "named")
                    for m in DOTTED.finditer(body)]
    for text, line in spans:
        code = text.strip()
        if code.startswith(("from ", "import ")):
            out += [(n, line, how) for n, _, how in names_in_code(code, None)]
        else:
            out += [(m.group(0), line, "named") for m in DOTTED.finditer(code)]
    return out, created_by(blocks)


def short_mentions(page: Path):
    """``(text, line, candidate dotted names)`` for the page's inline code of
    the form ``module.name`` where ``module`` is the last part of a flixpy
    module (one of the candidates must exist)."""
    modules = flixpy_modules_by_last_part()
    _, spans = split_page(page.read_text(encoding="utf-8"))
    out = []
    for text, line in spans:
        for m in SHORT.finditer(text):
            head, tail = m.group(1), m.group(2)
            if head in modules and tail.split(".")[1] not in FILE_SUFFIXES:
                out.append((m.group(0), line, [f"{c}{tail}" for c in modules[head]]))
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: _relative_name(p))
def test_every_flixpy_name_the_page_mentions_exists(page):
    missing = []
    found, created = mentions(page)
    for name, line, how in found:
        if how.startswith("a relative import"):
            missing.append(f"{page.relative_to(ROOT)}:{line}: {name}: {how}")
            continue
        problem = resolve(name, created)
        if problem:
            missing.append(f"{page.relative_to(ROOT)}:{line}: {name} ({how}): {problem}")
    for text, line, candidates in short_mentions(page):
        problems = [resolve(c, created) for c in candidates]
        if all(problems):
            missing.append(f"{page.relative_to(ROOT)}:{line}: `{text}`: " + "; ".join(problems))
    assert not missing, "\n".join(missing)


def test_the_pages_mention_names():
    """The reader finds what it should: a page's names are really read."""
    everything = {n for page in PAGES for n, _, _ in mentions(page)[0]}
    for name in ("flixpy.runner.Rebuilder", "flixpy.datasets.FlightVehicle",
                 "flixpy.analysis.margins.loop_margins", "flixpy.spectrum.spectrum",
                 "flixpy.programs.call_program", "flixpy.cli_common.SYSTEMS"):
        assert name in everything, name
    assert len(everything) > 60
    short = {t for page in PAGES for t, _, _ in short_mentions(page)}
    assert {"programs.call_program", "rigid.vehicle_inertia", "lqr.lqr_design"} <= short
    assert not any(t.endswith(".py") for t in short)


def test_the_reader_catches_a_missing_name(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("Use `flixpy.analysis.nothing_here` or\n\n```python file=flixpy/cli_x.py\n"
                    "from flixpy.runner import Rebuilder, NoSuchThing\nfrom .nomodule import f\n"
                    "from flixpy import datasets as ds\nds.NoSuchKind\n```\n")
    found, created = mentions(page)
    assert created == frozenset({"flixpy.cli_x"})      # the new file the block is
    got = {(n, line): resolve(n) for n, line, _ in found}
    assert got[("flixpy.analysis.nothing_here", 1)] == "flixpy.analysis has no 'nothing_here'"
    assert got[("flixpy.runner.NoSuchThing", 4)] == "flixpy.runner has no 'NoSuchThing'"
    assert got[("flixpy.nomodule", 5)] == "flixpy has no 'nomodule'"
    assert got[("flixpy.datasets.NoSuchKind", 7)] == "flixpy.datasets has no 'NoSuchKind'"
    assert got[("flixpy.runner.Rebuilder", 4)] is None
    page.write_text("`programs.no_such_program`, `lqr.lqr_design`, `runner.py`\n")
    (one, _, c1), (two, _, c2) = short_mentions(page)
    assert one == "programs.no_such_program" and resolve(c1[0]) == "flixpy.programs has no 'no_such_program'"
    assert two == "lqr.lqr_design" and sorted(c2) == ["flixpy.programs.lqr.lqr_design",
                                                      "flixpy.tuning.lqr.lqr_design"]


CONSTANT = re.compile(r"^([A-Z][A-Z0-9_]{2,})\s*=\s*(.+)$")


def test_documented_constants_have_their_values():
    """Inline code ``NAME = value`` (``CHECK_TOL = 1e-9``) where NAME is a
    module-level constant of flixpy: the constant has that value."""
    constants: dict[str, list] = {}
    for names in flixpy_modules_by_last_part().values():
        for name in names:
            module = importlib.import_module(name)
            for key, value in vars(module).items():
                if CONSTANT.match(f"{key} = x") and not isinstance(value, types.ModuleType):
                    constants.setdefault(key, []).append((name, value))
    wrong, checked = [], 0
    for page in PAGES:
        for text, line in split_page(page.read_text(encoding="utf-8"))[1]:
            m = CONSTANT.match(text.strip())
            if m is None or m.group(1) not in constants:
                continue
            documented = ast.literal_eval(m.group(2))
            checked += 1
            if all(value != documented for _, value in constants[m.group(1)]):
                wrong.append(f"{page.relative_to(ROOT)}:{line}: `{text}`, but "
                             + ", ".join(f"{n}.{m.group(1)} = {v!r}" for n, v in constants[m.group(1)]))
    assert not wrong, "\n".join(wrong)
    assert checked >= 3


def test_call_program_guard_is_documented_whole():
    """docs/architecture.md lists what ``call_program`` turns into a located
    error: exactly :data:`flixpy.programs.NUMERICAL_FAILURES`."""
    from flixpy.programs import NUMERICAL_FAILURES

    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    m = re.search(r"`programs\.NUMERICAL_FAILURES`:([^)]*)\)", text)
    assert m, "docs/architecture.md does not list programs.NUMERICAL_FAILURES"
    assert set(re.findall(r"`(\w+)`", m.group(1))) == {e.__name__ for e in NUMERICAL_FAILURES}


def test_headings_name_files_that_exist():
    """A heading that names a source file (``## 5. Stability classification
    (`spectrum.py`)``) names one that exists: under flixpy/ as written, or by
    its bare name anywhere in flixpy/ (a page may add one: its ``file=`` block)."""
    sources = {f.name for f in (ROOT / "flixpy").rglob("*.py")}
    wrong = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        made = {info.split("file=")[1].split()[0] for info, _, _ in split_page(text)[0] if "file=" in info}
        for k, line in enumerate(text.splitlines(), start=1):
            if not line.startswith("#"):
                continue
            for name in re.findall(r"`([\w/]+\.py)`", line):
                if name in made or (ROOT / name).is_file() or ("/" not in name and name in sources):
                    continue
                wrong.append(f"{page.relative_to(ROOT)}:{k}: {line.strip()!r}: no file {name}")
    assert not wrong, "\n".join(wrong)


def test_freq_accuracy_check_states_the_codes_tolerance():
    """docs/analysis.md section 1, step 4 (the accuracy check of every call)
    gives the code's tolerance, :data:`flixpy.analysis.freq.CHECK_TOL`."""
    from flixpy.analysis.freq import CHECK_TOL

    text = (ROOT / "docs" / "analysis.md").read_text(encoding="utf-8")
    step = re.search(r"^4\. \*\*Accuracy check on every call\.\*\*(.*?)\*\*Fallback:\*\*",
                     text, re.MULTILINE | re.DOTALL)
    assert step, "docs/analysis.md section 1 has no step '4. **Accuracy check on every call.**'"
    stated = re.findall(r"`CHECK_TOL = ([^`]+)`", step.group(1))
    assert [float(v) for v in stated] == [CHECK_TOL], step.group(1)
