"""Exceptions that carry a message meant for the user."""


class InputError(ValueError):
    """Bad user input: the message names the bad value. The CLI prints it and exits 2."""
