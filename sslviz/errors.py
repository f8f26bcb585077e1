"""The one exception type the CLI turns into a one-line error and exit status 2."""


class SslvizError(Exception):
    """Bad input at an edge: a file, a geometry, a device or a flag.

    The message is one line that names the thing and the problem.
    """


def one_line(exc: BaseException) -> str:
    """``exc``'s message on one line (whitespace runs collapsed), or its type name if empty."""
    return " ".join(str(exc).split()) or type(exc).__name__
