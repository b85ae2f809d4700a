"""Errors shared by the `reachable-space` subcommands."""


from reachable_space_ros.core.errors import ReachableSpaceError


class CliError(ReachableSpaceError):
    """A user error: printed as one line, exit code 2."""
