"""``python -m flixpy`` is the ``flixpy`` command."""

from .cli import main

main()
