"""The data folder and its content-addressed raw store.

Layout under the data folder (``LABKIT_DATA`` or ``./labkit-data``)::

    raw/<sha256[:2]>/<sha256>/<safe original name>   read-only, written once
    derived/<key>/...                                 processing outputs

A raw file is addressed by the sha256 of its bytes: adding the same bytes again
finds the stored copy.  An uploaded file name is reduced to a safe base name
(letters, digits, ``._-``), so no name can point outside the data folder.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import re
import stat
import threading
from pathlib import Path

__all__ = ["data_dir", "safe_filename", "store_raw", "raw_path", "StorageError", "refuse_overwrite", "FolderLock",
           "folder_is_locked", "remove_dead_temporaries", "sha256_of", "file_digest", "digest_in_background", "early_digest"]

DEFAULT_DATA_DIR = "labkit-data"


from labkit.errors import StorageError  # noqa: E402 - re-exported


def data_dir(explicit=None) -> Path:
    """The data folder: ``explicit``, else ``$LABKIT_DATA``, else ``./labkit-data``."""
    return Path(explicit or os.environ.get("LABKIT_DATA") or DEFAULT_DATA_DIR).expanduser().resolve()


def safe_filename(name: str, default: str = "upload") -> str:
    """A base name safe to store: no folders, no leading dots, only ``[A-Za-z0-9._-]``, <= 120 chars."""
    base = re.split(r"[\\/]", str(name or ""))[-1]
    base = re.sub(r"[^A-Za-z0-9._-]+", "_", base).lstrip("._")[:120]
    return base or default


def raw_path(root: Path, sha256: str, name: str) -> Path:
    """Where a raw file lives in the content-addressed store: ``root/raw/<sha[:2]>/<sha>/<safe name>``.

    Raises :class:`~labkit.errors.StorageError` for a string that is not a sha256 hex digest or a
    path that would leave ``root``.
    """
    if not re.fullmatch(r"[0-9a-f]{64}", sha256):
        raise StorageError(f"not a sha256 digest: {sha256!r}")
    root = Path(root).resolve()
    path = (root / "raw" / sha256[:2] / sha256 / safe_filename(name)).resolve()
    if not path.is_relative_to(root):  # cannot happen with a safe name; checked all the same
        raise StorageError(f"{name!r} would be stored outside the data folder")
    return path


def store_raw(root, name: str, data: bytes) -> tuple[Path, str, bool]:
    """Store ``data`` once under its sha256; returns ``(path, sha256, newly_added)``.

    The stored file is made read-only.  Bytes already stored (under any name)
    are recognised and not written again.
    """
    root = Path(root).resolve()
    sha = hashlib.sha256(data).hexdigest()
    folder = root / "raw" / sha[:2] / sha
    if folder.is_dir():
        existing = [p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")]
        if existing:
            return existing[0], sha, False
    path = raw_path(root, sha, name)
    made = [p for p in (path.parent.parent, path.parent) if not p.exists()]
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, stat.S_IRUSR | stat.S_IRGRP | stat.S_IROTH)
        os.replace(tmp, path)
    except OSError as exc:  # a full disk, a folder made read-only: nothing of the attempt is left
        note = free_space_note(path.parent if path.parent.exists() else root)
        tmp.unlink(missing_ok=True)
        for folder in reversed(made):
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise StorageError(f"not stored: {exc.strerror or exc}{'; ' + note if note else ''}", file=path) from None
    return path, sha, True


def output_failure(exc: OSError, folder) -> StorageError:
    """The one line for an operating-system error ``exc`` met while writing outputs into ``folder``: its
    reason, the file it names (else the folder) and the free space there (a full disk is the usual cause)."""
    note = free_space_note(folder)
    return StorageError(f"cannot write the outputs: {exc.strerror or exc}{'; ' + note if note else ''}",
                        file=getattr(exc, "filename", None) or folder)


def free_space_note(folder) -> str:
    """``"12.3 MB free on its file system"`` for ``folder`` (what a user can check with ``df``), or ``""``
    where the file system cannot say."""
    try:
        fs = os.statvfs(folder)
    except OSError:
        return ""
    return f"{fs.f_bavail * fs.f_frsize / 1e6:,.1f} MB free on its file system"


def sha256_of(path) -> str:
    """The sha256 hex digest of the file at ``path``."""
    return file_digest(path)[0]


#: the most bytes read and hashed at a time (:func:`digest_block`): each read and each hash of a block
#: releases the GIL, so a hashing thread holds it once a block; blocks of 16 MiB (~12 ms of sha256) keep
#: it running beside a thread that holds the GIL (Python's switch interval is 5 ms), 256 kB blocks would not
DIGEST_BLOCK = 16 << 20


def digest_block(size: int) -> int:
    """The block in which to hash ``size`` bytes: 1/32 of them (so the buffer adds at most ~3 % to the
    memory of a command that holds the data), between 1 MiB and :data:`DIGEST_BLOCK`."""
    return min(DIGEST_BLOCK, max(1 << 20, size // 32))


def stream_digest(fh, block: int | None = None) -> tuple[str, int]:
    """``(sha256 hex digest, size in bytes)`` of what is left to read of the binary stream ``fh``
    (a file: in blocks of :func:`digest_block` of its size, unless ``block`` is given)."""
    h, size = hashlib.sha256(), 0
    if block is None:
        block = digest_block(os.fstat(fh.fileno()).st_size)
    buf = bytearray(block)
    view = memoryview(buf)
    while n := fh.readinto(buf):
        h.update(view[:n])
        size += n
    return h.hexdigest(), size


def file_digest(path) -> tuple[str, int]:
    """``(sha256 hex digest, size in bytes)`` of the file at ``path``, both of the bytes read."""
    with open(path, "rb", buffering=0) as fh:
        return stream_digest(fh)


def _identity_of(st) -> tuple:
    """What names one version of a file's bytes: device, inode, size and modification time."""
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


