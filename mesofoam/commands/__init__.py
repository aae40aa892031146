"""Subcommands of the ``mesofoam`` CLI, one module each (see ``mesofoam.cli``)."""
