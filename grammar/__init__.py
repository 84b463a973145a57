"""The lark grammars of the Flixan dataset kinds, shipped as package data
(installed as ``flixpy.grammar``)."""
