"""``magloc session check FILE``: verify a session file end to end and say what is damaged.

HDF5 (read in the crash guard of :mod:`sessions.safe_open`): every object's attributes, every dataset's
data (a Fletcher-32 checksum is verified as a chunk is read), the text attributes against
``strings_crc32``, and then the file as magloc reads it.  MCAP: every record, every chunk's CRC, the data
section's and the summary's CRC, every message on ``/imu`` and ``/log``, and then the file as a walk.
"""

from __future__ import annotations

import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import SessionError
from .magic import sniff
from .safe_open import regular_file, run_guarded


@dataclass
class CheckReport:
    """What :func:`check_session` verified and found."""

    path: str
    kind: str = ""
    format: str = ""
    verified: list[str] = field(default_factory=list)
    """What was checked and found intact (one short phrase each)."""
    unprotected: list[str] = field(default_factory=list)
    """Parts written without a checksum: damage there could not be seen."""
    problems: list[str] = field(default_factory=list)
    """What is damaged or invalid (one phrase each)."""

    @property
    def ok(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        head = f"{self.path}: {self.kind or 'session'} ({self.format})"
        out = [head]
        out += [f"  ok          {v}" for v in self.verified]
        out += [f"  unchecked   {u}" for u in self.unprotected]
        out += [f"  DAMAGED     {p}" for p in self.problems]
        return out


def check_session(path: str | os.PathLike[str]) -> CheckReport:
    """Verify ``path``; never raises for damage (it is in :attr:`CheckReport.problems`), only for a path
    that is not a regular file or not a session file at all."""
    p = regular_file(path)
    what = sniff(p)
    if what == "hdf5":
        report = run_guarded(p, _check_hdf5, p)
    elif what in ("mcap", "mcap-cut"):
        report = _check_mcap(p)
    else:
        raise SessionError(p, "neither an HDF5 nor an MCAP session file")
    return report


# ------------------------------------------------------------------------------------------------ HDF5


def _check_hdf5(p: Path) -> CheckReport:
    import h5py

    from . import hdf5

    report = CheckReport(str(p), format="HDF5")
    try:
        f = h5py.File(p, "r")
    except Exception as exc:  # noqa: BLE001 - damaged superblock or root object header
        report.problems.append(f"it does not open: {hdf5._first_line(exc)}")
        return report
    with f:
        superblock = f.id.get_create_plist().get_version()[0]
        report.format = f"HDF5, superblock version {superblock}"
        if superblock >= 2:
            report.verified.append("superblock and object headers (checksummed metadata)")
        else:
            report.unprotected.append("metadata (superblock version 0/1: the file predates checksums)")
        datasets: list[str] = []
        plain: list[str] = []

        def visit(name: str, obj: object) -> None:
            try:
                for key in obj.attrs:  # type: ignore[attr-defined]
                    obj.attrs[key]  # type: ignore[attr-defined]
            except Exception as exc:  # noqa: BLE001
                report.problems.append(f"attributes of '/{name}' are unreadable: {hdf5._first_line(exc)}")
            if isinstance(obj, h5py.Dataset):
                try:
                    obj[()]
                    datasets.append(name)
                    if not obj.fletcher32 and obj.size:
                        plain.append(name)
                except Exception as exc:  # noqa: BLE001 - a Fletcher-32 mismatch is an OSError
                    report.problems.append(f"dataset '/{name}' is unreadable: {hdf5._first_line(exc)}")

        try:
            visit("", f)
            f.visititems(visit)
        except Exception as exc:  # noqa: BLE001 - a damaged group or link table
            report.problems.append(f"its group structure is unreadable: {hdf5._first_line(exc)}")
        protected = len(datasets) - len(plain)
        if datasets:
            report.verified.append(f"{len(datasets)} datasets read ({protected} with Fletcher-32 checksums)")
        if plain:
            shown = ", ".join(plain[:4]) + (", ..." if len(plain) > 4 else "")
            report.unprotected.append(f"data of {len(plain)} dataset(s) without a checksum ({shown})")
        try:
            intact = hdf5.strings_intact(f)
        except Exception as exc:  # noqa: BLE001
            intact = False
            report.problems.append(f"its text attributes are unreadable: {hdf5._first_line(exc)}")
        if intact is None:
            report.unprotected.append(f"text attributes (no {hdf5.STRINGS_CRC})")
        elif intact:
            report.verified.append(f"text attributes ({hdf5.STRINGS_CRC})")
        elif not report.problems:
            report.problems.append(hdf5.STRINGS_MISMATCH)
        kind = hdf5._attr_str(f.attrs.get("magloc_format", "")) if "magloc_format" in f.attrs else ""
    report.kind = kind
    if kind in ("survey", "walk") and not report.problems:
        loader = hdf5._load_floor if kind == "survey" else hdf5._load_walk  # a floor or one corridor
        try:
            hdf5._catching(loader, p)
            report.verified.append(f"reads as a magloc {kind}")
        except SessionError as exc:
            report.problems.append(exc.problem)
    elif kind not in ("survey", "walk"):
        report.problems.append("not a magloc session (no valid 'magloc_format' attribute)")
    return report


# ------------------------------------------------------------------------------------------------ MCAP


def _check_mcap(p: Path) -> CheckReport:
    from . import mcap_walk as mw

    report = CheckReport(str(p), kind="walk", format="MCAP")
    try:
        scan = mw._scan(p)
    except SessionError as exc:
        report.problems.append(exc.problem)
        return report
    intact = scan.chunks - len(scan.damaged_chunks)
    checked = intact - scan.unchecked_chunks
    report.verified.append(f"{checked} of {scan.chunks} chunks match their CRC")
    if scan.unchecked_chunks:
        report.unprotected.append(f"{scan.unchecked_chunks} chunk(s) written without a CRC")
    report.problems += [f"{d}: skipped" for d in scan.damaged_chunks]
    if scan.data_crc == "ok":
        report.verified.append("data section CRC (header, metadata, schemas, channels)")
    elif scan.data_crc == "mismatch" and not scan.damaged_chunks:  # a damaged chunk changes it too
        report.problems.append(
            "the data section does not match its CRC (a record outside the chunks is damaged)"
        )
    elif scan.data_crc == "none":
        report.unprotected.append("data section (written without a data-section CRC)")
    if scan.finished:
        report.problems += _summary_problems(p, scan)
        if not any("summary" in x for x in report.problems):
            report.verified.append("footer and summary")
    else:
        report.problems.append(f"it {scan.problem}: unfinished or cut (magloc recover rewrites it)")
    topics = {cid: ch.topic for cid, ch in scan.channels.items()}
    invalid: dict[str, int] = {}
    for m in scan.messages:
        topic = topics.get(m.channel_id, "?")
        if not mw._valid_message(topic, m.data):
            invalid[topic] = invalid.get(topic, 0) + 1
    for topic, n in sorted(invalid.items()):
        report.problems.append(f"{n} invalid message(s) on {topic}")
    report.verified.append(f"{len(scan.messages) - sum(invalid.values())} valid messages")
    if not scan.metadata:
        report.problems.append(f"no '{mw.METADATA_NAME}' metadata record")
    if not report.problems:
        try:
            mw.read_walk_mcap(p)
            report.verified.append("reads as a magloc walk")
        except SessionError as exc:
            report.problems.append(exc.problem)
    return report


def _summary_problems(p: Path, scan: object) -> list[str]:
    footer = scan.footer  # type: ignore[attr-defined]
    offset = scan.footer_offset  # type: ignore[attr-defined]
    if footer is None or footer.summary_start == 0 or footer.summary_crc == 0:
        return []
    end = offset + 1 + 8 + 8 + 8  # opcode, length, summary_start, summary_offset_start
    if not 0 < footer.summary_start <= offset:
        return ["the footer points outside the file (summary_start damaged)"]
    with open(p, "rb") as fh:
        fh.seek(footer.summary_start)
        data = fh.read(end - footer.summary_start)
    if zlib.crc32(data) != footer.summary_crc:
        return ["the summary (indexes, statistics) does not match its CRC"]
    return []


def check_file(path: str | os.PathLike[str]) -> CheckReport:
    """:func:`check_session`, raising :class:`SessionError` with the problems in one line if any."""
    report = check_session(path)
    if not report.ok:
        raise SessionError(path, "damaged: " + "; ".join(report.problems))
    return report
