"""Atomic output files, output checks and the input-path check (swarmpaint.files)."""

from __future__ import annotations

import ast
import errno
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmpaint.errors import InputDataError, OutputError
from swarmpaint.files import (
    PARTIAL_SUFFIX,
    PartialFile,
    atomic_write,
    check_image_header,
    check_input_file,
    check_output_dir,
    read_csv_rows,
    write_bytes,
    write_text,
)

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "swarmpaint"


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith((".tmp", PARTIAL_SUFFIX)))


def test_a_write_that_fails_part_way_keeps_the_old_file_and_leaves_no_temporary(
    tmp_path: Path,
) -> None:
    path = write_text(tmp_path / "report.json", '{"old": true}\n')
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    with (  # noqa: PT012
        pytest.raises(OutputError, match=r"report\.json: no space left on the device"),
        atomic_write(path, "w", "report") as fh,
    ):
        fh.write('{"new": ')
        raise full
    assert path.read_text(encoding="utf-8") == '{"old": true}\n'
    assert _leftovers(tmp_path) == []
    with pytest.raises(OutputError), atomic_write(tmp_path / "new.png", "wb") as fh:  # noqa: PT012
        fh.write(b"\x89PNG")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]


def test_an_interrupt_while_writing_leaves_nothing_behind(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt), atomic_write(tmp_path / "a.csv") as fh:  # noqa: PT012
        fh.write("t_s,x_m\n")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_finished_write_replaces_the_file_whole(tmp_path: Path) -> None:
    path = write_bytes(tmp_path / "m.npz", b"old")
    os.chmod(path, 0o644)
    write_bytes(path, b"new content")
    assert path.read_bytes() == b"new content"
    assert _leftovers(tmp_path) == []
    assert path.stat().st_mode & 0o777 == 0o666 & ~_umask()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_partial_file_gets_its_name_only_when_committed(tmp_path: Path) -> None:
    part = PartialFile(tmp_path / "rec.jsonl", "recording")
    part.file.write(b'{"format": "x"}\n')
    part.file.flush()
    assert _leftovers(tmp_path) == ["rec.jsonl.partial"]
    assert not (tmp_path / "rec.jsonl").exists()
    assert part.commit() == tmp_path / "rec.jsonl"
    assert (tmp_path / "rec.jsonl").read_bytes() == b'{"format": "x"}\n'
    assert _leftovers(tmp_path) == []
    other = PartialFile(tmp_path / "other.jsonl")
    other.discard()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.jsonl"]


def test_output_checks_name_the_problem(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    with pytest.raises(OutputError, match="is a file, expected a folder"):
        check_output_dir(blocker, "report folder")
    with pytest.raises(OutputError, match="Not a directory"):
        check_output_dir(blocker / "sub" / "deeper")
    assert check_output_dir(tmp_path / "new" / "dir").is_dir()
    with pytest.raises(OutputError, match="is a directory, expected a file name"):
        write_text(tmp_path, "x")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_an_unwritable_folder_is_refused(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="cannot write to report folder"):
            check_output_dir(locked, "report folder")
    finally:
        locked.chmod(0o700)


def test_the_input_check_tells_missing_from_folder(tmp_path: Path) -> None:
    with pytest.raises(InputDataError, match=r"drawn path .* does not exist"):
        check_input_file(tmp_path / "absent.csv", "drawn path")
    with pytest.raises(InputDataError, match="is a directory, not a file"):
        check_input_file(tmp_path, "drawn path")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(InputDataError, match="is not a regular file"):
        check_input_file(fifo, "drawn path")
    (tmp_path / "to-nothing").symlink_to(tmp_path / "gone.csv")
    with pytest.raises(InputDataError, match=r"to-nothing is a symbolic link to .*gone\.csv, wh"):
        check_input_file(tmp_path / "to-nothing", "drawn path")
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    with pytest.raises(InputDataError, match=r"drawn path .*a: Too many levels of symbolic links"):
        check_input_file(tmp_path / "a", "drawn path")


def test_one_csv_reader_serves_every_csv_input(tmp_path: Path) -> None:
    from swarmpaint.config import ScreenConfig
    from swarmpaint.gestures.csvio import read_csv
    from swarmpaint.trajectory.csvio import read_drawn_csv

    good = write_text(tmp_path / "good.csv", '\ufeffa,"b,c"\r\n1,2\r\n')
    assert read_csv_rows(good) == [["a", "b,c"], ["1", "2"]]
    huge = write_text(tmp_path / "huge.csv", "label,x0\n" + "1" * 200_000 + ",0\n")
    with pytest.raises(InputDataError, match=r"drawn path .*huge.csv is not a CSV text file"):
        read_drawn_csv(huge, ScreenConfig())
    with pytest.raises(InputDataError, match=r"landmark CSV .*huge.csv is not a CSV text file"):
        read_csv(huge)


def _limit_file_size(limit_bytes: int) -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))


