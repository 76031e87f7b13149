"""Allocator tuning for the command line's one-shot runs (glibc only).

A long log's reduction makes many temporary arrays of the log's length (72 MB each at 9 million
records).  glibc serves blocks above its mmap threshold (at most 32 MB by default) with fresh
``mmap`` calls and returns them with ``munmap``, so every such temporary pays its page faults
again: on this project's 2-core VMs about a tenth of a second per 72 MB array.  Raising the
threshold (and the trim threshold) keeps freed blocks in the heap for the next temporary:
measured at 9M records, read 6.8 -> 5.7 s and reduction 5.3 -> 4.4 s, peak RSS +3.5 %
(benchmarks/RESULTS.md).  Applied by ``labkit.cli.main`` for the commands that reduce logs;
the library itself never changes its host process's allocator.
"""
from __future__ import annotations

import os
import sys

#: glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: blocks up to this size come from the heap and are reused (1 GiB: mallopt takes an int)
HEAP_BLOCKS = 1 << 30


def tune_allocator() -> bool:
    """Raise glibc's mmap and trim thresholds for this process; True when done.

    Does nothing (False) off Linux, without glibc's ``mallopt``, when ``LABKIT_TUNE_MALLOC=0``,
    or when the user set ``MALLOC_MMAP_THRESHOLD_`` or ``MALLOC_TRIM_THRESHOLD_`` themselves.
    """
    if not sys.platform.startswith("linux") or os.environ.get("LABKIT_TUNE_MALLOC", "1") == "0":
        return False
    if "MALLOC_MMAP_THRESHOLD_" in os.environ or "MALLOC_TRIM_THRESHOLD_" in os.environ:
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
        gnu_get_libc_version = libc.gnu_get_libc_version  # glibc only (musl has neither)
    except (OSError, AttributeError):
        return False
    del gnu_get_libc_version
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, HEAP_BLOCKS)) and bool(mallopt(_M_TRIM_THRESHOLD, HEAP_BLOCKS))
