"""The ``rigidpts`` command line: one module per command, wired in :mod:`rigidpts.cli.main`."""
