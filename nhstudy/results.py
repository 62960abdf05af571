"""The files of a run in its output directory: results.csv (the journal), manifest.json and the lock.

results.csv doubles as the journal: every completed case is a row, appended as its chunk
finishes, so a killed run loses at most the cases in flight. Each row ends with the CRC-32 of
the rest of its line, so a row cut by a kill, garbled, repeated or from another study is
recognised and dropped (its case runs again) instead of being counted as done. When the run
completes, the rows are put in case order by streaming the file, so the file does not depend on
how many workers there were or whether the run was interrupted.
"""

from __future__ import annotations

import csv
import io
import json
import os
import socket
import zlib
from array import array
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import pandas as pd

from nhstudy.case import MAX_JOINTS
from nhstudy.errors import UsageError
from nhstudy.study import CASE_COLUMNS

CHECK_COLUMN = "row_crc32"
# b1 = v1 is a speed; v2's terms b_i are 1/s^(i-1) (n of them for n joints)
COEFFICIENT_COLUMNS = ["b1_rad_s", "b2_per_s", *[f"b{i}_per_s{i - 1}" for i in range(3, MAX_JOINTS + 1)]]
DATA_COLUMNS = [
    "case_index",
    "case_id",
    *CASE_COLUMNS,
    "status",
    "converged",
    "feasible",
    "iterations",
    "residual",
    *COEFFICIENT_COLUMNS,
    "s_rad",
    "root_count",
    "domain_margin",
    "min_sin",
    "plan_end_error_rad",
    "segments",
    "homing",
    "wheel_travel_rad",
    "max_abs_u1_rad_s",
    "max_abs_u2_rad_s",
    "horizon_min_s",
    # One schema for every study: columns for MAX_JOINTS joints, those past a case's n empty.
    *[f"final{j}_deg" for j in range(1, MAX_JOINTS + 1)],
    *[f"error{j}_deg" for j in range(1, MAX_JOINTS + 1)],
    "max_abs_error_deg",
    "T_used_s",
    # with [motors]: the loops' analysis, tracking, and the co-simulated final errors
    *[
        f"m{m}_{name}"
        for m in (1, 2)
        for name in (
            "kp_V_s_per_rad",
            "ki_V_per_rad",
            "gain_margin",
            "phase_margin_deg",
            "gain_crossover_rad_s",
            "closed_bandwidth_rad_s",
        )
    ],
    "tracking_rms_u1_rad_s",
    "tracking_rms_u2_rad_s",
    "tracking_max_u1_rad_s",
    "tracking_max_u2_rad_s",
    "error_at_T_deg",
    "rest_error_deg",
    "chained_error",
    "extra_time_s",
    "max_voltage_V",
    "saturated_s",
    "replans",
    "corrections",
    "tracking_lost",
    "trajectory",
    "elapsed_s",
    "message",
]
RESULT_COLUMNS = [*DATA_COLUMNS, CHECK_COLUMN]
TIMING_COLUMNS = ["elapsed_s"]
TEXT_COLUMNS = ["case_id", "method", "status", "trajectory", "message"]
RESULTS = "results.csv"
MANIFEST = "manifest.json"
LOCK = ".nhstudy.lock"
HEADER = ",".join(RESULT_COLUMNS) + "\n"
_ID_FIELD = DATA_COLUMNS.index("case_id")
_INDEX_FIELD = DATA_COLUMNS.index("case_index")
_STATUS_FIELD = DATA_COLUMNS.index("status")
_MESSAGE_FIELD = DATA_COLUMNS.index("message")
_EMPTY_ROW = dict.fromkeys(DATA_COLUMNS, "")


# -- rows ---------------------------------------------------------------------------------------------


class _Lines:
    """A file-like target for csv.writer that keeps each written row as one string."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def write(self, text: str) -> None:
        self.lines.append(text)


def empty_row() -> dict[str, Any]:
    """A row with every column, empty, in the journal's order: filled in place, it formats fast."""
    return dict(_EMPTY_ROW)


