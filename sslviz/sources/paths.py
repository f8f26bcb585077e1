"""Input paths: is it a regular file we may read (names print safely with
:func:`sslviz.errors.printable`)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from sslviz.errors import SslvizError, one_line


def regular_file_size(path: Path, name: str) -> int:
    """The size of ``path`` in bytes, after checking it is a regular file we may read.

    libsndfile is never given anything else: opening a FIFO blocks until a writer comes.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SslvizError(f"{name}: no such file") from None
    except NotADirectoryError:
        raise SslvizError(f"{name}: no such file (a part of the path is not a directory)") from None
    except PermissionError:
        raise SslvizError(f"{name}: permission denied (cannot look into its folder)") from None
    except OSError as exc:
        raise SslvizError(f"{name}: cannot be read ({exc.strerror or one_line(exc)})") from None
    kinds = {
        stat.S_ISDIR: "is a directory, not a recording",
        stat.S_ISFIFO: "is a FIFO (named pipe), not a regular file; give a recording on disk",
        stat.S_ISCHR: "is a character device, not a regular file",
        stat.S_ISBLK: "is a block device, not a regular file",
        stat.S_ISSOCK: "is a socket, not a regular file",
    }
    for test, what in kinds.items():
        if test(st.st_mode):
            raise SslvizError(f"{name}: {what}")
    if not stat.S_ISREG(st.st_mode):
        raise SslvizError(f"{name}: not a regular file")
    try:
        with open(path, "rb"):
            pass
    except PermissionError:
        raise SslvizError(f"{name}: permission denied") from None
    except OSError as exc:
        raise SslvizError(f"{name}: cannot be read ({exc.strerror or one_line(exc)})") from None
    if st.st_size == 0:
        raise SslvizError(f"{name}: is empty (0 bytes)")
    return st.st_size
