"""The run logs' file format: rows of float64 streamed to disk, then one ``.npz``.

A process that logs (the SITL's ``sitl.npz``, the autopilot's ``autopilot.npz``) appends its
rows to ``NAME.rows`` as it runs, ``CHUNK_ROWS`` at a time, so its memory stays flat however
long the run: the file is a header line (magic, then the column names as JSON, padded to a
multiple of 64 bytes) and the rows, little-endian float64, row after row. A process killed
mid-run leaves a readable stream (a torn last row is ignored). On a normal exit ``assemble``
turns it into the ``.npz`` every reader takes (``data``: rows x columns, ``columns``: the
names, as ``np.savez_compressed`` writes them), copying chunk by chunk, and removes it.
``npz_chunks`` reads an ``.npz``'s ``data`` back the same way, without loading it whole.
"""
from __future__ import annotations

import json
import math
import os
import struct
import zipfile
from pathlib import Path
from typing import Iterator

import numpy as np

MAGIC = b"OSMCROWS1 "
SUFFIX = ".rows"
CHUNK_ROWS = 1024               # rows held in memory before they go to disk
COPY_ROWS = 16384               # rows per read when assembling or scanning
_F8 = np.dtype("<f8")


def stream_path(npz_path: Path) -> Path:
    """Where the rows of ``DIR/NAME.npz`` stream to while the run goes: ``DIR/NAME.rows``."""
    return Path(npz_path).with_suffix(SUFFIX)


def _header(columns: list[str]) -> bytes:
    text = MAGIC + json.dumps({"columns": list(columns)}).encode()
    pad = -(len(text) + 1) % 64
    return text + b" " * pad + b"\n"


class RowWriter:
    """Rows appended to a stream file; at most ``chunk_rows`` of them in memory, as the
    stream's bytes: a row packed by one ``struct`` call (a third of what ``array("d")``'s
    extend by a tuple costs, which converts item by item; a list of tuples turned into a numpy
    array cost more than the row's own computing)."""

    def __init__(self, path: Path, columns: list[str], chunk_rows: int = CHUNK_ROWS):
        self.path = Path(path)
        self.columns = list(columns)
        self.chunk_rows = chunk_rows
        self._pack = struct.Struct(f"<{len(self.columns)}d").pack   # little-endian float64
        self._row_bytes = 8 * len(self.columns)
        self._values = bytearray()
        self._limit = chunk_rows * self._row_bytes
        self.written = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._file.write(_header(self.columns))

    @property
    def held(self) -> int:
        """Rows in memory, not yet written."""
        return len(self._values) // self._row_bytes

    @property
    def count(self) -> int:
        return self.written + self.held

    def add(self, row: tuple) -> None:
        """One row of ``len(columns)`` numbers (bools and ints as floats)."""
        try:
            packed = self._pack(*row)
        except struct.error:
            if len(row) != len(self.columns):
                raise ValueError(f"{self.path.name}: a row of {len(row)} values for "
                                 f"{len(self.columns)} columns") from None
            # a None (not known yet): NaN, as a float array makes it
            packed = self._pack(*[math.nan if v is None else v for v in row])
        self._values += packed
        if len(self._values) >= self._limit:
            self.flush()

    def flush(self) -> None:
        if self._values:
            self._file.write(self._values)
            self.written += self.held
            self._values = bytearray()
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()

    def save(self, npz_path: Path) -> None:
        """Close the stream and assemble it into ``npz_path`` (the stream is removed)."""
        self.close()
        assemble(self.path, npz_path)

    def finish(self, npz_path: Path | None, keep: bool = True) -> None:
        """Assemble into ``npz_path`` if ``keep`` and there are rows; else remove the stream."""
        if keep and npz_path is not None and self.count:
            self.save(npz_path)
        else:
            self.discard()

    def discard(self) -> None:
        self.close()
        self.path.unlink(missing_ok=True)


