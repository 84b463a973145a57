"""Run the flixpy command line in-process and capture what it prints."""

import pytest

from flixpy.cli import main


def run_cli(capsys, *args):
    """Return (exit status, stdout, stderr) of ``flixpy ARGS``."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
    out, err = capsys.readouterr()
    code = info.value.code
    return (0 if code is None else code), out, err
