"""Errors shared by the `reachable-space` subcommands."""


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""
