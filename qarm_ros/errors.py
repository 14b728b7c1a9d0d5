"""The one error a node reports in one line, without a traceback."""


class UserError(Exception):
    """A mistake in how a node was started (bad file, bad parameter): one line, no traceback."""