class _EarlyDigest:
    """The sha256 of one regular file, taken in a thread from its own descriptor."""

    def __init__(self, fd: int):
        self.identity = _identity_of(os.fstat(fd))
        self._digest: tuple[str, int] | None = None
        self._thread = threading.Thread(target=self._run, args=(fd,), name="labkit-early-sha256", daemon=True)
        self._thread.start()

    def _run(self, fd):
        try:
            with open(fd, "rb", buffering=0, closefd=True) as fh:
                digest = stream_digest(fh)
                if _identity_of(os.fstat(fh.fileno())) == self.identity and digest[1] == self.identity[2]:
                    self._digest = digest  # else the file changed meanwhile: no digest
        except OSError:
            pass

    def result(self) -> tuple[str, int] | None:
        """``(sha256, size)``, or None when the file changed or could not be read (waits for the thread)."""
        self._thread.join()
        return self._digest


#: digests begun by :func:`digest_in_background`, by the identity of the file they hash
_EARLY: dict[tuple, _EarlyDigest] = {}


def digest_in_background(path) -> tuple | None:
    """Begin taking the sha256 of the regular file at ``path`` in a thread; the file's identity when begun
    (for :func:`forget_early_digest`), else None.

    For a command that knows its input before its slow imports (``labkit process``): a reader that
    opens the same file later takes the digest with :func:`early_digest` instead of hashing the
    bytes again.  Nothing is begun for a folder, FIFO, device or a file that cannot be opened
    (the reader names the problem).
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except (OSError, ValueError):
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            return None
        os.set_blocking(fd, True)
        early = _EarlyDigest(fd)
    except OSError:
        os.close(fd)
        return None
    _EARLY[early.identity] = early
    return early.identity


def forget_early_digest(identity) -> None:
    """Drop the digest :func:`digest_in_background` began (``identity``, its answer) if no reader took it:
    the command ended before reading. None: nothing was begun."""
    if identity is not None:
        _EARLY.pop(identity, None)


def early_digest(st) -> _EarlyDigest | None:
    """The digest :func:`digest_in_background` began of the file whose ``os.fstat`` is ``st``, taken out
    (each is used once), or None; its ``result()`` is None when the file changed while it was hashed."""
    return _EARLY.pop(_identity_of(st), None)


def file_version(path) -> tuple | None:
    """What names the version of the file at ``path`` now (device, inode, size, modification time), or None
    where there is no file: a file rewritten in place or replaced has another."""
    try:
        return _identity_of(os.stat(path))
    except (OSError, ValueError):
        return None


def _identity(path):
    """``(st_dev, st_ino)`` of the file at ``path`` (links followed), or None where there is none."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def refuse_overwrite(inputs, outputs, folder_files=()) -> None:
    """Refuse, before anything is written, an output that is one of the inputs.

    Every path of ``inputs`` (existing files; None is skipped) is compared by its resolved path
    and its inode (``st_dev``, ``st_ino``: hard and symbolic links included) with every path of
    ``outputs`` and, for an output that is a folder, with every file of ``folder_files`` (the names
    the command writes into it).  The first match is a :class:`~labkit.errors.StorageError`
    naming both.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "p.csv"; _ = p.write_text("x")
    >>> refuse_overwrite([p], [p])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    labkit.errors.StorageError: the output ... is the input ...; expected an output path that is not an input (another --out)
    """
    ins = []
    for path in inputs:
        if path is None:
            continue
        ident = _identity(path)
        if ident is not None:
            ins.append((Path(path), ident, Path(os.path.abspath(path))))
    if not ins:
        return
    targets = []
    for out in outputs:
        if out is None:
            continue
        out = Path(out)
        targets.append(out)
        targets += [out / name for name in folder_files]
    for target in targets:
        ident, resolved = _identity(target), Path(os.path.abspath(target))
        for path, in_ident, in_resolved in ins:
            if (ident is not None and ident == in_ident) or resolved == in_resolved:
                raise StorageError(f"the output {_short_path(target)} is the input {_short_path(path)}",
                                   expected="an output path that is not an input (another --out)")


