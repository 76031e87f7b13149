"""Allocator tuning for the command line's one-shot runs (glibc only).

A long log's reduction makes many temporary arrays of the log's length (8 bytes a record each).
glibc serves blocks above its mmap threshold (at most 32 MiB by default) with fresh ``mmap``
calls and returns them with ``munmap``, so every such temporary pays its page faults again.
Raising the threshold (and the trim threshold) keeps freed blocks in the heap for the next
temporary, at the cost of a somewhat higher peak RSS.  glibc also gives every further thread an arena of
its own, whose heaps hold at most 64 MiB, so there a block of a long log's length is mapped afresh
each time whatever the threshold: one arena for all threads (``M_ARENA_MAX`` = 1) lets the records.nc
thread, the second half's parser and any thread pool reuse the heap's blocks too.  For smaller logs it does not pay (the page
faults are few, and the freed blocks staying in the heap raise the peak RSS by more than they
save), so ``labkit process`` applies it only to a log of more than :data:`LARGE_LOG_BYTES`
(:func:`tune_for_log`); the library itself never changes its host process's allocator.  The
timings are in benchmarks/RESULTS.md.
"""
from __future__ import annotations

import os
import sys

#: glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -3, -8
#: blocks up to this size come from the heap and are reused (1 GiB: mallopt takes an int)
HEAP_BLOCKS = 1 << 30


#: logs above this size (text; a gzip file counts three times its size) are large enough for :func:`tune_allocator`
#: (~1.5M records of a 14-column log, where the reader switches from one piece to chunks)
LARGE_LOG_BYTES = 150_000_000


#: a run's memory, at most, as a multiple of its log's text size (the records, their derived variables and the
#: temporaries of the reduction: ~2.3 at 9M records of a 14-column log)
MEMORY_PER_LOG_BYTE = 3
#: /proc/buddyinfo's blocks of at least this order (4 KiB pages) hold a transparent huge page (2 MiB on x86-64)
HUGE_PAGE_ORDER = 9


def tune_for_log(path) -> bool:
    """:func:`tune_allocator` and :func:`skip_huge_pages` when the log at ``path`` is larger than
    :data:`LARGE_LOG_BYTES`."""
    import stat

    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):  # a FIFO or device: never opened here (it could block)
            return False
        size = info.st_size
        with open(path, "rb") as fh:
            gzipped = fh.read(2) == b"\x1f\x8b"
    except OSError:  # the reader will name the problem
        return False
    text_size = 3 * size if gzipped else size
    if text_size <= LARGE_LOG_BYTES:
        return False
    tuned = tune_allocator()
    return skip_huge_pages(MEMORY_PER_LOG_BYTE * text_size) or tuned


def free_huge_page_bytes(buddyinfo: str) -> int:
    """Free memory [bytes] in blocks that each hold a transparent huge page, from the text of
    ``/proc/buddyinfo`` (free blocks per order and zone; order ``k`` is ``2**k`` pages of 4 KiB)."""
    total = 0
    for line in buddyinfo.splitlines():
        fields = line.split()
        if len(fields) < 5 or fields[0] != "Node":
            continue
        counts = [int(c) for c in fields[4:]]
        total += sum(c << (order + 12) for order, c in enumerate(counts) if order >= HUGE_PAGE_ORDER)
    return total


def huge_blocks_reported(sys_root: str = "/sys") -> bool:
    """True when the kernel hands free blocks of a huge page's size back to the hypervisor (free page
    reporting, ``page_reporting_order`` at most :data:`HUGE_PAGE_ORDER`, with a virtio-balloon device
    bound, or a count of reported memory above 0 where the kernel gives one).

    Such a block, once reported, is faulted in again from the host page by page when it is used: so
    a fresh huge page costs more than the 4 KiB pages of the lower orders, which are never reported
    (benchmarks/RESULTS.md)."""
    params = os.path.join(sys_root, "module", "page_reporting", "parameters")
    try:
        with open(os.path.join(params, "page_reporting_order"), encoding="ascii") as fh:
            order = int(fh.read())
    except (OSError, ValueError):
        return False
    if order > HUGE_PAGE_ORDER:
        return False
    try:
        with open(os.path.join(params, "reported_kib"), encoding="ascii") as fh:
            return int(fh.read()) > 0
    except (OSError, ValueError):
        pass
    try:
        bound = os.listdir(os.path.join(sys_root, "bus", "virtio", "drivers", "virtio_balloon"))
    except OSError:
        return False
    return any(name.startswith("virtio") for name in bound)


def skip_huge_pages(need_bytes: int | None = None, sys_root: str = "/sys") -> bool:
    """Stop numpy asking for transparent huge pages (``madvise``) for its large arrays when the kernel
    has too few free ones; True when done.

    Where the kernel compacts memory on such a request (``defrag`` = ``madvise``, the Debian and
    Ubuntu default) and finds no free huge page, every fresh large array waits for the compaction;
    where free huge pages are plenty, they make fresh memory cheaper than 4 KiB pages, unless the
    kernel reports free blocks of that size to the hypervisor (:func:`huge_blocks_reported`: then
    they are the slower; benchmarks/RESULTS.md).  So numpy keeps its default when ``/proc/buddyinfo``
    shows at least ``need_bytes`` free in blocks of a huge page (:func:`free_huge_page_bytes`) and
    those blocks are not reported, and is switched off otherwise, or when buddyinfo cannot be read,
    or ``need_bytes`` is None.  Done through numpy's documented
    switch, the environment variable ``NUMPY_MADVISE_HUGEPAGE=0``, which numpy reads once, when it is
    imported: so only before numpy is imported (``labkit process`` calls this first) and inherited by
    child processes.  Not done when the user set ``NUMPY_MADVISE_HUGEPAGE``, or with ``LABKIT_TUNE_MALLOC=0``.
    """
    if os.environ.get("LABKIT_TUNE_MALLOC", "1") == "0" or "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return False
    if "numpy" in sys.modules:  # numpy has read the variable already
        return False
    if need_bytes is not None and not huge_blocks_reported(sys_root):
        try:
            with open("/proc/buddyinfo", encoding="ascii") as fh:
                free = free_huge_page_bytes(fh.read())
        except (OSError, ValueError):
            free = 0
        if free >= need_bytes:
            return False
    os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"
    return True


def tune_allocator() -> bool:
    """Raise glibc's mmap and trim thresholds for this process and give all its threads one arena
    (unless the user set ``MALLOC_ARENA_MAX``); True when done.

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
    one_arena = "MALLOC_ARENA_MAX" in os.environ or bool(mallopt(_M_ARENA_MAX, 1))
    return (bool(mallopt(_M_MMAP_THRESHOLD, HEAP_BLOCKS)) and bool(mallopt(_M_TRIM_THRESHOLD, HEAP_BLOCKS))
            and one_arena)
