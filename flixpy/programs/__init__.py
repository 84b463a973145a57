"""flixpy.programs."""