def _short_path(path) -> str:
    from labkit.errors import _short

    return str(_short(str(path)))


#: seconds a writer waits for another writer of the same folder before giving up
LOCK_WAIT_SECONDS = 5.0


class FolderLock:
    """An exclusive lock on an output folder, held by one writer at a time.

    ``fcntl.flock`` on the folder itself (its directory file descriptor): the lock belongs to
    the open descriptor, so the system releases it when the process ends, however it ends (a
    killed writer leaves no stale lock, and no lock file is left in the folder).  A second
    writer waits up to ``wait`` seconds, then a :class:`~labkit.errors.StorageError` says the
    folder is being written by another process.  Use as a context manager; the folder is
    created on entry, and the temporaries of dead writers in it are removed
    (:func:`remove_dead_temporaries`).
    """

    def __init__(self, folder, wait: float | None = None, command: str = "labkit"):
        self.folder, self.command = Path(folder), command
        self.wait = float(LOCK_WAIT_SECONDS if wait is None else wait)
        self._fd = None
        self.removed: list = []

    def __enter__(self):
        import fcntl
        import time

        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            raise StorageError(f"cannot lock the output folder: {exc.strerror or exc}", file=self.folder) from None
        deadline = time.monotonic() + self.wait
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    os.close(fd)
                    raise StorageError(f"the folder is being written by another process (waited {self.wait:g} s)",
                                       file=self.folder, expected="one writer at a time: wait for it to finish, "
                                       "or write to another --out") from None
                time.sleep(0.05)
            except OSError as exc:  # a file system without locks
                os.close(fd)
                raise StorageError(f"cannot lock the output folder: {exc.strerror or exc}",
                                   file=self.folder) from None
        self._fd = fd
        self.removed = remove_dead_temporaries(self.folder)
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the lock
            self._fd = None
        return False


def folder_is_locked(folder) -> bool:
    """Whether a writer holds the :class:`FolderLock` of ``folder`` now."""
    import fcntl

    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


#: a temporary of labkit's atomic writers: ``.<name>.<random>.tmp`` (and the raw store's ``.<name>.tmp<pid>``)
_TEMPORARY = re.compile(r"^\..+\.(?:[^.]+\.tmp|tmp\d+)$")


def remove_dead_temporaries(folder) -> list:
    """Remove the temporaries that writers of ``folder`` left behind (killed before they finished).

    Called with the folder's :class:`FolderLock` held, so no live writer owns one of them.
    Returns the names removed.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if _TEMPORARY.match(entry.name) and entry.is_file(follow_symlinks=False):
            try:
                os.unlink(entry.path)
                removed.append(entry.name)
            except OSError:
                pass
    return removed