def format_rows(rows: Iterable[dict[str, Any]]) -> str:
    """Journal lines for these rows (RESULT_COLUMNS; missing values empty), each with its checksum."""
    target = _Lines()
    writer = csv.writer(target, lineterminator="")
    for row in rows:
        # (a row made by empty_row has the columns in order already: no lookup per column)
        values = list(row.values()) if list(row) == DATA_COLUMNS else [row.get(column, "") for column in DATA_COLUMNS]
        message = values[_MESSAGE_FIELD]
        if isinstance(message, str) and ("\n" in message or "\r" in message):
            # One row, one line: a message never breaks the journal's line structure.
            values[_MESSAGE_FIELD] = message.replace("\r", " ").replace("\n", " ")
        writer.writerow(values)
    return "".join(f"{body},{zlib.crc32(body.encode()):08x}\n" for body in target.lines)


def _parse(line: bytes) -> list[str] | None:
    """The fields of a journal line, or None if it is damaged (checksum, encoding, field count)."""
    if not line.endswith(b"\n"):
        return None  # cut short: the run was killed while writing it
    body, _, check = line[:-1].rpartition(b",")
    if len(check) != 8 or f"{zlib.crc32(body):08x}".encode() != check:
        return None
    try:
        # strict: a quote left open is damage (pandas would read on into the next rows)
        fields = next(csv.reader([body.decode("utf-8")], strict=True))
    except (UnicodeDecodeError, csv.Error, StopIteration):
        return None
    return fields if len(fields) == len(DATA_COLUMNS) else None


@dataclass
class JournalScan:
    """What a journal holds: the ids of its good rows, and how many rows were dropped, by cause."""

    ids: set[str]
    indices: set[int] = field(default_factory=set)
    damaged: int = 0
    duplicate: int = 0
    foreign: int = 0

    @property
    def dropped(self) -> int:
        return self.damaged + self.duplicate + self.foreign

    def line(self, path: Path) -> str:
        return (
            f"{path}: dropped {self.dropped} journal rows ({self.damaged} damaged, {self.duplicate} "
            f"duplicate, {self.foreign} not of this study); their cases run again"
        )


def _lines(path: Path) -> Iterator[bytes]:
    with open(path, "rb") as handle:
        yield from handle


def _check_header(path: Path, first: bytes) -> None:
    if first != HEADER.encode():
        raise UsageError(
            f"{path}: the header is not that of this nhstudy version's results (expected "
            f"{len(RESULT_COLUMNS)} columns ending in {CHECK_COLUMN}); choose another -o or --overwrite"
        )


def scan_journal(
    path: Path,
    known: Callable[[int, str], bool] | None = None,
    repair: bool = False,
    keep: Callable[[bytes], None] | None = None,
) -> JournalScan:
    """Check every row of a journal. known: whether a (case index, case id) belongs to the study
    (else the row is foreign). repair: rewrite the file without the dropped rows (atomically,
    streaming). keep: hears every good line."""
    scan = JournalScan(ids=set())
    if not path.is_file() or path.stat().st_size == 0:
        return scan
    lines = _lines(path)
    _check_header(path, next(lines, b""))
    temporary = path.with_suffix(".csv.repair")
    out = open(temporary, "wb") if repair else None  # noqa: SIM115 (closed below, in finally)
    try:
        if out:
            out.write(HEADER.encode())
        for line in lines:
            fields = _parse(line)
            if fields is None:
                scan.damaged += 1
            elif fields[_ID_FIELD] in scan.ids:
                scan.duplicate += 1
            elif known is not None and not (
                fields[_INDEX_FIELD].isdigit() and known(int(fields[_INDEX_FIELD]), fields[_ID_FIELD])
            ):
                scan.foreign += 1
            else:
                scan.ids.add(fields[_ID_FIELD])
                if fields[_INDEX_FIELD].isdigit():
                    scan.indices.add(int(fields[_INDEX_FIELD]))
                if out:
                    out.write(line)
                if keep:
                    keep(line)
    finally:
        if out:
            out.close()
    if repair:
        if scan.dropped:
            os.replace(temporary, path)
        else:
            temporary.unlink()
    return scan


def start_journal(path: Path) -> None:
    """An empty journal with its header, unless one exists."""
    if not path.is_file() or path.stat().st_size == 0:
        path.write_text(HEADER)


