"""KRL lexical layer: bytes ⇄ lines ⇄ tokens, with source positions.

* Bytes are kept exactly: a :class:`SourceFile` holds every line's raw bytes including its line
  ending (LF, CRLF or none), so writing the lines back reproduces the file byte for byte.
* Text for parsing is decoded per file: UTF-8 when the bytes are valid UTF-8, else Windows-1252
  (undefined cp1252 bytes fall back to Latin-1).
* Tokens carry 1-based line and column (in characters of the decoded line).  ``;`` starts a
  comment anywhere; keywords and names are case-insensitive (``Token.upper``).
"""

from __future__ import annotations

import codecs
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError


class KrlSyntaxError(InputError):
    """A syntax error: the message starts with ``file:line:col:`` and says what was expected."""


MAX_FILE_BYTES = 64 * 2**20  # a KRC program with its data is a few MB at most
MAX_CODE_CHARS = 10_000  # code part of one line (before ``;``); comments may be longer


@dataclass(frozen=True)
class SourceFile:
    """A KRL file: its path, raw byte lines (with their line endings) and decoded text lines."""

    path: str
    raw_lines: tuple[bytes, ...]
    text_lines: tuple[str, ...]
    encoding: str

    @property
    def data(self) -> bytes:
        return b"".join(self.raw_lines)

    def newline_of(self, index: int) -> bytes:
        """The line ending of line ``index`` (0-based), or of the nearest line that has one."""
        for k in list(range(index, len(self.raw_lines))) + list(range(index - 1, -1, -1)):
            raw = self.raw_lines[k]
            if raw.endswith(b"\r\n"):
                return b"\r\n"
            if raw.endswith(b"\n"):
                return b"\n"
        return b"\n"


def _latin1_for_undefined(err: UnicodeDecodeError) -> tuple[str, int]:
    """The five bytes cp1252 leaves undefined (0x81, 0x8D, 0x8F, 0x90, 0x9D) decoded as Latin-1."""
    return "".join(chr(b) for b in err.object[err.start:err.end]), err.end


codecs.register_error("viaopt.latin1", _latin1_for_undefined)


def _decode(data: bytes) -> tuple[str, str]:
    try:
        return data.decode("utf-8"), "utf-8"
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="viaopt.latin1"), "cp1252"


def split_lines(data: bytes) -> list[bytes]:
    """Split bytes into lines that keep their endings (LF or CRLF); the last may have none."""
    out = []
    start = 0
    while True:
        i = data.find(b"\n", start)
        if i < 0:
            if start < len(data):
                out.append(data[start:])
            break
        out.append(data[start:i + 1])
        start = i + 1
    return out


def load_source(path: str | Path) -> SourceFile:
    """Read a file's bytes (never modified) into a :class:`SourceFile`."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError(f"{p}: {size} bytes: larger than the {MAX_FILE_BYTES // 2**20} MiB a KRL file may have "
                             "here")
        data = p.read_bytes()
    except OSError as e:
        raise InputError(f"{p}: cannot read: {e.strerror}") from None
    raw = split_lines(data)
    _, enc = _decode(data)
    texts = []
    for r in raw:
        body = r[:-2] if r.endswith(b"\r\n") else r[:-1] if r.endswith(b"\n") else r
        texts.append(body.decode("utf-8", errors="strict") if enc == "utf-8" else _decode(body)[0])
    return SourceFile(path=str(p), raw_lines=tuple(raw), text_lines=tuple(texts), encoding=enc)


def encode_line(text: str, encoding: str) -> bytes:
    """Encode an inserted line in the file's encoding (cp1252 files get cp1252 bytes)."""
    try:
        return text.encode(encoding)
    except UnicodeEncodeError:
        return text.encode(encoding, errors="replace")


@dataclass(frozen=True)
class Token:
    """One token: ``kind`` in NAME, SYSVAR, NUMBER, STRING, CHAR, ENUM, OP; ``text`` as written."""

    kind: str
    text: str
    line: int
    col: int

    @property
    def upper(self) -> str:
        return self.text.upper()


_TOKEN = re.compile(r"""
    (?P<ws>[ \t\f\v\x00]+)
  | (?P<NUMBER>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|'[Hh][0-9A-Fa-f]+'|'[Bb][01]+')
  | (?P<SYSVAR>\$[A-Za-z_][A-Za-z0-9_]*)
  | (?P<ENUM>\#[A-Za-z_][A-Za-z0-9_]*)
  | (?P<NAME>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<STRING>"[^"]*")
  | (?P<CHAR>'[^']*')
  | (?P<OP><=|>=|==|<>|[-+*/=<>(){}\[\],:.&|!])
""", re.X)


def code_part(text: str) -> tuple[str, str]:
    """Split a line into code and comment at the first ``;`` outside a string (a string left open
    runs to the end of the line).  By ``str.find`` jumps, so that a line of megabytes costs
    milliseconds."""
    i = 0
    while True:
        semi = text.find(";", i)
        if semi < 0:
            return text, ""
        quote = text.find('"', i, semi)
        if quote < 0:
            return text[:semi], text[semi:]
        close = text.find('"', quote + 1)
        if close < 0:
            return text, ""
        i = close + 1


def tokenize(text: str, line: int, path: str) -> list[Token]:
    """Tokens of one line's code part; an unknown character is a syntax error at its column."""
    code, _ = code_part(text)
    if len(code) > MAX_CODE_CHARS:
        raise KrlSyntaxError(f"{path}:{line}:{MAX_CODE_CHARS + 1}: line of {len(code)} characters of code: at most "
                             f"{MAX_CODE_CHARS} accepted")
    out = []
    pos = 0
    while pos < len(code):
        m = _TOKEN.match(code, pos)
        if m is None:
            ch = code[pos]
            if ch == '"':
                raise KrlSyntaxError(f"{path}:{line}:{pos + 1}: unterminated string: expected '\"'")
            raise KrlSyntaxError(f"{path}:{line}:{pos + 1}: unexpected character {ch!r}")
        kind = m.lastgroup
        if kind != "ws":
            out.append(Token(kind, m.group(), line, pos + 1))
        pos = m.end()
    return out
