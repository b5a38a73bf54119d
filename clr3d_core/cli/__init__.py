"""The ``clr3d`` command line: one module per subcommand, registered in :mod:`.main`."""
