"""One error base class for everything the library rejects on purpose.

Command-line tools and nodes catch ``UvgError`` and print its one-line message; any
other exception is a bug and keeps its traceback.
"""


class UvgError(Exception):
    """Base class: a clear, one-line, user-facing error."""


class ParameterError(UvgError):
    """A parameter file or value is invalid. The message names the offending key."""


class ControllerError(UvgError):
    """A controller was handed a state it cannot act on (e.g. non-finite)."""
