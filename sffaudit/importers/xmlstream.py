"""Safe, streaming XML reading for other tools' output files (SUMO's FCD, net, vType, collisions).

The file is fed to expat in fixed-size chunks and only the wanted elements are handed on as
`(event, tag, attrs)` tuples, so memory stays bounded whatever the file's size: no tree is kept
(what `ElementTree.iterparse` with cleared elements achieves, without building Elements at all).
A DOCTYPE, any entity declaration and any single token (tag, attribute, comment) larger than
`XmlLimits.max_token_bytes` are refused, which rules out entity-expansion bombs and a huge
attribute swallowing memory. gzip input is recognised by its magic bytes.
Every failure becomes `SumoInputError` (an `InputFileError`) with one sentence naming the file.
"""

from __future__ import annotations

import gzip
import math
import zlib
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from xml.parsers import expat

from sffaudit.errors import InputFileError

GZIP_MAGIC = b"\x1f\x8b"


class SumoInputError(InputFileError):
    """A SUMO input file (FCD, net, vType, collisions) is missing, malformed or unsafe."""


@dataclass(frozen=True)
class XmlLimits:
    """Bounds on what one file may ask of the reader.

    chunk_bytes: bytes fed to the parser at a time; max_token_bytes: the longest stretch of
    input without a completed element start/end (one tag with its attributes, or one comment);
    max_depth: the deepest element nesting (SUMO files nest 3-4 deep; expat keeps every open
    element, so 20 million nested ones in a 58 KB gzip took 2.7 GB before this bound).
    """

    chunk_bytes: int = 1 << 16
    max_token_bytes: int = 4 << 20
    max_depth: int = 256

    def __post_init__(self) -> None:
        if self.chunk_bytes <= 0 or self.max_token_bytes < self.chunk_bytes:
            raise ValueError("XmlLimits needs 0 < chunk_bytes <= max_token_bytes")


class _RefusedError(Exception):
    """Raised from inside an expat handler to stop parsing an unsafe document."""


def _open_binary(path: Path, what: str):
    """Open `path` for binary reading, transparently gunzipping; raise SumoInputError if absent."""
    try:
        raw = path.open("rb")
    except FileNotFoundError:
        raise SumoInputError(f"{what} file {path} does not exist; check the path.") from None
    except IsADirectoryError:
        raise SumoInputError(f"{what} file {path} is a directory, not a file.") from None
    except OSError as exc:
        raise SumoInputError(f"{what} file {path} cannot be read ({exc.strerror}).") from None
    magic = raw.read(2)
    raw.seek(0)
    if magic == GZIP_MAGIC or path.name.endswith(".gz"):
        return gzip.GzipFile(fileobj=raw, mode="rb")
    return raw


def iter_xml(
    path: str | Path,
    tags: frozenset[str],
    what: str,
    limits: XmlLimits | None = None,
) -> Iterator[tuple[str, str, dict[str, str] | None]]:
    """Stream the elements of `path` whose tag is in `tags`.

    Yields ("start", tag, attrs) and ("end", tag, None) in document order; `what` names the
    kind of file in error messages ("FCD", "network", ...). Raises `SumoInputError`.
    """
    path = Path(path)
    limits = limits or XmlLimits()
    pending: deque[tuple[str, str, dict[str, str] | None]] = deque()
    parser = expat.ParserCreate()
    parser.buffer_text = False
    last_event_byte = [0]
    depth = [0]

    def refuse_doctype(*_args: object) -> None:
        raise _RefusedError(
            "it declares a DOCTYPE, which is not accepted (DTDs and entities are refused)"
        )

    def refuse_entity(*_args: object) -> None:
        raise _RefusedError("it declares an entity, which is not accepted")

    def start(tag: str, attrs: dict[str, str]) -> None:
        last_event_byte[0] = parser.CurrentByteIndex
        depth[0] += 1
        if depth[0] > limits.max_depth:
            raise _RefusedError(f"it nests elements more than {limits.max_depth} deep")
        if tag in tags:
            pending.append(("start", tag, attrs))

    def end(tag: str) -> None:
        last_event_byte[0] = parser.CurrentByteIndex
        depth[0] -= 1
        if tag in tags:
            pending.append(("end", tag, None))

    parser.StartDoctypeDeclHandler = refuse_doctype
    parser.EntityDeclHandler = refuse_entity
    parser.UnparsedEntityDeclHandler = refuse_entity
    parser.ExternalEntityRefHandler = refuse_entity
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartElementHandler = start
    parser.EndElementHandler = end

    fed = 0
    with _open_binary(path, what) as stream:
        while True:
            try:
                chunk = stream.read(limits.chunk_bytes)
            except (OSError, EOFError, zlib.error) as exc:
                raise SumoInputError(
                    f"{what} file {path} is a damaged or truncated gzip stream ({exc})."
                ) from None
            try:
                parser.Parse(chunk, not chunk)
            except _RefusedError as exc:
                raise SumoInputError(f"{what} file {path} is refused: {exc}.") from None
            except expat.ExpatError as exc:
                reason = expat.ErrorString(exc.code)
                raise SumoInputError(
                    f"{what} file {path} is not well-formed XML at line {exc.lineno} "
                    f"column {exc.offset} ({reason}); the file may be truncated or damaged."
                ) from None
            except (LookupError, UnicodeError) as exc:
                raise SumoInputError(
                    f"{what} file {path} declares an encoding that cannot be read ({exc})."
                ) from None
            except RecursionError:
                raise SumoInputError(f"{what} file {path} is nested too deeply.") from None
            fed += len(chunk)
            if fed - max(last_event_byte[0], 0) > limits.max_token_bytes:
                raise SumoInputError(
                    f"{what} file {path} is refused: it holds more than "
                    f"{limits.max_token_bytes} bytes without a complete element "
                    "(a huge attribute, text or comment)."
                )
            while pending:
                yield pending.popleft()
            if not chunk:
                return


def attr_float(
    attrs: dict[str, str],
    name: str,
    path: Path | str,
    what: str,
    default: float | None = None,
) -> float:
    """A finite float attribute; raise SumoInputError naming file and attribute otherwise."""
    raw = attrs.get(name)
    if raw is None:
        if default is None:
            raise SumoInputError(
                f"{what} file {path} has an element without the required attribute {name!r}."
            )
        return default
    try:
        value = float(raw)
    except ValueError:
        raise SumoInputError(
            f"{what} file {path} has {name}={_short(raw)!r}, which is not a number."
        ) from None
    if not math.isfinite(value):
        raise SumoInputError(
            f"{what} file {path} has {name}={_short(raw)!r}, which is not a finite number."
        )
    return value


def attr_str(attrs: dict[str, str], name: str, path: Path | str, what: str) -> str:
    """A required string attribute; raise SumoInputError naming file and attribute if absent."""
    raw = attrs.get(name)
    if raw is None:
        raise SumoInputError(f"{what} file {path} has an element without the attribute {name!r}.")
    return raw


def _short(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[:n] + "..."
