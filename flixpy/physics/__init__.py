"""flixpy.physics."""
