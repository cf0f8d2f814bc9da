"""The files of a flight log, read without trusting them: CSV rows and frame images.

:func:`read_csv_rows` reads a EuRoC-style CSV (``stamp_ns,v1,v2,...``) and
returns the good rows *and* the bad ones (garbage, wrong column count, a last
line cut short) with their line numbers, so the caller can refuse or skip them
under the sensor's policy (:mod:`prgflow.logpolicy`).  :func:`frame_problem`
checks a frame file cheaply before the run: present, a readable image header
of the expected size and, for PNG, the end-of-image chunk a truncated file
lacks.  :func:`load_yaml` and :func:`yaml_numbers` read ``sensor.yaml`` files,
naming the file and key of a bad value.

Convention: stamps are integer nanoseconds on disk; sizes are ``(width, height)`` px.
"""

from __future__ import annotations

import os
import struct
from collections import Counter
from dataclasses import dataclass, field

import cv2
import numpy as np
import yaml

from prgflow.errors import DataError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the IEND chunk that ends every complete PNG


@dataclass
class CsvRows:
    """The parsed rows of one CSV: stamps ``[N]`` int64 ns, values ``[N, k]``, and what was bad."""

    path: str
    stamps: np.ndarray
    values: np.ndarray
    bad: list[tuple[int, str]] = field(default_factory=list)  # (line number, what is wrong)

    def refuse_bad(self, advice: str) -> None:
        """DataError naming the first bad line (and how many more), unless there is none."""
        if self.bad:
            lineno, why = self.bad[0]
            more = f" (and {len(self.bad) - 1} more bad lines)" if len(self.bad) > 1 else ""
            raise DataError(f"{self.path}:{lineno}: {why}{more}; {advice}")


def _read_text(path: str, what: str) -> str:
    if not os.path.exists(path):
        raise DataError(f"{path} not found: {what}")
    if not os.path.isfile(path):
        raise DataError(f"{path} is not a file: {what}")
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as err:
        raise DataError(f"cannot read {path}: {err.strerror or err}") from None
    return data.decode("utf-8", errors="replace")  # undecodable bytes make their line bad, not the whole file


def _parse_line(parts: list[str]) -> tuple[int, list[float]] | None:
    try:
        stamp = int(parts[0])
        return stamp, [float(x) for x in parts[1:]]
    except ValueError:
        return None


def read_csv_rows(path: str, min_cols: int, what: str = "a EuRoC sensor file") -> CsvRows:
    """Rows of ``path`` with at least ``min_cols`` numbers (stamp included); '#' lines skipped; NaN allowed.

    Every data line must have the column count most lines have; a last line
    without a line end is bad (the file was cut inside it).  DataError when the
    file is missing, has no data line, or no good one.
    """
    text = _read_text(path, what)
    lines = text.splitlines()
    data = [(n, ln.strip()) for n, ln in enumerate(lines, 1) if ln.strip() and not ln.strip().startswith("#")]
    if not data:
        raise DataError(f"{path} has no data rows (an empty file?): {what} lists one sample per line")
    parsed = [(n, ln, _parse_line([p.strip() for p in ln.split(",")])) for n, ln in data]
    widths = Counter(len(p[1]) + 1 for _n, _l, p in parsed if p is not None)
    ncols = max((w for w in widths if w >= min_cols), key=lambda w: (widths[w], w), default=None)
    ends_open = bool(text) and not text.endswith(("\n", "\r"))
    cut_line = data[-1][0] if ends_open and data[-1][0] == len(lines) else None
    stamps, rows, bad = [], [], []
    for n, ln, p in parsed:
        if n == cut_line:
            bad.append((n, f"the file ends inside this line (no line end), so it was cut short: {ln[:60]!r}"))
        elif p is None:
            bad.append((n, f"not a number in {ln[:60]!r}"))
        elif len(p[1]) + 1 != ncols:
            bad.append((n, f"expected {ncols or min_cols} columns, got {len(p[1]) + 1}"))
        else:
            stamps.append(p[0])
            rows.append(p[1])
    if not rows:
        n, why = bad[0]
        raise DataError(f"{path}: no line is a row of {min_cols} or more numbers, so this is not {what} (line {n}: {why})")
    return CsvRows(path, np.asarray(stamps, dtype=np.int64), np.asarray(rows, dtype=np.float64), bad)