def sort_journal(path: Path) -> dict[str, int]:
    """Put the rows in case order, streaming (an offset per row in memory, not the rows); returns
    the number of rows of each status."""
    # 24 bytes a row in typed arrays (a list of tuples would take about 100).
    indices, offsets, lengths = array("q"), array("q"), array("q")
    counts: dict[str, int] = {}
    with open(path, "rb") as handle:
        handle.readline()
        offset = handle.tell()
        for line in handle:
            fields = _leading_fields(line)
            if fields is not None:
                indices.append(int(fields[_INDEX_FIELD]))
                offsets.append(offset)
                lengths.append(len(line))
                counts[fields[_STATUS_FIELD]] = counts.get(fields[_STATUS_FIELD], 0) + 1
            offset += len(line)
    order = np.argsort(np.frombuffer(indices, dtype=np.int64), kind="stable") if indices else np.array([], int)

    def stretches() -> Iterator[tuple[int, int]]:
        """Rows that follow each other in the file and in case order (a chunk's), as one stretch."""
        start = end = -1
        for row in order.data:  # (a memoryview: no list of the rows' numbers, 36 bytes a row)
            if offsets[row] != end:
                yield start, end
                start = offsets[row]
            end = offsets[row] + lengths[row]
        yield start, end

    _rewrite(path, stretches())
    return counts


def order_blocks(path: Path, blocks: list[tuple[int, int, int]]) -> None:
    """Put a journal's rows in case order when they are blocks of consecutive cases, each in order
    (a run's chunks): (first case, byte offset, byte length) each, copied in the order of their
    first case, atomically. The same file sort_journal writes, without reading a row."""
    _rewrite(path, ((offset, offset + length) for _, offset, length in sorted(blocks)))


def _rewrite(path: Path, stretches: Iterable[tuple[int, int]]) -> None:
    """The journal anew, atomically: its header, then these byte stretches (start, end) of it."""
    temporary = path.with_suffix(".csv.tmp")
    with open(path, "rb") as source, open(temporary, "wb") as out:
        out.write(HEADER.encode())
        for start, end in stretches:
            _copy(source, out, start, end)
    os.replace(temporary, path)


def _copy(source: BinaryIO, out: BinaryIO, start: int, end: int, block: int = 1 << 20) -> None:
    """Bytes start..end of source to out, a block at a time: a journal written in order is one
    such stretch, and must not be read into memory whole."""
    source.seek(max(start, 0))
    while start < end:
        piece = source.read(min(block, end - start))
        if not piece:
            break
        out.write(piece)
        start += len(piece)


def _leading_fields(line: bytes) -> list[str] | None:
    """A good journal line's fields up to its status (more, for a line with quotes), or None if the
    line is damaged: _parse's verdict, without the csv module for a row with no quoted field."""
    if b'"' in line or not line.endswith(b"\n"):
        return _parse(line)
    body, _, check = line[:-1].rpartition(b",")
    if len(check) != 8 or b"%08x" % zlib.crc32(body) != check or line.count(b",") != len(DATA_COLUMNS):
        return None
    try:
        return body.decode("utf-8").split(",", _STATUS_FIELD + 1)
    except UnicodeDecodeError:
        return None


def load_results(
    outdir: Path | str,
    on_dropped: Callable[[str], None] | None = None,
    columns: list[str] | None = None,
    checked: bool = False,
) -> pd.DataFrame:
    """results.csv of a run: text columns as strings ("" when empty), empty numbers as NaN. Damaged
    and duplicate rows are left out (on_dropped hears one line saying how many). columns: only
    these (and the text columns). checked: every row was verified just now (sort_journal writes
    only good rows), so the checksums are not read again."""
    path = Path(outdir) / RESULTS
    if not path.is_file():
        raise UsageError(f"{outdir}: no {RESULTS} here (expected the output directory of 'nhstudy run')")
    wanted = None if columns is None else [*columns, *(c for c in TEXT_COLUMNS if c not in columns)]
    data = path.read_bytes()
    frame = _read_frame(io.BytesIO(data), wanted) if checked or _intact(data) else None
    if frame is None or frame["case_id"].duplicated().any():
        # Damage or duplicates (rare, and small): the row-by-row scan says which rows go.
        kept: list[bytes] = [HEADER.encode()]
        scan = scan_journal(path, keep=kept.append)
        frame = _read_frame(io.BytesIO(b"".join(kept)), wanted)
        if scan.dropped and on_dropped:
            on_dropped(f"{path}: left out {scan.dropped} damaged or duplicate rows")
    for column in TEXT_COLUMNS:
        frame[column] = frame[column].fillna("")
    return frame.drop(columns=[CHECK_COLUMN], errors="ignore")


