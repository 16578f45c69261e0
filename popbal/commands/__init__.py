"""Subcommands of the ``popbal`` command line; each module has ``register(subparsers)``."""

from popbal.commands import evolve, figure2, run, show, steady

#: Modules registered by :func:`popbal.cli.main`, in the order shown by ``--help``.
COMMANDS = (steady, evolve, run, show, figure2)
