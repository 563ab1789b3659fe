"""Command line of the project: ``degwec <command>`` (one module per command, see :mod:`.main`)."""
