"""Silencing C libraries that print to fd 2 (PortAudio, ALSA, libsndfile's mpg123)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_stderr() -> Iterator[None]:
    """Silence C-level stderr while a library probes something.

    PortAudio prints assertion traces such as ``Expression '...' failed`` for every rejected
    setting, ALSA a line per unusable PCM on initialization, and libsndfile's mpg123 decoder a
    ``[src/libmpg123/...] warning`` when it probes bytes that are not MPEG; our own one-line
    error says what matters. Only fd 2 is redirected, and only for the duration of the probe.
    """
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
        finally:
            os.close(devnull)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
