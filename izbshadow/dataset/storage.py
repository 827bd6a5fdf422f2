"""Where a dataset's files go: a local folder, or an fsspec URL (``s3://bucket/run1``,
``gs://...``, ``memory://x``, ``file:///abs/path``).

Both kinds keep the same guarantee: no file ever appears truncated under its final name.

- :class:`LocalStorage` writes each file to a hidden temporary name in the same folder,
  syncs it (unless its writer did) and ``os.replace``-s it onto the target; ``index.jsonl``
  is appended and synced one frame at a time.
- :class:`FsspecStorage` writes each file locally, uploads it under a hidden temporary name
  ``.<name>.tmp-<pid>-<id>`` next to the target and moves it onto the final name. (On an
  object store a single upload is already all-or-nothing; the temporary name keeps the rule
  the same on every filesystem fsspec offers.)

Object stores cannot append, so on every fsspec filesystem other than the local one the
driver keeps the index records in memory and rewrites the whole ``index.jsonl`` (temporary
name, then move) at most every ``index_flush_s`` seconds, and always at the end of a run and
on an exception or ``KeyboardInterrupt``. The trade-off: a run killed outright (SIGKILL, a
lost node) loses the records of the frames finished since the last flush. Their files are
in place, but a frame missing from the index counts as not done, so the next run renders it
again and overwrites its files atomically: every frame still ends up in the index exactly
once, at the cost of re-rendering at most ``index_flush_s`` seconds of work.

fsspec is imported only for URL outputs (``pip install fsspec``, plus the protocol's own
package: ``s3fs`` for ``s3://``, ``gcsfs`` for ``gs://``). Credentials come from fsspec's
usual sources (environment variables, ``~/.config/fsspec``, the cloud SDKs' files), or from
the spec's ``[output.storage_options]`` table, passed to the filesystem as keyword arguments.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from contextlib import suppress
from fnmatch import fnmatch
from pathlib import Path, PurePosixPath
from typing import Any

from izbshadow.errors import IzbValueError

TEMP_PATTERN = ".*.tmp-*"
Writer = Callable[[Path], object]


def is_url(location: str | os.PathLike[str]) -> bool:
    """True for an fsspec URL (``proto://...``, also chained ``a::b://...``), False for a path."""
    return "://" in os.fspath(location)


def temp_name(name: str) -> str:
    """A hidden, unique temporary name for ``name`` that keeps its suffix (writers pick the
    file format from it) and matches :data:`TEMP_PATTERN`."""
    return f".{name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:12]}{PurePosixPath(name).suffix}"


def join(folder: str, name: str) -> str:
    return f"{folder}/{name}" if folder else name


class Storage(ABC):
    """An output location; every path given to it is relative, with ``/`` separators."""

    location: str
    shared = True  # other processes (workers, Ray actors) see the same files
    supports_append = True  # index lines can be appended in place

    @property
    def name(self) -> str:
        """The last component of the location (for progress bars)."""
        return PurePosixPath(self.location.rstrip("/")).name or self.location

    def describe(self, rel: str) -> str:
        """Where ``rel`` lives, for messages."""
        return join(self.location.rstrip("/"), rel)

    @abstractmethod
    def makedirs(self, folder: str) -> None: ...

    @abstractmethod
    def write(self, rel: str, writer: Writer, *, synced: bool = False) -> None:
        """Call ``writer(path)`` to write a complete file at a local ``path`` with ``rel``'s
        suffix, then put it at ``rel`` atomically. ``synced``: the writer has already synced
        the file's contents to disk itself (so syncing them again is left out)."""

    @abstractmethod
    def read_text(self, rel: str) -> str | None:
        """The file's text, or None when it does not exist."""

    @abstractmethod
    def files(self, folder: str) -> set[str]:
        """Relative paths of the files directly in ``folder`` (empty when it does not exist)."""

    @abstractmethod
    def remove(self, rel: str) -> None: ...

    @abstractmethod
    def append_lines(self, rel: str, lines: Iterable[str]) -> None:
        """Append whole lines durably (only where :attr:`supports_append`)."""

    def write_bytes(self, rel: str, data: bytes) -> None:
        self.write(rel, lambda path: path.write_bytes(data))

    def remove_temporaries(self, folders: Iterable[str]) -> int:
        """Remove temporaries a killed run left in ``folders``; returns how many."""
        stale = [f for folder in folders for f in self.files(folder) if fnmatch(_base(f), TEMP_PATTERN)]
        for rel in stale:
            self.remove(rel)
        return len(stale)


class LocalStorage(Storage):
    """A folder on this machine (or a shared mount): temp file, fsync, ``os.replace``."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self.location = str(self.root)

    def describe(self, rel: str) -> str:
        return str(self.root / rel)

    def makedirs(self, folder: str) -> None:
        (self.root / folder).mkdir(parents=True, exist_ok=True)

    def write(self, rel: str, writer: Writer, *, synced: bool = False) -> None:
        target = self.root / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(temp_name(target.name))
        try:
            writer(tmp)
            if not synced:
                with open(tmp, "rb+") as handle:
                    os.fsync(handle.fileno())
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)

    def read_text(self, rel: str) -> str | None:
        try:
            return (self.root / rel).read_text()
        except FileNotFoundError:
            return None

    def files(self, folder: str) -> set[str]:
        try:
            with os.scandir(self.root / folder) as entries:
                return {join(folder, e.name) for e in entries if e.is_file()}
        except (FileNotFoundError, NotADirectoryError):
            return set()

    def remove(self, rel: str) -> None:
        (self.root / rel).unlink(missing_ok=True)

    def append_lines(self, rel: str, lines: Iterable[str]) -> None:
        # Whole lines, then sync: a kill leaves at most one partial last line.
        with open(self.root / rel, "a") as f:
            for line in lines:
                f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())


class FsspecStorage(Storage):
    """Any fsspec filesystem: local scratch file, upload to a temporary name, move into place."""

    def __init__(self, url: str, options: dict[str, Any] | None = None) -> None:
        self.location = url
        fsspec = _import_fsspec(url)
        try:
            self.fs, root = fsspec.core.url_to_fs(url, **(options or {}))
        except ImportError as exc:  # a known protocol whose package is missing
            raise IzbValueError(
                f"output {url!r} needs the package of protocol {_protocol(url)!r}, which is not "
                f"installed: {exc} (s3:// needs s3fs, gs:// gcsfs)"
            ) from exc
        except ValueError as exc:  # "Protocol not known: foo"
            raise IzbValueError(
                f"output {url!r}: fsspec has no filesystem for protocol {_protocol(url)!r} ({exc}); "
                "use a local path or a URL fsspec knows (s3:// with s3fs, gs:// with gcsfs, ...)"
            ) from exc
        self.root = str(root).rstrip("/")
        from fsspec.implementations.local import LocalFileSystem

        # Only a real local file appends in place; object stores would rewrite on every append.
        self.supports_append = isinstance(self.fs, LocalFileSystem)
        # memory:// lives inside one process: worker processes would write into their own.
        self.shared = not any(part.startswith("memory:") for part in url.split("::"))

    def _path(self, rel: str) -> str:
        return join(self.root, rel) if rel else self.root

    def makedirs(self, folder: str) -> None:
        self.fs.makedirs(self._path(folder), exist_ok=True)

    def write(self, rel: str, writer: Writer, *, synced: bool = False) -> None:
        folder, _, name = rel.rpartition("/")
        tmp = self._path(join(folder, temp_name(name)))
        with tempfile.TemporaryDirectory(prefix="izbshadow-") as scratch:
            local = Path(scratch) / name
            writer(local)
            try:
                self.fs.put_file(str(local), tmp)
                self.fs.mv(tmp, self._path(rel))
            except BaseException:
                with suppress(Exception):
                    self.fs.rm_file(tmp)
                raise

    def read_text(self, rel: str) -> str | None:
        try:
            data: bytes = self.fs.cat_file(self._path(rel))
            return data.decode()
        except FileNotFoundError:
            return None

    def files(self, folder: str) -> set[str]:
        try:
            found = self.fs.find(self._path(folder), maxdepth=1)
        except FileNotFoundError:
            return set()
        return {join(folder, _base(p)) for p in found}

    def remove(self, rel: str) -> None:
        with suppress(FileNotFoundError):
            self.fs.rm_file(self._path(rel))

    def append_lines(self, rel: str, lines: Iterable[str]) -> None:
        if not self.supports_append:
            raise NotImplementedError(f"{self.location} cannot append; rewrite the file instead")
        with self.fs.open(self._path(rel), "ab") as f:
            for line in lines:
                f.write((line + "\n").encode())
            f.flush()
            with suppress(AttributeError, OSError):
                os.fsync(f.fileno())


def storage_for(location: str | os.PathLike[str], options: dict[str, Any] | None = None) -> Storage:
    """:class:`FsspecStorage` for a URL (``options`` go to its filesystem, e.g. ``anon``,
    ``endpoint_url``), :class:`LocalStorage` for a path. Raises
    :class:`~izbshadow.errors.IzbValueError` for a URL whose filesystem cannot be opened."""
    if is_url(location):
        return FsspecStorage(os.fspath(location), options)
    if options:
        raise IzbValueError(
            f"output.storage_options are for fsspec URLs; {os.fspath(location)!r} is a local path"
        )
    return LocalStorage(location)


def _import_fsspec(url: str) -> Any:
    try:
        import fsspec
        import fsspec.core
    except ImportError as exc:
        raise IzbValueError(
            f'output {url!r} is a URL, which needs fsspec: pip install fsspec (or "izbshadow[fsspec]")'
        ) from exc
    return fsspec


def _protocol(url: str) -> str:
    return url.split("::")[-1].split("://", 1)[0]


def _base(path: str) -> str:
    return path.rstrip("/").rpartition("/")[2]
