"""Import a CSV of sampled channels (one column per channel, optionally gzipped) as a gearcm recording.

The CSV is parsed in blocks of rows, so memory stays bounded whatever its length.
"""

from __future__ import annotations

import csv
import gzip
import io
import itertools
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

import numpy as np

from service.exceptions import InputNotFound, InvalidInput
from service.recording import schemas as s
from service.recording.writer import DEFAULT_CHUNK_SIZE, RecordingWriter

__all__ = ["import_csv"]

_NS_PER_S = 1_000_000_000
_ROWS_PER_READ = 4096  # rows parsed at once (rounded to whole message blocks)


def _open_text(path: Path) -> IO[str]:
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8", newline="")
    return open(path, encoding="utf-8", newline="")


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _parse_rows(
    lines: list[str], line_numbers: list[int], n_columns: int, delimiter: str, name: str
) -> np.ndarray:
    """Parse CSV lines into an array of shape (n_rows, n_columns); errors name the file line and column."""
    try:
        rows = list(csv.reader(lines, delimiter=delimiter))
    except csv.Error as e:
        raise InvalidInput(f"{name}: near line {line_numbers[0]}: {e}") from e
    for number, row in zip(line_numbers, rows, strict=True):
        if len(row) != n_columns:
            raise InvalidInput(f"{name}: line {number} has {len(row)} columns, expected {n_columns}")
    try:
        values = np.array(rows, dtype=np.float64)
    except ValueError:
        values = None
    if values is not None and np.isfinite(values).all():
        return values
    for number, row in zip(line_numbers, rows, strict=True):  # find the offending cell for the message
        for column, cell in enumerate(row, start=1):
            if not _is_finite_number(cell):
                raise InvalidInput(f"{name}: line {number}, column {column}: {cell!r} is not a finite number")
    raise InvalidInput(f"{name}: lines {line_numbers[0]}-{line_numbers[-1]} cannot be parsed")


def _is_finite_number(cell: str) -> bool:
    try:
        return np.isfinite(float(cell))
    except ValueError:
        return False


def _batches(lines: Iterator[tuple[int, str]], size: int, name: str) -> Iterator[list[tuple[int, str]]]:
    """Lists of up to ``size`` (line number, line) pairs; read errors (a damaged .gz) become InvalidInput."""
    while True:
        try:
            batch = list(itertools.islice(lines, size))
        except (OSError, EOFError, UnicodeDecodeError) as e:
            raise InvalidInput(f"{name}: cannot read the file ({type(e).__name__}: {e})") from e
        if not batch:
            return
        yield batch


def _data_lines(text: IO[str], first_line: int) -> Iterator[tuple[int, str]]:
    """(line number, line) of the non-blank lines from ``first_line`` on."""
    for number, line in enumerate(text, start=first_line):
        if line.strip():
            yield number, line


