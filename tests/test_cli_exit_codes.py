"""Exit codes as ``flixpy.cli`` promises them: a wrong command line is click's
usage error (exit 2) before any file is read; a problem in the files is one
line ``flixpy: error: ...`` and exit 1.  The library's messages name no
command-line option; the commands add their hints."""

import pytest

from cli_helper import run_cli
from test_report import write_models

OL = "Open-Loop System at T=20 sec"
CL = "Closed-Loop Simulation System at T=20 sec"


@pytest.fixture
def files(tmp_path):
    """A systems file that is garbage (reading it would be exit 1), a good
    one, and a folder."""
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not a systems file\n" * 10)
    good = write_models(tmp_path / "A" / "T20.h5", 20)
    inp = tmp_path / "x.Inp"
    inp.write_text("nothing\n")
    return {"junk": junk, "good": good, "folder": tmp_path / "A", "inp": inp, "tmp": tmp_path}


# (command line, the option click names in its message or None)
BAD_OPTIONS = [
    (["run", "{inp}", "{inp}", "--dataset", "X"], None),
    (["run", "{tmp}/nope.Inp"], None),
    (["list"], None),
    (["show", "{junk}", "--bogus"], None),
    (["convert", "{tmp}/nope.h5", "{tmp}/x.Qdr"], None),
    (["export", "{junk}", "K", "--mat-format", "matlab"], "--mat-format"),
    (["diff", "{junk}", "{junk}", "--rtol", "x"], "--rtol"),
    (["diff", "{junk}", "{junk}", "--rtol", "-1"], "--rtol"),
    (["diff", "{junk}", "{junk}", "--atol", "nan"], "--atol"),
    (["diff", "{junk}", "{junk}", "--relative-to", "row"], "--relative-to"),
    (["freq", "{junk}", OL, "--grid", "1"], "--grid"),
    (["freq", "{junk}", OL, "--grid", "many"], "--grid"),
    (["freq", "{junk}", OL, "--closure", "2"], "--closure"),
    (["freq", "{junk}", OL, "--closure", "plus"], "--closure"),
    (["freq", "{junk}", OL, "--wmin", "0"], "--wmin"),
    (["freq", "{junk}", OL, "--wmax", "inf"], "--wmax"),
    (["freq", "{junk}", OL, "--wmin", "10", "--wmax", "1"], "--wmin"),
    (["freq", "{junk}", OL, "--out", "{tmp}/x.txt"], "--out"),
    (["freq", "{junk}", OL, "--plot", "{tmp}/x.jpg"], "--plot"),
    (["freq", "{junk}", OL, "--phase", "spiral"], "--phase"),
    (["margins", "{junk}", OL, "--grid", "1"], "--grid"),
    (["margins", "{junk}", OL, "--closure", "2"], "--closure"),
    (["margins", "{junk}", OL, "--loop", "1", "--all-loops"], None),
    (["margins", "{junk}", OL, "--require", "{tmp}/none.toml"], "--require"),
    (["sim", "{junk}", CL, "--dt", "0"], "--dt"),
    (["sim", "{junk}", CL, "--t-end", "-1"], "--t-end"),
    (["sim", "{junk}", CL, "--t-end", "nan"], "--t-end"),
    (["sim", "{junk}", CL, "--t-end", "1e9", "--dt", "1e-3"], None),
    (["sim", "{junk}", CL, "--step", "2"], "--step"),
    (["sim", "{junk}", CL, "--step", "2=1@x"], "--step"),
    (["sim", "{junk}", CL, "--pulse", "4=30@1:0"], "--pulse"),
    (["sim", "{junk}", CL, "--method", "rk4"], "--method"),
    (["sim", "{junk}", CL, "--settling-band", "1.5"], "--settling-band"),
    (["sim", "{junk}", CL, "--out", "{tmp}/x.mat"], "--out"),
    (["sweep", "{inp}", "--slosh", "LOX", "--damping", "0.05"], "--damping"),
    (["sweep", "{inp}", "--slosh", "LOX", "--damping", "a:b"], "--damping"),
    (["sweep", "{inp}", "--slosh", "LOX", "--damping", "0.05:0.01"], "--damping"),
    (["sweep", "{inp}", "--slosh", "LOX", "--damping", "0:0.1", "--rtol", "0"], "--rtol"),
    (["sweep", "{inp}", "--damping", "0:0.1"], None),
    (["report", "{folder}", "--grid", "1"], "--grid"),
    (["report", "{folder}", "--closure", "2"], "--closure"),
    (["report", "{folder}", "--t-end", "0"], "--t-end"),
    (["report", "{folder}", "--dt", "-0.01"], "--dt"),
    (["report", "{folder}", "--wmin", "1", "--wmax", "0.1"], "--wmin"),
    (["report", "{folder}", "--dt", "1e-6"], None),
    (["report", "{folder}", "--jobs", "0"], "--jobs"),
]


