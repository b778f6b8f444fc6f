"""`CLIError`: the one error type subcommands raise for the `lab` command to print.

A leaf module (imports nothing from the lab), so that `lab.cli` and the subcommand modules
it loads never need to import each other.
"""


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""
