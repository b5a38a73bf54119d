"""Benchmarks and evaluation tables (``clr3d bench NAME``; see :mod:`.registry`)."""
