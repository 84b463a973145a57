"""The command line: help, results on stdout, logs on stderr, exit codes."""

import pytest

import flixpy
from cli_helper import run_cli
from conftest import T20_INP, T82_SEED

COMMANDS = ["run", "list", "show", "convert", "export", "diff"]


@pytest.mark.parametrize("cmd", COMMANDS)
def test_help(capsys, cmd):
    code, out, err = run_cli(capsys, cmd, "--help")
    assert code == 0 and "Usage: flixpy " + cmd in out


def test_top_level_help_lists_commands(capsys):
    code, out, err = run_cli(capsys, "--help")
    assert code == 0
    for cmd in COMMANDS:
        assert cmd in out


def test_usage_errors_exit_2(capsys):
    assert run_cli(capsys, "list")[0] == 2                       # missing argument
    assert run_cli(capsys, "frobnicate")[0] == 2                 # unknown command
    assert run_cli(capsys, "diff", T20_INP, T20_INP, "--rtol", "x")[0] == 2


def test_list(capsys):
    code, out, err = run_cli(capsys, "list", T82_SEED)
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert len(lines) == 20
    assert lines[0].split(None, 2) == ["1", "batch", lines[0].split(None, 2)[2]]
    assert any("modal data" in l and "Pitch Flex Modes" in l for l in lines)


def test_run_show_convert_diff_export(capsys, t20_copy, tmp_path):
    code, out, err = run_cli(capsys, "run", t20_copy)
    assert code == 0, err
    assert "[1/15] flight vehicle" in err              # progress on stderr
    assert out.strip().startswith(str(t20_copy))       # the result line on stdout
    h5, qdr = t20_copy.with_suffix(".h5"), t20_copy.with_suffix(".Qdr")
    assert h5.exists() and qdr.exists()
    for name in ("pitch_rb_t20.m", "later_rb_t20.m", "plant_t20.m"):
        assert (t20_copy.parent / name).exists()

    code, out, err = run_cli(capsys, "show", h5)
    assert code == 0 and "Augmented Pitch Design Model" in out and "Kq_t20" in out
    code, out, err = run_cli(capsys, "show", h5, "Pitch Design Model")
    assert code == 0 and "3 states" in out and "eigenvalues:" in out
    ev = flixpy.open_systems(h5).system("Pitch Design Model").eigenvalues()
    assert f"{ev[0].real: .6g}" in out

    back = tmp_path / "back.h5"
    assert run_cli(capsys, "convert", qdr, back)[0] == 0
    code, out, err = run_cli(capsys, "diff", h5, back)
    assert code == 0 and out == ""

    sf = flixpy.open_systems(qdr)
    sys_ = sf.system("Pitch Design Model")
    sys_.A[0, 1] *= 1 + 1e-6
    from flixpy.systems_file import save
    save(sf, tmp_path / "moved.Qdr")
    code, out, err = run_cli(capsys, "diff", h5, tmp_path / "moved.Qdr")
    assert code == 1 and "Pitch Design Model" in out
    code, out, err = run_cli(capsys, "diff", h5, tmp_path / "moved.Qdr", "--rtol", "1e-5")
    assert code == 0

    outdir = tmp_path / "m"
    code, out, err = run_cli(capsys, "export", h5, "Pitch Design Model", "Kq_t20", "--out-dir", outdir)
    assert code == 0 and len(out.splitlines()) == 2


def test_run_missing_file_is_usage_error(capsys, tmp_path):
    assert run_cli(capsys, "run", tmp_path / "nope.Inp")[0] == 2


def test_show_unknown_title(capsys, t20_copy):
    run_cli(capsys, "run", t20_copy)
    code, out, err = run_cli(capsys, "show", t20_copy.with_suffix(".h5"), "Pitch Desing Model")
    assert code == 1 and "did you mean 'Pitch Design Model'" in err and "Traceback" not in err
