"""The structure the code keeps: layers that import only downward, and dataset
kinds that are whole (grammar, transformer, program, batch keyword, docs).

The layer rules are read from the source with ``ast`` (every import, also
those inside functions), so they hold without anything being run."""

import ast
from pathlib import Path

import pytest

from flixpy import datasets as ds
from flixpy.linelexer import _parser
from flixpy.programs import PROGRAMS
from flixpy.transform import TRANSFORMERS, batch_keywords

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flixpy"

PARSING = ("flixpy.inp", "flixpy.transform", "flixpy.linelexer", "flixpy.datasets", "flixpy.parameters")
STORE = ("flixpy.model", "flixpy.systems_file", "flixpy.io_hdf5", "flixpy.io_text")
#: The command line: ``flixpy/cli.py``, its command modules ``flixpy/cli_*.py``
#: and ``__main__``.
CLI = ("flixpy.__main__", "flixpy.cli") + tuple(sorted(
    f"flixpy.{p.stem}" for p in PACKAGE.glob("cli_*.py")))

#: (rule, the modules it is about, what they must not import).  A name covers
#: the module and, for a package, everything in it.
RULES = [
    ("physics imports nothing of flixpy", ("flixpy.physics",), ("flixpy",)),
    ("parsing never imports programs, the store, the runner or analysis", PARSING,
     ("flixpy.programs", "flixpy.runner", "flixpy.analysis", "flixpy.dispersion") + STORE),
    ("programs never import analysis or the runner", ("flixpy.programs",),
     ("flixpy.analysis", "flixpy.runner")),
    ("analysis never imports the CLI", ("flixpy.analysis",), CLI),
    ("analysis, programs and the runner never import tuning",
     ("flixpy.analysis", "flixpy.programs", "flixpy.runner"), ("flixpy.tuning",)),
    ("tuning never imports the CLI", ("flixpy.tuning",), CLI),
    ("the model and the store never import parsing, programs, the runner or analysis", STORE,
     PARSING + ("flixpy.programs", "flixpy.runner", "flixpy.analysis")),
    ("nothing but the CLI imports the CLI", ("flixpy",), CLI),
    ("only the CLI imports the dispersion engine", ("flixpy",), ("flixpy.dispersion",)),
]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(source: str, module: str, is_package: bool) -> list[tuple[int, set[str]]]:
    """(line, modules) of every import statement of ``module``, with absolute
    names (``from X import y`` names X and X.y, which may be a module)."""
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.append((node.lineno, {a.name for a in node.names}))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            found.append((node.lineno, {target} | {f"{target}.{a.name}" for a in node.names}))
    return found


def covers(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def violations(sources) -> list[str]:
    """``sources``: (module name, is package, source text).  One line per
    import statement that breaks a rule."""
    out = []
    for module, is_package, text in sources:
        for rule, about, forbidden in RULES:
            if not any(covers(module, a) for a in about):
                continue
            if rule.startswith(("nothing but the CLI", "only the CLI")) and any(
                    covers(module, c) for c in CLI + forbidden):
                continue                        # the CLI, and the package within itself
            for line, names in imports(text, module, is_package):
                # a module may import its own part (physics its units), unless the
                # forbidden name is more specific than that part (the CLI in "flixpy")
                bad = sorted(n for n in names for f in forbidden if covers(n, f)
                             and not any(covers(n, a) and len(a) >= len(f) for a in about))
                if bad:
                    out.append(f"{module}:{line} imports {bad[0]}: {rule}")
    return out


def package_sources():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield module_name(path), path.name == "__init__.py", path.read_text()


def test_layers():
    assert violations(package_sources()) == []


@pytest.mark.parametrize("module,is_package,text,rules", [
    ("flixpy.physics.aero", False, "from ..errors import FlixpyError\n", 1),
    ("flixpy.transform", False, "def f():\n    from .systems_file import load\n", 1),
    ("flixpy.programs", True, "from ..runner import Executor\n", 1),
    ("flixpy.programs.lqr", False, "import flixpy.analysis.margins\n", 1),
    ("flixpy.analysis.report", False, "from .. import cli_common\n", 2),   # analysis; not CLI
    ("flixpy.diff", False, "from .cli import main\n", 1),
    ("flixpy.model", False, "from .inp import parse_file\n", 1),
    ("flixpy.analysis.report", False, "from ..dispersion.run import run\n", 1),
    ("flixpy.parameters", False, "from .runner import Rebuilder\n", 1),
])
def test_the_layer_check_sees_a_broken_rule(module, is_package, text, rules):
    assert len(violations([(module, is_package, text)])) == rules


# ------------------------------------------------------------ dataset kinds
def kind_problems(cls, docs: str) -> list[str]:
    """What a dataset kind lacks (empty: it is whole).  ``docs`` is the text
    of docs/input_format.md, whose table must list the kind's header."""
    name, out = cls.__name__, []
    try:
        terminals = {t.name for t in _parser(cls.GRAMMAR).terminals}
    except Exception as exc:                               # noqa: BLE001 - any failure is the finding
        return [f"{name}: grammar {cls.GRAMMAR!r} does not load: {exc}"]
    transformer = TRANSFORMERS.get(cls)
    if transformer is None:
        out.append(f"{name} has no transformer")
    elif not terminals <= set(transformer.DESCRIBE):
        out.append(f"{name}: lines without a description: {sorted(terminals - set(transformer.DESCRIBE))}")
    if cls.NOT_RUNNABLE:
        if cls in PROGRAMS or cls.BATCH_KEYWORDS:
            out.append(f"{name} is marked not runnable but has a program or batch keywords")
    else:
        if cls not in PROGRAMS:
            out.append(f"{name} has no program and is not marked not runnable")
        if not cls.BATCH_KEYWORDS:
            out.append(f"{name} has no batch keyword")
    if f"`{cls.HEADER}`" not in docs:
        out.append(f"docs/input_format.md does not list {cls.HEADER}")
    return out


def test_every_dataset_kind_is_whole():
    docs = (ROOT / "docs" / "input_format.md").read_text()
    assert [p for cls in ds.KINDS for p in kind_problems(cls, docs)] == []
    headers = [cls.HEADER for cls in ds.KINDS]
    assert len(set(headers)) == len(headers)
    grammars = sorted(p.stem for p in (ROOT / "grammar").glob("*.lark"))
    assert sorted(cls.GRAMMAR for cls in ds.KINDS) == grammars       # no grammar without a kind
    assert set(PROGRAMS) <= set(ds.KINDS) and set(TRANSFORMERS) <= set(ds.KINDS)
    words = [" ".join(k.lower().split()) for cls in ds.KINDS for k in cls.BATCH_KEYWORDS]
    assert len(set(words)) == len(words) == len(batch_keywords()) - 1     # one kind per keyword
