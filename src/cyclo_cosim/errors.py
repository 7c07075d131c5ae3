"""Errors that the CLI reports as a one-line message with exit code 2 (bad input)."""


class CliError(Exception):
    """Bad input from the user: the message names the file, key, instance or variable."""
