"""Subcommands of the ``popbal`` command line; each module has ``register(subparsers)``."""

from popbal.commands import evolve, figure2, fit, ftle, lagrangian, mixture, run, show, steady, sweep

#: Modules registered by :func:`popbal.cli.main`, in the order shown by ``--help``.
COMMANDS = (steady, evolve, lagrangian, ftle, mixture, fit, sweep, run, show, figure2)
