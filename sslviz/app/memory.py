"""An allocator setting for the replay command (its entry point opts in; a library never does)."""

from __future__ import annotations

import ctypes


def keep_freed_memory() -> bool:
    """glibc: serve allocations up to 32 MB from the heap and keep freed memory for reuse.

    Process-wide, so only ``sslviz replay``'s entry point calls it. Replay allocates and frees
    the same few-MB arrays for every block; by default glibc hands them back to the kernel
    (unmap, heap trim) and takes them again, page-faulting every time. Measured on a 60-s
    replay: 43k -> 24k page faults, the engine's 21k -> 3.5k. Memory is returned at exit.
    False where there is no glibc ``mallopt``.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
    return bool(mallopt(m_mmap_threshold, 32 << 20)) and bool(mallopt(m_trim_threshold, 1 << 30))
