"""Reading input files and writing output files safely, for every stage.

Input: :func:`check_input_file` is the one check of a path given as a file to read (missing,
a folder, unreadable), and :func:`read_text` reads a text file as UTF-8 (a leading byte-order
mark is accepted) with one clear error for binary or non-UTF-8 content; :func:`read_csv_rows`
reads the rows of such a text file as CSV.

Output: every file SwarmPaint writes goes through :func:`atomic_write` (or its shorthands
:func:`write_text` and :func:`write_bytes`): the content goes to a temporary file in the same
folder, is flushed to the disk (``fsync``) and only then renamed over the target. A full disk,
a crash or an error part-way therefore leaves the previous file (or no file) and no temporary
file, never a truncated file that looks valid. Files written over a long time (a live
recording) use :class:`PartialFile`: they grow as ``NAME.partial`` and get their real name only
when closed. :func:`check_output_dir` and :func:`check_output_file` check a destination before
a long run, so that a bad ``--out`` fails at once instead of after the work.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import os
import secrets
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, Literal, overload

from swarmpaint.errors import InputDataError, OutputError, SwarmPaintError

PARTIAL_SUFFIX = ".partial"
"""Suffix of a file still being written by :class:`PartialFile`."""


def check_input_file(
    path: str | Path, what: str = "input file", error: type[SwarmPaintError] = InputDataError
) -> Path:
    """``path`` as a :class:`Path` when it is a readable regular file; else ``error`` saying why.

    The message tells a missing file from a folder or an unreadable file, since each has a
    different remedy.
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise error(f"{what} {p} is a directory, not a file")
        if not p.exists():
            if not p.is_symlink():
                raise error(f"{what} {p} does not exist")
            # exists() is False for a link to nothing and for a loop of links
            with contextlib.suppress(FileNotFoundError):
                os.stat(p)  # a loop raises ELOOP, named below
            raise error(f"{what} {p} is a symbolic link to {os.readlink(p)}, which does not exist")
        if not p.is_file():
            raise error(f"{what} {p} is not a regular file")
    except OSError as exc:
        raise error(f"cannot read {what} {p}: {_reason(exc)}") from exc
    if not os.access(p, os.R_OK):
        raise error(f"cannot read {what} {p}: permission denied")
    return p


def read_bytes(
    path: str | Path, what: str = "input file", error: type[SwarmPaintError] = InputDataError
) -> bytes:
    """The content of a file checked by :func:`check_input_file`."""
    p = check_input_file(path, what, error)
    try:
        return p.read_bytes()
    except OSError as exc:
        raise error(f"cannot read {what} {p}: {_reason(exc)}") from exc


MAX_IMAGE_PIXELS = 100_000_000
"""Largest image (width × height) SwarmPaint decodes, a 100-megapixel photo. A PNG of a few
hundred kilobytes can claim 30 000 × 30 000 px and decode into gigabytes."""


def check_image_header(data: bytes, what: str, path: str | Path) -> None:
    """InputDataError when the image in ``data`` is larger than :data:`MAX_IMAGE_PIXELS`, or an
    animated WebP (OpenCV decodes one as a black frame), told from its header alone
    (Pillow reads no pixels for it). Data Pillow cannot read is left to the decoder that
    follows, and its error."""
    import warnings

    from PIL import Image, UnidentifiedImageError

    size, frames = "", 1
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as image:
                width, height = image.size
                if image.format == "WEBP":  # others decode their first frame
                    frames = int(getattr(image, "n_frames", 1))
        if width * height > MAX_IMAGE_PIXELS:
            size = f"{width} x {height} px"
    except Image.DecompressionBombError:  # Pillow's own limit, above ours
        size = f"over {2 * (Image.MAX_IMAGE_PIXELS or 0) // 1_000_000} megapixels"
    except (UnidentifiedImageError, OSError, ValueError):
        return
    if size:
        raise InputDataError(
            f"{what} {path} is too large ({size}); SwarmPaint reads images of up to "
            f"{MAX_IMAGE_PIXELS // 1_000_000} megapixels: scale it down"
        )
    if frames > 1:
        raise InputDataError(
            f"{what} {path} is animated ({frames} frames): save the frame you want as PNG"
        )