def read_frame_list(path: str) -> tuple[list[int], list[str], list[tuple[int, str]]]:
    """``cam0/data.csv`` -> (stamps ns, file names, bad lines as (line number, what is wrong))."""
    text = _read_text(path, "a EuRoC camera folder lists its frames there")
    stamps, names, bad = [], [], []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        stamp, _, name = line.partition(",")
        name = name.strip()
        try:
            value = int(stamp.strip())
        except ValueError:
            bad.append((n, f"not a timestamp in {line[:60]!r}"))
            continue
        if not name or "\ufffd" in name:
            bad.append((n, f"no frame file name in {line[:60]!r}"))
            continue
        stamps.append(value)
        names.append(name)
    if not stamps and not bad:
        raise DataError(f"{path} lists no frames (an empty file?); a EuRoC frame list has lines 'stamp_ns,file.png'")
    return stamps, names, bad


def png_size(head: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from the first 24 bytes of a PNG, or None if they are not a PNG header."""
    if len(head) < 24 or not head.startswith(PNG_SIGNATURE) or head[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", head[16:24])


def frame_size(path: str) -> tuple[int, int] | None:
    """``(width, height)`` of an image file (PNG: from its header; others decoded), None if unreadable."""
    try:
        with open(path, "rb") as f:
            size = png_size(f.read(24))
    except OSError:
        return None
    if size is not None:
        return size
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    return None if img is None else (img.shape[1], img.shape[0])


def frame_problem(path: str, size: tuple[int, int] | None) -> str | None:
    """What is wrong with frame file ``path`` (expected ``size`` = (w, h) or None), or None.

    Cheap: a PNG is checked by its header and its last 12 bytes; other
    formats only for presence (they are decoded, and checked, during the run).
    """
    if not os.path.isfile(path):
        return "missing" if not os.path.exists(path) else "not a file"
    try:
        with open(path, "rb") as f:
            head = f.read(24)
            if not head.startswith(PNG_SIGNATURE):
                return None if head else "empty"
            f.seek(max(0, os.path.getsize(path) - len(PNG_END)))
            tail = f.read()
    except OSError as err:
        return f"unreadable ({err.strerror or err})"
    got = png_size(head)
    if got is None:
        return "not a readable PNG (no header)"
    if tail != PNG_END:
        return "truncated (the PNG has no end chunk)"
    if size is not None and tuple(got) != tuple(size):
        return f"{got[0]}x{got[1]} px, the camera's frames are {size[0]}x{size[1]}"
    return None


def load_yaml(path: str) -> dict:
    """A YAML mapping from ``path`` (``{}`` when the file is absent); DataError when it is broken or not a mapping."""
    if not os.path.isfile(path):
        return {}
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"cannot read {path}: {err}") from None
    # OpenCV-style YAML files start with a %YAML:1.0 directive PyYAML rejects
    text = "\n".join(line for line in text.splitlines() if not line.startswith("%YAML"))
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise DataError(f"{path} is not valid YAML: {str(err).splitlines()[0]}") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise DataError(f"{path} must be a YAML mapping (key: value lines), got a {type(doc).__name__}")
    return doc


def yaml_numbers(doc: dict, key: str, count: int, path: str) -> np.ndarray:
    """``doc[key]`` as ``count`` finite floats, or DataError naming the file and key."""
    try:
        values = np.asarray(doc[key], dtype=np.float64).ravel()
    except (TypeError, ValueError):
        values = np.zeros(0)
    if values.size < count or not np.all(np.isfinite(values[:count])):
        raise DataError(f"{path}: {key!r} must hold {count} numbers, got {doc[key]!r}")
    return values


def yaml_T_BS(doc: dict, path: str) -> np.ndarray:
    """``B_T_S`` (sensor -> body, 4x4) from a EuRoC ``sensor.yaml``'s ``T_BS`` (identity when absent)."""
    if "T_BS" not in doc:
        return np.eye(4)
    data = doc["T_BS"].get("data") if isinstance(doc["T_BS"], dict) else doc["T_BS"]
    T = yaml_numbers({"T_BS": data}, "T_BS", 16, path)
    if T.size != 16:
        raise DataError(f"{path}: T_BS must have 16 numbers, got {T.size}")
    T = T.reshape(4, 4)
    if abs(np.linalg.det(T[:3, :3]) - 1.0) > 1e-3 or not np.allclose(T[3], [0, 0, 0, 1]):
        raise DataError(f"{path}: T_BS is not a rigid transform (its rotation part must have determinant 1, "
                        f"its last row 0 0 0 1), got {T.ravel().tolist()}")
    return T
