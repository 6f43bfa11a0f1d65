"""The exceptions of the pegasus module."""


class FarmError(RuntimeError):
    """A farm could not start, or its workers failed past recovery; the message is
    the command line's one-line error."""