@pytest.mark.parametrize("argv,option", BAD_OPTIONS,
                         ids=[" ".join(a[:1] + a[3:] if len(a) > 3 else a) for a, _ in BAD_OPTIONS])
def test_a_wrong_command_line_is_exit_2_before_any_file_is_read(capsys, files, argv, option):
    args = [a.format(**files) for a in argv]
    code, out, err = run_cli(capsys, *args)
    assert code == 2, err
    assert out == "" and "Traceback" not in err and "internal error" not in err
    assert "Error:" in err and "Usage: flixpy" in err
    if option is not None:
        assert f"'{option}'" in err, err
    # nothing was written
    assert not any(p.suffix in (".csv", ".png", ".html") for p in files["tmp"].rglob("*"))


def one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("flixpy: error: "), err
    return lines[0]


@pytest.mark.parametrize("argv,what", [
    (["show", "{junk}"], "not a readable flixpy systems file"),
    (["freq", "{junk}", OL, "--loop", "1"], "not a readable flixpy systems file"),
    (["freq", "{good}", "Open Loop", "--loop", "1"], "no system titled 'Open Loop'"),
    (["freq", "{good}", OL, "--grid", "10"], "choose the loop to open with --loop"),
    (["freq", "{good}", OL, "--loop", "bank", "--grid", "10"], "no loop named 'bank'"),
    (["margins", "{good}", CL, "--grid", "10"], "4 inputs and 8 outputs: choose the loops with --loop"),
    (["sim", "{good}", CL, "--step", "9=1"], "input 9 does not exist"),
    (["report", "{tmp}/empty", "--grid", "10"], "run the input files first: flixpy run FOLDER"),
])
def test_a_problem_in_the_files_is_one_line_and_exit_1(capsys, files, argv, what):
    (files["tmp"] / "empty").mkdir()
    args = [a.format(**files) for a in argv]
    code, out, err = run_cli(capsys, *args)
    assert code == 1
    assert what in one_line(err)


def test_a_malformed_requirements_file_is_exit_1(capsys, files):
    req = files["tmp"] / "r.toml"
    req.write_text("[[requirement]\nname = 'x'\n")
    code, out, err = run_cli(capsys, "margins", files["good"], OL, "--grid", "10", "--require", req)
    assert code == 1
    assert str(req) in one_line(err)


def test_the_library_names_no_option(files, tmp_path):
    """The hints about command-line options come from the commands."""
    from flixpy import FlixpyError
    from flixpy.analysis.loops import loop_response
    from flixpy.analysis.report import write_report
    from flixpy.systems_file import load

    with pytest.raises(FlixpyError) as info:
        loop_response(load(files["good"]).system(OL), None, 1)
    assert "--" not in str(info.value) and "choose the loop to open" in str(info.value)
    (tmp_path / "e").mkdir()
    with pytest.raises(FlixpyError) as info:
        write_report(tmp_path / "e", tmp_path / "r.html")
    assert "--" not in str(info.value) and "flixpy run" not in str(info.value)


def test_library_source_names_no_option():
    """No string in the library below the CLI names a command-line option
    (``--out``, ``--loop``, ...): a grep of the source, as the issue asks."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "flixpy"
    found = []
    for path in sorted(root.rglob("*.py")):
        if path.name.startswith("cli") or path.name == "__main__.py":
            continue
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            code = line.split("#")[0]
            for lit in re.findall(r"""(["'])(.*?)(?<!\\)\1""", code):
                if re.search(r"(^|[\s(`'])--[a-z]", lit[1]):
                    found.append(f"{path.relative_to(root)}:{n}: {lit[1]}")
    assert found == []