def import_csv(
    csv_path: str | os.PathLike,
    out_path: str | os.PathLike | IO[bytes],
    *,
    sample_rate_hz: float,
    channels: Sequence[str] | None = None,
    quantity: str = "acceleration",
    unit: str = "m/s^2",
    label: str | None = None,
    speed_rpm: float | None = None,
    torque_nm: float | None = None,
    block_s: float = 0.1,
    start_time_ns: int = 0,
    delimiter: str = ",",
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    block_encoding: str = "protobuf",
) -> dict:
    """Convert a CSV with one column per channel into a gearcm MCAP recording.

    Parameters
    ----------
    csv_path : path
        ``.csv`` or ``.csv.gz``. The first row is a header if any of its cells is not a number.
    out_path : path or binary stream
        Where to write the recording (atomically, for a path).
    sample_rate_hz : float
        Sampling rate of every column (Hz); CSVs rarely say, so it is required.
    channels : sequence of str, optional
        Channel names. Default: the header, or ``ch0, ch1, ...`` without one. If the file has a header and
        every name is in it, those columns are selected; otherwise one name per column renames them.
    quantity, unit : str
        Physical quantity and unit of all columns, e.g. ``"acceleration"`` in ``"m/s^2"``, ``"g"`` or ``"V"``.
    label : str, optional
        Stored as ``state`` in the ``gearcm.labels`` metadata (with ``source``, the CSV file name).
    speed_rpm, torque_nm : float, optional
        Operating point; if both are given, written once per block on ``/operating_state``.
    block_s : float
        Seconds of samples per message.
    start_time_ns : int
        Time of the first row (ns).

    Returns
    -------
    dict
        ``channels`` (names), ``n_samples`` (rows), ``duration_s``.

    Raises
    ------
    InputNotFound
        ``csv_path`` does not exist.
    InvalidInput
        Non-positive sample rate, empty file, wrong column count (with the line number), a cell that is not
        a number (with line and column), channel names that do not fit the columns.
    """
    path = Path(csv_path)
    name = path.name
    try:
        rate = float(sample_rate_hz)
    except (TypeError, ValueError):
        raise InvalidInput(f"sample_rate_hz must be a number, got {sample_rate_hz!r}") from None
    if not rate > 0 or rate == float("inf"):
        raise InvalidInput(f"sample_rate_hz must be positive and finite, got {sample_rate_hz!r}")
    if not block_s > 0:
        raise InvalidInput(f"block_s must be positive, got {block_s!r}")
    if (speed_rpm is None) != (torque_nm is None):
        raise InvalidInput("give both speed_rpm and torque_nm, or neither")
    if not path.is_file():
        raise InputNotFound(f"{csv_path}: no such CSV file")

    n_block = max(1, round(block_s * rate))
    rows_per_read = n_block * max(1, round(_ROWS_PER_READ / n_block))
    try:
        text = _open_text(path)
        first = text.readline()
    except (OSError, EOFError, UnicodeDecodeError) as e:
        raise InvalidInput(f"{name}: cannot read the file ({e})") from e
    with text:
        header_cells = next(csv.reader([first], delimiter=delimiter), [])
        if not first.strip() or not header_cells:
            raise InvalidInput(f"{name}: the file is empty")
        has_header = not all(_is_number(cell) for cell in header_cells)
        n_columns = len(header_cells)
        header = [cell.strip() for cell in header_cells] if has_header else None
        columns, names = _select_columns(name, header, n_columns, channels)

        labels = {"state": label, "source": name}
        lines = _data_lines(text, 2)
        if not has_header:
            lines = itertools.chain([(1, first)], lines)
        n_rows = 0
        with RecordingWriter(out_path, chunk_size=chunk_size, block_encoding=block_encoding) as writer:
            writer.write_metadata(s.METADATA_LABELS, labels)
            writer.write_metadata(
                s.METADATA_PARAMS,
                {
                    "sample_rate_hz": rate,
                    "channels": names,
                    "quantity": quantity,
                    "unit": unit,
                    "speed_rpm": speed_rpm,
                    "torque_nm": torque_nm,
                    "source": name,
                },
            )
            for batch in _batches(lines, rows_per_read, name):
                numbers = [number for number, _ in batch]
                values = _parse_rows([line for _, line in batch], numbers, n_columns, delimiter, name)
                t0 = start_time_ns + round(n_rows * _NS_PER_S / rate)
                with writer.batch():
                    for column, channel in zip(columns, names, strict=True):
                        samples = values[:, column]
                        writer.write_vibration(channel, samples, rate, quantity, unit, t0, block_s=block_s)
                    if speed_rpm is not None:
                        for k in range(0, len(batch), n_block):
                            time_ns = start_time_ns + round((n_rows + k) * _NS_PER_S / rate)
                            writer.write_operating_state(time_ns, speed_rpm, torque_nm)
                n_rows += len(batch)
            if n_rows == 0:
                raise InvalidInput(f"{name}: no data rows")
    return {"channels": names, "n_samples": n_rows, "duration_s": n_rows / rate}


def _select_columns(
    name: str, header: list[str] | None, n_columns: int, channels: Sequence[str] | None
) -> tuple[list[int], list[str]]:
    """Column indices to import and their channel names."""
    if channels is None:
        names = header if header is not None else [f"ch{i}" for i in range(n_columns)]
        if len(set(names)) != len(names):
            raise InvalidInput(f"{name}: the header has repeated column names: {names}")
        return list(range(n_columns)), names
    names = [str(c) for c in channels]
    if not names or len(set(names)) != len(names):
        raise InvalidInput(f"channels must be distinct names, got {names}")
    if header is not None and all(c in header for c in names):
        return [header.index(c) for c in names], names
    if len(names) != n_columns:
        raise InvalidInput(
            f"{name}: the file has {n_columns} columns but {len(names)} channel names were given: {names}"
        )
    return list(range(n_columns)), names
