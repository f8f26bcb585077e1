"""Output files written under a temporary name beside the target, renamed onto it at the end.

A failed or interrupted run then never leaves half a file where an old one stood: the old file
stays until :meth:`ReplacedFile.commit`, and :meth:`ReplacedFile.discard` removes the
temporary one.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from pathlib import Path
from typing import TextIO

from sslviz.errors import SslvizError


def writes_in_place(path: Path) -> bool:
    """True when ``path`` cannot be replaced by a rename and is written as it is.

    That is an existing file that is not a regular one (``/dev/stdout``, ``/dev/null``, a
    FIFO), or the very file this process has as stdout or stderr (``--csv /dev/stdout >
    out.txt``): renaming onto it would leave our own descriptor on the old, unlinked file.
    """
    try:
        st = os.stat(path)
    except OSError:
        return False  # missing (or a dangling link): created through a temporary file
    if not stat.S_ISREG(st.st_mode):
        return True
    for fd in (1, 2):
        try:
            if os.path.samestat(st, os.fstat(fd)):
                return True
        except OSError:
            continue
    return False


def _is_stdout(path: Path) -> bool:
    try:
        return os.path.samestat(os.stat(path), os.fstat(1))
    except OSError:
        return False


class ReplacedFile:
    """``path`` written as ``.NAME.XXXXXXXX.tmp`` in the target's folder (links resolved).

    The temporary file is created at once (exclusively; the mode of an existing target, else
    0o666 under the umask, as ``open(path, "w")`` gives). ``in_place``: see
    :func:`writes_in_place`, or a writable file in a folder where we may not create one; then
    ``write_path`` is ``path`` and commit/discard do nothing.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.in_place = writes_in_place(self.path)
        self._fd: int | None = None
        self._target = self.path
        if self.in_place:
            self.write_path = self.path
            return
        # Through symlinks: the link stays a link and its target gets the new contents.
        self._target = Path(os.path.realpath(self.path))
        try:
            mode = stat.S_IMODE(os.stat(self._target).st_mode)
        except OSError:
            mode = None
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
        while True:
            temp = self._target.with_name(f".{self._target.name}.{secrets.token_hex(4)}.tmp")
            try:
                self._fd = os.open(temp, flags, 0o666)
                break
            except FileExistsError:
                continue
            except PermissionError:
                if mode is not None and os.access(self._target, os.W_OK):
                    # A writable file in a folder that takes no new files: as open(path, "w").
                    self.in_place, self.write_path = True, self.path
                    return
                raise SslvizError(f"{self.path}: cannot write (permission denied)") from None
            except OSError as exc:
                raise SslvizError(f"{self.path}: cannot write ({exc.strerror})") from None
        self.write_path = temp
        if mode is not None:
            os.chmod(self._fd, mode)

    def open_text(self) -> TextIO:
        """The file to write, as text with no newline translation."""
        if self._fd is None and self.in_place and _is_stdout(self.path):
            # Our own stdout (``--csv /dev/stdout > out.txt``): through its descriptor, so the
            # rows and what the command prints after them share one file offset.
            return os.fdopen(os.dup(1), "w", newline="")
        if self._fd is None:
            return self.path.open("w", newline="")
        fd, self._fd = self._fd, None
        return os.fdopen(fd, "w", newline="")

    def release(self) -> None:
        """Close our descriptor of the temporary file, for a writer that opens it by name."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def commit(self) -> None:
        """Rename the finished temporary file onto the target."""
        self.release()
        if self.in_place:
            return
        try:
            os.replace(self.write_path, self._target)
        except OSError as exc:
            self.discard()
            raise SslvizError(f"{self.path}: cannot write ({exc.strerror})") from None

    def discard(self) -> None:
        """Remove the temporary file; the target is left as it was."""
        self.release()
        if not self.in_place:
            with contextlib.suppress(OSError):
                os.unlink(self.write_path)