def read_text(
    path: str | Path, what: str = "input file", error: type[SwarmPaintError] = InputDataError
) -> str:
    """A UTF-8 text file (a leading byte-order mark is dropped); ``error`` if binary or not UTF-8."""
    data = read_bytes(path, what, error)
    return decode_text(data, f"{what} {path}", error)


def read_csv_rows(
    path: str | Path, what: str = "CSV file", error: type[SwarmPaintError] = InputDataError
) -> list[list[str]]:
    """Every row of the UTF-8 CSV file ``path`` (:func:`read_text`); ``error`` if not CSV text."""
    text = read_text(path, what, error)
    try:
        return list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise error(f"{what} {path} is not a CSV text file: {exc}") from None


def decode_text(data: bytes, what: str, error: type[SwarmPaintError] = InputDataError) -> str:
    """``data`` decoded as UTF-8 without a byte-order mark; ``error`` naming ``what`` if it is not."""
    if b"\x00" in data:
        raise error(f"{what} is a binary file, not UTF-8 text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} is not UTF-8 text (byte {exc.start} is {data[exc.start : exc.start + 1]!r}); "
            "save it as UTF-8"
        ) from None


MAX_NPZ_BYTES = 256_000_000
"""Largest unpacked ``.npz`` SwarmPaint reads (a shipped gesture model unpacks to under 1 MB);
a zip bomb of a megabyte can claim gigabytes."""
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")


def read_npz(
    path: str | Path, what: str = "array file", error: type[SwarmPaintError] = InputDataError
) -> dict[str, Any]:
    """Every array of a NumPy ``.npz`` archive, never unpickling anything.

    A file that is not a zip archive, a damaged archive or one holding Python objects raises
    ``error`` naming ``what`` and the file (numpy's own advice to allow pickles is not shown:
    SwarmPaint never loads pickles).
    """
    import zipfile
    import zlib

    import numpy as np

    data = read_bytes(path, what, error)
    if not data.startswith(_ZIP_MAGIC):
        raise error(f"{what} {path} is not an .npz file (not a zip archive)")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            problem = _npz_size_problem(archive)
        arrays = {}
        if not problem:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        reason = "it holds Python objects" if "pickle" in str(exc) else _first_line(exc)
        raise error(f"{what} {path} is a damaged or foreign .npz file: {reason}") from None
    if problem:
        raise error(f"{what} {path}: {problem}: not a file SwarmPaint writes")
    foreign = sorted(k for k, v in arrays.items() if not isinstance(v, np.ndarray))
    if foreign:
        raise error(f"{what} {path} holds members that are not arrays: {', '.join(foreign)}")
    return arrays


def _npz_size_problem(archive: Any) -> str:
    """What makes the ``.npz`` ``archive`` too large to read, told from what it declares
    alone: over :data:`MAX_NPZ_BYTES` unpacked (a zip bomb), or an array header declaring more
    data than its member holds (numpy would allocate the declared size, 551 GiB for a header
    of a few bytes, first). Empty when neither."""
    import numpy as np

    fmt = np.lib.format
    claimed = sum(info.file_size for info in archive.infolist())
    if claimed > MAX_NPZ_BYTES:
        return f"it unpacks to {claimed / 1e6:.0f} MB, more than {MAX_NPZ_BYTES // 1_000_000} MB"
    for info in archive.infolist():
        if not info.filename.endswith(".npy"):
            continue
        with archive.open(info) as member:
            version = fmt.read_magic(member)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, _, dtype = read(member)
        declared = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if declared > info.file_size:
            return f"{info.filename} declares {declared} bytes of data but holds {info.file_size}"
    return ""


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:200] if text else type(exc).__name__


def check_output_dir(path: str | Path, what: str = "output folder", named: str = "") -> Path:
    """Create the folder ``path`` if needed and prove that files can be created in it.
    Errors name it as ``what`` and its path, or as ``named`` where given."""
    p = Path(path)
    named = named or f"{what} {p}"
    if p.exists() and not p.is_dir():
        raise OutputError(f"{named} is a file, expected a folder: give another path")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise OutputError(f"cannot write to {named}: {_reason(exc)}") from exc
    return p


