"""The one I/O module: atomic output shared by every writer (a temporary file in the target folder,
then a rename, so a reader never sees half a file and an error leaves the old file, or none, in
place), and the reader of text and CSV tables (plain or gzip-compressed; errors name file:line).
The measurement readers built on them (UR RTDE logs, power CSVs) are in :mod:`viaopt.identify.logs`."""

from __future__ import annotations

import csv
import io
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically with the usual permissions (0666 & ~umask)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Text form of :func:`atomic_write_bytes`."""
    return atomic_write_bytes(path, text.encode(encoding))


def write_all_or_none(files) -> list[Path]:
    """Write several files so that either all of them are in place or none changed.

    ``files`` maps paths to bytes.  Missing folders are created; every file is first written to a
    temporary file beside its target, and only when all of them are written are they renamed into
    place.  Any failure removes the temporaries and raises :class:`~viaopt.errors.InputError`
    naming the path, leaving every target as it was.
    """

    items = [(Path(p), bytes(b)) for p, b in files.items()]
    for p, _ in items:  # a target that cannot be replaced fails here, before anything is written
        if p.is_dir() or (p.exists() and not os.access(p, os.W_OK)):
            raise InputError(f"{p}: cannot write: {'is a folder' if p.is_dir() else 'not writable'}")
    old = {p: p.read_bytes() for p, _ in items if p.is_file()}  # to put back if a rename fails
    temps: list[tuple[str, Path]] = []
    moved: list[Path] = []
    try:
        for p, data in items:
            try:
                p.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
            except OSError as e:
                raise InputError(f"{p}: cannot write: {e.strerror or e}") from None
            temps.append((tmp, p))
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.chmod(tmp, 0o666 & ~_umask())
        for tmp, p in temps:
            try:
                os.replace(tmp, p)
            except OSError as e:
                raise InputError(f"{p}: cannot write: {e.strerror or e}") from None
            moved.append(p)
    except BaseException:
        for tmp, _ in temps:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for p in moved:  # roll back what was already moved into place
            if p in old:
                p.write_bytes(old[p])
            elif p.exists():
                p.unlink()
        raise
    return [p for p, _ in items]


#: the first bytes of a gzip stream (RFC 1952); such a file is decompressed whatever its name
GZIP_MAGIC = b"\x1f\x8b"
#: the largest measurement file read [bytes of text] (an 8-hour RTDE log at 125 Hz with every column is
#: about 2 GiB; a gzip that inflates beyond this is refused before it fills the memory)
MAX_MEASUREMENT_BYTES = 4 * 2**30

#: what a measurement file must be, for the error of one that is not
TEXT_EXPECTED = "a text CSV with a header row (UR RTDE log, power or trace CSV; plain or gzip-compressed)"


def read_text_file(path: str | Path, newline: bool = True) -> str:
    """The text of a measurement file, gzip-compressed or not (told by its first bytes, not its name).

    Decoded as UTF-8 (an undecodable byte in an otherwise textual file becomes U+FFFD, as before);
    with ``newline`` CRLF and CR line ends become LF.  A file that is not text (NUL bytes, or more
    than 1 % undecodable bytes in its first 64 KiB: a spreadsheet, an archive, a truncated gzip)
    raises :class:`~viaopt.errors.InputError` naming the file and what was expected, never quoting
    its bytes.
    """
    import gzip
    import zlib

    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise InputError(f"{p}: cannot read: {e.strerror}") from None
    packed = data[:2] == GZIP_MAGIC
    if packed:
        try:
            with gzip.GzipFile(fileobj=io.BytesIO(data)) as z:
                data = z.read(MAX_MEASUREMENT_BYTES + 1)  # never more than the cap in memory
        except (OSError, EOFError, zlib.error) as e:
            raise InputError(f"{p}: a gzip file that does not decompress ({type(e).__name__}); expected "
                             f"{TEXT_EXPECTED}") from None
        except MemoryError:
            raise InputError(f"{p}: does not fit in this machine's memory once decompressed (split the log)") from None
    if len(data) > MAX_MEASUREMENT_BYTES:
        raise InputError(f"{p}: more than {MAX_MEASUREMENT_BYTES / 2**20:g} MiB of text"
                         f"{' once decompressed' if packed else ''}: larger than a measurement file viaopt reads "
                         "(split the log)")
    head = data[:65536]
    undecodable = head.decode("utf-8", errors="replace").count("\ufffd")
    if b"\0" in head or undecodable > 0.01 * max(len(head), 1):
        raise InputError(f"{p}: {'a gzip file whose content is binary' if packed else 'a binary file'}, not "
                         f"{TEXT_EXPECTED}")
    text = data.decode("utf-8", errors="replace")
    return text.replace("\r\n", "\n").replace("\r", "\n") if newline else text


class CsvTable:
    """A CSV file with a header row: typed column access with ``file:line`` errors.

    Blank rows are skipped.  ``column(name)`` parses floats; ``text(name)`` returns the strings.
    """

    def __init__(self, path: str | Path, header: list[str], rows: list[tuple[int, list[str]]]):
        self.path, self.header, self.rows = str(path), header, rows
        self._index = {h: i for i, h in enumerate(header)}

    def has(self, *names: str) -> bool:
        """Whether every named column is present."""
        return all(n in self._index for n in names)

    def require(self, *names: str) -> None:
        """Raise naming the first missing column."""

        for n in names:
            if n not in self._index:
                raise InputError(f"{self.path}:1: missing column {n!r} (have {', '.join(self.header)})")

    def column(self, name: str):
        """Column ``name`` as floats, shape (N,)."""

        self.require(name)
        i = self._index[name]
        out = np.empty(len(self.rows))
        for k, (ln, row) in enumerate(self.rows):
            try:
                out[k] = float(row[i])
            except (ValueError, IndexError):
                raise InputError(f"{self.path}:{ln}: column {name!r}: expected a number") from None
        return out

    def columns(self, names):
        """Several float columns stacked, shape (N, len(names))."""
        return np.column_stack([self.column(n) for n in names])

    def text(self, name: str) -> list[str]:
        """Column ``name`` as stripped strings."""
        self.require(name)
        i = self._index[name]
        return [row[i].strip() if i < len(row) else "" for _, row in self.rows]


def read_csv_table(path: str | Path) -> CsvTable:
    """Read a CSV with a header row (never modifies it; gzip-compressed read directly); errors name
    the file, and a binary file is refused without quoting its bytes (:func:`read_text_file`)."""
    p = Path(path)
    rows = list(csv.reader(io.StringIO(read_text_file(p, newline=False), newline="")))
    if not rows:
        raise InputError(f"{p}: empty file (a header row is needed)")
    header = [h.strip() for h in rows[0]]
    body = [(ln, r) for ln, r in enumerate(rows[1:], start=2) if r and any(c.strip() for c in r)]
    return CsvTable(p, header, body)