def test_a_full_disk_keeps_the_previous_processed_path(tmp_path: Path) -> None:
    """A real command whose output grows past the file-size limit (as on a full disk)."""
    t_s = np.linspace(0.0, 60.0, 1200)
    x_px = 320 + 300 * np.sin(t_s)
    y_px = 240 + 200 * np.cos(0.7 * t_s)
    rows = "\n".join(f"{t:.3f},{x:.2f},{y:.2f}" for t, x, y in zip(t_s, x_px, y_px, strict=True))
    drawn = write_text(tmp_path / "drawn.csv", "t_s,x_px,y_px\n" + rows + "\n")
    out = write_text(tmp_path / "path.csv", "t_s,x_m,y_m,z_m\n0,0,0,1\n")
    command = [sys.executable, "-m", "swarmpaint.app.cli", "trajectory", "process"]
    result = subprocess.run(
        [*command, str(drawn), "--out", str(out), "--method", "none"],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: _limit_file_size(4096),
        check=False,
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"swarmpaint trajectory: error: cannot write processed path {out}: file too large"
    ]
    assert out.read_text(encoding="utf-8") == "t_s,x_m,y_m,z_m\n0,0,0,1\n"
    assert _leftovers(tmp_path) == []
    ok = subprocess.run(
        [*command, str(drawn), "--out", str(out), "--method", "none"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    assert len(out.read_text(encoding="utf-8")) > 4096


ALLOWED_RAW_WRITES = {
    ("perception/hand_model.py", "bundle_from_wheel"): "builds a zip in memory (io.BytesIO)",
    ("app/quiet.py", "quiet_native_logs"): "reopens the terminal's descriptor as sys.stderr",
    ("app/cli.py", "main"): "sends what a full disk left in stdout's buffer to os.devnull",
}
"""Functions allowed to write without :mod:`swarmpaint.files`, and why."""


def _mode(call: ast.Call, position: int) -> str:
    if len(call.args) > position and isinstance(call.args[position], ast.Constant):
        return str(call.args[position].value)
    for kw in call.keywords:
        if kw.arg == "mode" and isinstance(kw.value, ast.Constant):
            return str(kw.value.value)
    return "r"


SERIALIZERS = {"savefig": 0, "savez": 0, "savez_compressed": 0, "imwrite": 0, "dump": 1}
"""Calls that write to their argument at this position, allowed only into an atomic writer."""


def _atomic_names(func: ast.AST) -> set[str]:
    """Names bound by ``with atomic_write(...) as NAME`` inside ``func``."""
    return {
        item.optional_vars.id
        for node in ast.walk(func)
        if isinstance(node, ast.With)
        for item in node.items
        if isinstance(item.context_expr, ast.Call)
        and getattr(item.context_expr.func, "id", None) == "atomic_write"
        and isinstance(item.optional_vars, ast.Name)
    }


def _is_raw_write(call: ast.Call, atomic: set[str]) -> bool:
    name = getattr(call.func, "attr", getattr(call.func, "id", ""))
    if name in {"write_text", "write_bytes"}:
        return isinstance(call.func, ast.Attribute)
    if name == "open":
        return bool(set(_mode(call, 1 if isinstance(call.func, ast.Name) else 0)) & set("wax+"))
    if name in SERIALIZERS or (
        name == "save"
        and getattr(call.func, "value", None) is not None
        and getattr(call.func.value, "id", "") == "np"
    ):
        position = SERIALIZERS.get(name, 0)
        target = call.args[position] if len(call.args) > position else None
        return not (isinstance(target, ast.Name) and target.id in atomic)
    if name in {"ZipFile", "GzipFile"} and set(_mode(call, 1)) & set("wax"):
        return not any(kw.arg == "fileobj" for kw in call.keywords)
    return False


def _raw_writes(tree: ast.AST) -> list[tuple[int, str, str]]:
    """``(line, function, call)`` of every write that bypasses the atomic writer."""
    found = []
    for func in ast.walk(tree):
        if isinstance(func, ast.FunctionDef | ast.AsyncFunctionDef):
            atomic = _atomic_names(func)
            for call in (n for n in ast.walk(func) if isinstance(n, ast.Call)):
                if _is_raw_write(call, atomic):
                    name = getattr(call.func, "attr", getattr(call.func, "id", ""))
                    found.append((call.lineno, func.name, name))
    return found


def test_every_output_file_goes_through_the_atomic_writer() -> None:
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE).as_posix()
        if relative == "files.py":
            continue
        for line, function, call in _raw_writes(ast.parse(path.read_text(encoding="utf-8"))):
            if (relative, function) not in ALLOWED_RAW_WRITES:
                offenders.append(f"{relative}:{line} {function}() calls {call}")
    assert offenders == []


def test_the_write_finder_finds_raw_writes() -> None:
    source = (
        "def f(p, fig):\n"
        "    p.write_text('x')\n"
        "    open(p, 'w')\n"
        "    p.open('ab')\n"
        "    fig.savefig(p)\n"
        "    with atomic_write(p, 'wb') as fh:\n"
        "        fig.savefig(fh)\n"
        "    open(p)\n"
        "    json.dump({}, p)\n"
        "    np.save(p, 1)\n"
        "    model.save(p)\n"
    )
    calls = [call for _, _, call in _raw_writes(ast.parse(source))]
    assert calls == ["write_text", "open", "open", "savefig", "dump", "save"]


def test_an_image_too_large_to_decode_is_refused_from_its_header(png_claiming: Any) -> None:
    """A 12 000 x 10 000 px claim is over the limit and named; Pillow's own bomb limit (a
    20 000 x 20 000 px claim) is refused as well; a small image and non-image data pass on."""
    with pytest.raises(InputDataError, match=r"image file a.png is too large \(12000 x 10000 px\)"):
        check_image_header(png_claiming(12_000, 10_000), "image file", "a.png")
    with pytest.raises(InputDataError, match=r"too large \(over 178 megapixels\).*scale it down"):
        check_image_header(png_claiming(20_000, 20_000), "image file", "a.png")
    check_image_header(png_claiming(10_000, 10_000), "image file", "a.png")  # 100 Mpx: allowed
    check_image_header(b"not an image", "image file", "a.png")


def test_an_animated_image_is_refused_naming_its_frames(tmp_path: Path) -> None:
    """OpenCV decodes an animated WebP as one black frame; the header says it is animated."""
    from PIL import Image

    frames = [Image.new("L", (20, 20), value) for value in (0, 128, 255)]
    path = tmp_path / "moving.webp"
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=100)
    with pytest.raises(InputDataError, match=r"moving.webp is animated \(3 frames\)"):
        check_image_header(path.read_bytes(), "image file", path)
    frames[0].save(tmp_path / "still.webp")
    check_image_header((tmp_path / "still.webp").read_bytes(), "image file", path)


def test_an_npz_claiming_more_than_it_holds_is_refused_before_allocating(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A header of a few bytes declaring 8 GB made numpy allocate them; a zip bomb unpacked
    to gigabytes. Both are refused from what the archive declares."""
    import io
    import zipfile

    from swarmpaint import files

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**9,)}
    )
    path = tmp_path / "huge.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("w.npy", header.getvalue())  # the header, and none of the data
    with pytest.raises(
        InputDataError,
        match=r"huge.npz: w.npy declares 8000000000 bytes of data but holds \d+: not a",
    ):
        files.read_npz(path)
    np.savez_compressed(tmp_path / "zeros.npz", w=np.zeros(1000))
    monkeypatch.setattr(files, "MAX_NPZ_BYTES", 4000)
    with pytest.raises(
        InputDataError, match=r"zeros.npz: it unpacks to 0 MB, more than 0 MB: not a file"
    ):
        files.read_npz(tmp_path / "zeros.npz")