def check_output_file(
    path: str | Path, what: str = "output file", inputs: Iterable[str | Path | None] = ()
) -> Path:
    """Check that the file ``path`` can be (re)written: not a folder, its folder writable, and
    none of the command's ``inputs`` (writing it would replace what the command reads)."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{what} {p} is a directory, expected a file name")
    if p.parent.exists() and not p.parent.is_dir():
        raise OutputError(f"cannot write {what} {p}: {p.parent} is a file, expected a folder")
    for source in inputs:
        if source is not None and p.exists() and Path(source).exists() and p.samefile(source):
            raise OutputError(
                f"{what} {p} is the input file {source}: give another name, or the input "
                "would be replaced by what is made from it"
            )
    check_output_dir(p.parent, named=f"the folder of {what} {p}")
    return p


@overload
def atomic_write(
    path: str | Path, mode: Literal["w"] = "w", what: str = ...
) -> contextlib.AbstractContextManager[IO[str]]: ...


@overload
def atomic_write(
    path: str | Path, mode: Literal["wb"], what: str = ...
) -> contextlib.AbstractContextManager[IO[bytes]]: ...


def atomic_write(
    path: str | Path, mode: Literal["w", "wb"] = "w", what: str = "output file"
) -> contextlib.AbstractContextManager[Any]:
    """A context manager giving a file object whose content replaces ``path`` on success only.

    Text mode writes UTF-8 with ``\\n`` line ends. Any exception inside the block, or a failure
    to write, flush or rename, removes the temporary file and leaves ``path`` as it was;
    :class:`OSError` is raised again as :class:`OutputError` naming the file.
    """
    return _atomic(Path(path), mode, what)


@contextlib.contextmanager
def _atomic(path: Path, mode: str, what: str) -> Iterator[Any]:
    if path.is_dir():
        raise OutputError(f"{what} {path} is a directory, expected a file name")
    tmp, fh = _open_beside(path, mode, what)
    try:
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        _remove(tmp)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {what} {path}: {_reason(exc)}") from exc
        raise
    _sync_dir(path.parent)


def write_text(path: str | Path, text: str, what: str = "output file") -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_write(path, "w", what) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes, what: str = "output file") -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_write(path, "wb", what) as fh:
        fh.write(data)
    return Path(path)


class PartialFile:
    """A binary file written over a long time: ``NAME.partial`` until :meth:`commit` names it.

    A crash while writing leaves ``NAME.partial`` (recoverable, but never mistaken for a
    finished file); :meth:`commit` flushes it to the disk and renames it to ``NAME``;
    :meth:`discard` removes it.
    """

    def __init__(self, path: str | Path, what: str = "output file") -> None:
        self.path = Path(path)
        self.partial_path = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
        self.what = what
        check_output_file(self.path, what)
        try:
            self.file: IO[bytes] = open(self.partial_path, "wb")  # noqa: SIM115
        except OSError as exc:
            raise OutputError(f"cannot write {what} {self.partial_path}: {_reason(exc)}") from exc

    def commit(self) -> Path:
        """Flush, close and rename to the final name; returns it."""
        try:
            if not self.file.closed:
                self.file.flush()
                os.fsync(self.file.fileno())
                self.file.close()
            os.replace(self.partial_path, self.path)
        except OSError as exc:
            raise OutputError(f"cannot finish {self.what} {self.path}: {_reason(exc)}") from exc
        _sync_dir(self.path.parent)
        return self.path

    def discard(self) -> None:
        """Close and remove the partial file."""
        with contextlib.suppress(OSError):
            self.file.close()
        _remove(self.partial_path)

    def keep_partial(self) -> Path:
        """Close the file under its partial name, for what it holds (a write that failed part-way:
        the earlier file of the final name stays as it was); returns the partial name."""
        with contextlib.suppress(OSError):
            self.file.close()
        return self.partial_path


def _open_beside(path: Path, mode: str, what: str) -> tuple[Path, IO[Any]]:
    """A new temporary file in the folder of ``path`` (hidden name, permissions as for ``open``)."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"cannot write {what} {path}: {_reason(exc)}") from exc
        if mode == "wb":
            return tmp, os.fdopen(fd, "wb")
        return tmp, os.fdopen(fd, "w", encoding="utf-8", newline="")
    raise OutputError(f"cannot write {what} {path}: no free temporary name in its folder")


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


def _sync_dir(folder: Path) -> None:
    """Make a rename durable (best effort: not every platform can open a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    if exc.errno == errno.EFBIG:
        return "file too large"
    return exc.strerror or str(exc)
