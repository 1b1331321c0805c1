"""Process-level settings for long simulation runs."""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def tune_malloc() -> bool:
    """Let glibc keep freed memory in the heap instead of returning it to the OS.

    Every beacon round allocates and frees temporaries of ~0.5 MB at 1000 vehicles; with
    glibc's default thresholds each becomes an mmap/munmap pair whose page faults (~2300 per
    round, ~2 µs each here) cost more than the arithmetic. Returns False where the C library
    is not glibc (nothing is changed there).
    """
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, 256 << 20) == 1
    return mallopt(_M_TRIM_THRESHOLD, 1 << 30) == 1 and ok