def _read_frame(source: io.BytesIO, wanted: list[str] | None) -> pd.DataFrame:
    return pd.read_csv(
        source, keep_default_na=False, na_values=[""], usecols=wanted, dtype={c: str for c in TEXT_COLUMNS}
    )


def _intact(data: bytes) -> bool:
    """Whether a journal's bytes are this version's header and rows that all end in a newline,
    match their checksums, decode as UTF-8 and have every field: the common case, checked
    without parsing a row (a tenth of the time of scan_journal, which reads each row's fields
    with the csv module; only rows with quoted fields, failed cases' messages, go through it
    here too)."""
    if not data.startswith(HEADER.encode()) or not data.endswith(b"\n"):
        return False
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    commas = len(DATA_COLUMNS)  # the fields' separators and the checksum's
    rows = io.BytesIO(data)
    rows.readline()  # the header
    for line in rows:  # one line at a time: no second copy of the file in memory
        if b'"' in line:  # quoted fields (a failed case's message): the row scan's own check
            if _parse(line) is None:
                return False
            continue
        body, _, check = line[:-1].rpartition(b",")
        if len(check) != 8 or b"%08x" % zlib.crc32(body) != check or line.count(b",") != commas:
            return False
    return True


# -- the manifest ---------------------------------------------------------------------------------------

MANIFEST_KEYS = {"study": str, "path": str, "digest": str, "cases": int, "complete": bool}


def read_manifest(path: Path) -> dict[str, Any]:
    """manifest.json, checked: a damaged one is refused in one line."""
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise UsageError(f"{path} is not a readable nhstudy manifest ({error}); choose another -o") from None
    if not isinstance(manifest, dict):
        raise UsageError(f"{path} is not an nhstudy manifest (expected a JSON object); choose another -o")
    for key, kind in MANIFEST_KEYS.items():
        if not isinstance(manifest.get(key), kind) or (kind is int and isinstance(manifest[key], bool)):
            raise UsageError(
                f"{path}: '{key}' is missing or not a {kind.__name__}: not an nhstudy manifest; choose another -o"
            )
    return manifest


def write_atomic(path: Path, text: str) -> None:
    temporary = path.with_suffix(path.suffix + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def write_manifest(path: Path, manifest: dict[str, Any]) -> None:
    write_atomic(path, json.dumps(manifest, indent=2) + "\n")


# -- the lock ---------------------------------------------------------------------------------------------


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


class RunLock:
    """OUTDIR/.nhstudy.lock while a run writes OUTDIR: the owner's pid and host. A second run is
    refused in one line; a lock whose process is gone (a crash, kill -9) is stale and taken over."""

    def __init__(self, outdir: Path) -> None:
        self.path = outdir / LOCK
        self.held = False

    def acquire(self) -> None:
        me = f"{os.getpid()} {socket.gethostname()}\n"
        for _ in range(3):
            try:
                descriptor = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                pass
            except OSError as error:
                raise UsageError(f"-o {self.path.parent}: cannot write there ({error.strerror})") from None
            else:
                with os.fdopen(descriptor, "w") as handle:
                    handle.write(me)
                self.held = True
                return
            # The lock exists: whose is it?
            owner = self._owner()
            if owner is not None:
                raise UsageError(
                    f"{self.path.parent} is being written by another nhstudy run (pid {owner}); "
                    "wait for it to finish, or choose another -o"
                )
            self.path.unlink(missing_ok=True)  # stale: its process is gone
        raise UsageError(f"{self.path}: cannot take the lock (it keeps reappearing); choose another -o")

    def _owner(self) -> int | None:
        """The pid of a live owner on this host, else None (stale or unreadable)."""
        try:
            pid_text, _, host = self.path.read_text().partition(" ")
            pid = int(pid_text)
        except (OSError, ValueError):
            return None
        if host.strip() != socket.gethostname():
            return pid  # another machine's run (a shared disk): cannot tell, so respect it
        return pid if pid != os.getpid() and _alive(pid) else None

    def release(self) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *_: object) -> None:
        self.release()