def read_header(f) -> tuple[list[str], int]:
    """The column names and the byte offset of the first row."""
    line = f.readline(1 << 20)
    if not line.startswith(MAGIC) or not line.endswith(b"\n"):
        raise ValueError(f"{getattr(f, 'name', 'stream')}: not a row stream")
    return list(json.loads(line[len(MAGIC):])["columns"]), len(line)


def stream_rows(path: Path) -> tuple[list[str], int]:
    """The columns and the number of whole rows in a stream (a torn last row left out)."""
    with open(path, "rb") as f:
        columns, offset = read_header(f)
    size = os.path.getsize(path) - offset
    return columns, max(size, 0) // (8 * len(columns))


def stream_chunks(path: Path, chunk_rows: int = COPY_ROWS) -> Iterator[np.ndarray]:
    """A stream's whole rows, ``chunk_rows`` at a time, as (k, columns) float64 arrays."""
    columns, total = stream_rows(path)
    width = 8 * len(columns)
    with open(path, "rb") as f:
        read_header(f)
        done = 0
        while done < total:
            k = min(chunk_rows, total - done)
            yield np.frombuffer(f.read(k * width), dtype=_F8).reshape(k, len(columns))
            done += k


def last_value(path: Path, column: int = 0) -> float | None:
    """A column of the stream's last whole row (the time a running process has logged)."""
    columns, total = stream_rows(path)
    if total == 0:
        return None
    with open(path, "rb") as f:
        _, offset = read_header(f)
        f.seek(offset + (total - 1) * 8 * len(columns) + 8 * column)
        return float(np.frombuffer(f.read(8), dtype=_F8)[0])


def assemble(path: Path, npz_path: Path) -> None:
    """Stream file -> ``npz_path`` (``data``, ``columns``), as ``np.savez_compressed`` would
    write them, in bounded memory; then the stream is removed."""
    columns, total = stream_rows(path)
    header = {"descr": np.lib.format.dtype_to_descr(_F8), "fortran_order": False,
              "shape": (total, len(columns))}
    tmp = Path(npz_path).with_name(Path(npz_path).name + ".part")
    with zipfile.ZipFile(tmp, mode="w", compression=zipfile.ZIP_DEFLATED,
                         allowZip64=True) as zf:
        with zf.open("data.npy", "w", force_zip64=True) as fid:
            np.lib.format.write_array_header_1_0(fid, header)
            for chunk in stream_chunks(path):
                fid.write(chunk.tobytes())
        with zf.open("columns.npy", "w", force_zip64=True) as fid:
            np.lib.format.write_array(fid, np.array(columns))
    os.replace(tmp, npz_path)
    Path(path).unlink()


def npz_chunks(npz_path: Path, chunk_rows: int = COPY_ROWS
               ) -> tuple[list[str], int, Iterator[np.ndarray]]:
    """The column names of an ``.npz`` log, its number of rows and an iterator over its
    ``data`` rows, read ``chunk_rows`` at a time (the whole array is never in memory)."""
    with np.load(npz_path) as f:
        columns = [str(c) for c in f["columns"]]
    with zipfile.ZipFile(npz_path) as zf, zf.open("data.npy") as fid:
        shape = _read_header(fid)[0]
    return columns, shape[0], _npz_rows(Path(npz_path), chunk_rows)


def _read_header(fid):
    version = np.lib.format.read_magic(fid)
    read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
            else np.lib.format.read_array_header_2_0)
    return read(fid)


def _npz_rows(npz_path: Path, chunk_rows: int) -> Iterator[np.ndarray]:
    with zipfile.ZipFile(npz_path) as zf, zf.open("data.npy") as fid:
        shape, fortran, dtype = _read_header(fid)
        if fortran or len(shape) != 2:
            raise ValueError(f"{npz_path}: data is not a C-ordered 2-D array")
        total, width = shape[0], shape[1] * dtype.itemsize
        done = 0
        while done < total:
            k = min(chunk_rows, total - done)
            raw = fid.read(k * width)
            yield np.frombuffer(raw, dtype=dtype).reshape(k, shape[1])
            done += k
