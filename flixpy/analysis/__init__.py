"""flixpy.analysis."""
