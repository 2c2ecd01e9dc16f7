"""Subcommands ``emulate``, ``survey``, ``walk``, ``recover`` and ``convert`` (docs/recorder.md)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from sessions.cli_values import OptionError, add_output, vector

from .errors import RecorderError


def register(sub: argparse._SubParsersAction) -> None:
    _register_emulate(sub)
    _register_survey(sub)
    _register_walk(sub)
    r = sub.add_parser("recover", help="rewrite an unfinished (killed) MCAP walk as a finished file")
    r.add_argument("file", help="the MCAP walk")
    add_output(r, "output file (default: rewrite FILE in place)", required=False)
    r.set_defaults(func=_recover)
    c = sub.add_parser("convert", help="convert an MCAP walk to an HDF5 walk")
    c.add_argument("file", help="the MCAP walk (finished or not)")
    add_output(c, "the HDF5 walk to write")
    c.set_defaults(func=_convert)


def _port_options(p: argparse.ArgumentParser, rate_default: int) -> None:
    p.add_argument("--port", required=True, help="serial port (/dev/ttyUSB0, a pty) or pyserial URL")
    p.add_argument("--baud", type=int, default=115_200, help="baud rate to record at (default 115200)")
    p.add_argument(
        "--device-baud",
        type=int,
        default=None,
        help="the device's current baud rate, if not --baud (it is switched to --baud)",
    )
    p.add_argument("--rate", type=int, default=rate_default, help=f"output rate, Hz (default {rate_default})")
    p.add_argument("--timeout", type=float, default=0.5, help="seconds allowed per reply (default 0.5)")
    p.add_argument(
        "--mag-max-hz",
        type=int,
        default=100,
        help="magnetometer rate to ask at most (an MTi caps it at 100; the emulator can go higher)",
    )


# ------------------------------------------------------------------------------------------------ emulate


def _register_emulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("emulate", help="run a virtual MTi on a pseudo-terminal (prints its path first)")
    g = p.add_argument_group("device")
    g.add_argument("--baud", type=int, default=115_200, help="baud rate at start (default 115200)")
    g.add_argument("--legacy", action="store_true", help="an old MTi speaking only legacy MTData (0x32)")
    g.add_argument("--mag-max-hz", type=int, default=100, help="highest magnetometer rate (real MTi: 100)")
    g.add_argument("--clock-start", type=int, default=0, help="SampleTimeFine at start, ticks of 0.1 ms")
    g.add_argument("--reset-delay", type=float, default=0.05, help="seconds from Reset ack to WakeUp")
    g.add_argument("--link", help="also make a symlink to the pty at this path")
    w = p.add_argument_group("world")
    w.add_argument("--corridor-seed", type=int, help="seed of the simulated corridor field (default 1)")
    w.add_argument("--cells", type=int, help="number of cells (default 60)")
    w.add_argument("--cell-length", type=float, help="cell length G, m (default 1.495)")
    w.add_argument("--earth-magnitude", type=float, help="earth field, a.u. (default 0.65)")
    w.add_argument(
        "--floor",
        metavar="FLOOR.h5",
        help="a simulated floor survey (magloc simulate survey --floor): its field is the world, the bar "
        "stands on its corridors (instead of --cells, --cell-length, --corridor-seed, --earth-magnitude)",
    )
    w.add_argument(
        "--start-corridor", help="--floor: the corridor the bar stands on at start (default: the first)"
    )
    w.add_argument("--start-cell", type=int, default=1, help="where the bar stands at start")
    w.add_argument("--carry-s", type=float, default=1.0, help="seconds to carry the bar to another cell")
    w.add_argument("--noise", type=float, default=0.004, help="magnetometer noise of the bar, a.u.")
    w.add_argument(
        "--control",
        help="file or FIFO: writing 'cell 12' or 'x 17.3' moves the bar (on a floor also 'cell B 12')",
    )
    w.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and junk bytes")
    k = p.add_argument_group("walker")
    k.add_argument(
        "--walk", action="store_true", help="stream a simulated walk from the first GoToMeasurement"
    )
    k.add_argument(
        "--route",
        default="",
        help="legs in cells, e.g. 1-60,60-1 (default 1-CELLS); on a --floor the floor route syntax "
        "(docs/simulator.md)",
    )
    k.add_argument("--person-seed", type=int, default=1, help="seed of the random person")
    k.add_argument("--alpha", type=float, default=None, help="step-length parameter α, m per m/s^2")
    k.add_argument("--hard-iron", type=vector, metavar="X,Y,Z", help="hard-iron offset, a.u. (body frame)")
    k.add_argument(
        "--after-walk",
        choices=("stand", "stop"),
        default="stand",
        help="after the route: keep streaming standing still, or stop streaming",
    )
    f = p.add_argument_group("faults")
    f.add_argument("--junk-every", type=int, default=0, help="junk bytes after every N-th data message")
    f.add_argument("--bad-checksum-every", type=int, default=0, help="corrupt every N-th checksum")
    f.add_argument("--drop-every", type=int, default=0, help="skip every N-th data message")
    f.add_argument("--stall-at", type=float, default=-1.0, help="stall S s after the first GoToMeasurement")
    f.add_argument("--stall-for", type=float, default=0.0, help="stall duration, s (then a catch-up burst)")
    f.add_argument(
        "--vanish-after",
        type=float,
        default=-1.0,
        help="close the pty and exit S s after the first GoToMeasurement",
    )
    f.add_argument("--ignore-goto-config", action="store_true", help="ignore GoToConfig until a Reset")
    f.add_argument("--silent", action="store_true", help="never answer nor stream (a dead device)")
    p.set_defaults(func=_emulate)


def emulator_settings(args: argparse.Namespace):  # noqa: ANN201 - EmulatorSettings (lazy import)
    """EmulatorSettings from the parsed ``emulate`` options."""
    from .emulator import EmulatorSettings, Faults

    faults = Faults(
        junk_every=args.junk_every,
        bad_checksum_every=args.bad_checksum_every,
        drop_every=args.drop_every,
        stall_at_s=args.stall_at,
        stall_for_s=args.stall_for,
        vanish_after_s=args.vanish_after,
        ignore_goto_config=args.ignore_goto_config,
        silent=args.silent,
    )
    corridor = {
        "--cells": (args.cells, 60),
        "--cell-length": (args.cell_length, 1.495),
        "--corridor-seed": (args.corridor_seed, 1),
        "--earth-magnitude": (args.earth_magnitude, 0.65),
    }
    if args.floor is not None:
        given = [option for option, (value, _) in corridor.items() if value is not None]
        if given:
            raise OptionError(
                f"{given[0]} is for the single corridor; with --floor the floor survey sets the world"
            )
        if args.walk and not args.route:
            raise OptionError("--route: a walk on a --floor needs a floor route (docs/simulator.md)")
    elif args.start_corridor is not None:
        raise OptionError("--start-corridor is an option of --floor")
    world = {option: default if value is None else value for option, (value, default) in corridor.items()}
    return EmulatorSettings(
        baud=args.baud,
        legacy=args.legacy,
        mag_max_hz=args.mag_max_hz,
        cells=int(world["--cells"]),
        cell_length_m=world["--cell-length"],
        corridor_seed=int(world["--corridor-seed"]),
        earth_magnitude=world["--earth-magnitude"],
        floor_path=args.floor or "",
        start_corridor=args.start_corridor or "",
        start_cell=args.start_cell,
        carry_s=args.carry_s,
        noise_au=args.noise,
        walk=args.walk,
        route=args.route,
        person_seed=args.person_seed,
        alpha=args.alpha,
        hard_iron=args.hard_iron,
        after_walk=args.after_walk,
        clock_start_ticks=args.clock_start,
        seed=args.seed,
        reset_delay_s=args.reset_delay,
        faults=faults,
    )


def _emulate(args: argparse.Namespace) -> int:
    import os
    import signal

    from sessions.outputs import warn_cell_length

    from .emulator import MtiEmulator

    settings = emulator_settings(args)
    if not settings.floor_path:
        warn_cell_length(settings.cell_length_m)
    emulator = MtiEmulator(settings, control=args.control)

    def stop(signum: int, frame: object) -> None:
        emulator.request_stop()

    # The handlers go in before the pty path is printed: whoever reads that line may signal at once.
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    walk_s = emulator.prepare_walk() if args.walk else 0.0  # simulate now: a bad route fails now
    path = emulator.open()
    if args.link:
        if os.path.lexists(args.link):
            os.remove(args.link)
        os.symlink(path, args.link)
    print(path, flush=True)
    floor = emulator.floor
    if floor is not None:
        cells = ", ".join(f"{c.name} {c.n_cells}" for c in floor.corridors)
        print(
            f"emulate: floor {floor.name!r} from {args.floor}: {len(floor.corridors)} corridors (cells: "
            f"{cells}) of {floor.cell_length_m:g} m; the bar stands at corridor {emulator.bar_corridor} "
            f"cell {args.start_cell}",
            file=sys.stderr,
            flush=True,
        )
    if args.walk:
        route = settings.route or f"1-{settings.cells}"
        print(
            f"emulate: the walker walks {walk_s:.1f} s (route {route}) from the first GoToMeasurement, then "
            + ("stands still" if args.after_walk == "stand" else "stops streaming"),
            file=sys.stderr,
            flush=True,
        )
    try:
        emulator.run()
    finally:
        emulator.close()
        if args.link and os.path.islink(args.link):
            os.remove(args.link)
    s = emulator.stats
    print(
        f"emulate: {s.data_messages} data messages ({s.dropped} dropped, {s.bad_checksums} bad checksums, "
        f"{s.junk_bytes} junk bytes), {s.requests} requests, {s.resets} resets"
        + (", vanished" if emulator.vanished else ""),
        file=sys.stderr,
    )
    return 0


# ------------------------------------------------------------------------------------------------- survey


def _register_survey(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("survey", help="survey a corridor (or a floor) cell by cell with an MTi on a bar")
    _port_options(p, 100)
    p.add_argument("--cells", type=int, help="number of cells N (one corridor; required without --floor)")
    p.add_argument("--cell-length", type=float, required=True, help="cell length G, m")
    p.add_argument("--samples", type=int, default=1000, help="magnetometer samples per cell (default 1000)")
    add_output(p, "survey file (HDF5); an existing one is resumed", overwrite=False)
    p.add_argument("--corridor", default="", help="corridor name")
    p.add_argument(
        "--floor",
        metavar="CORRIDORS.geojson",
        help="survey a floor corridor by corridor: one named LineString per corridor (floor metres); "
        "cells along each line from its first vertex, ceil(length / G) of them",
    )
    p.add_argument(
        "--junction-tolerance",
        type=float,
        metavar="M",
        help="--floor: lines meeting within M metres are joined (default 1)",
    )
    p.add_argument("--name", help="--floor: the floor's name (default: the GeoJSON file's stem)")
    p.add_argument(
        "--accept-warnings",
        action="store_true",
        help="store cells with warnings (scripted mode rejects them by default)",
    )
    p.add_argument(
        "--allow-gaps",
        action="store_true",
        help="exit 0 even if cells are still missing when the run ends (default: exit 2 and say which)",
    )
    p.set_defaults(func=_survey)


def _connect(args: argparse.Namespace) -> tuple[Any, Any]:
    """Open the port and bring the MTi to measurement with the options shared by survey and walk."""
    from .driver import connect

    return connect(
        args.port,
        baud=args.baud,
        rate_hz=args.rate,
        timeout_s=args.timeout,
        device_baud=args.device_baud,
        mag_max_hz=args.mag_max_hz,
    )


def _survey(args: argparse.Namespace) -> int:
    from sessions import SurveyWriter
    from sessions.outputs import check_output, warn_cell_length

    from .survey import SurveyIncomplete, ranges, run_survey

    if args.floor is not None:
        return _survey_floor(args)
    for option, value in (("--junction-tolerance", args.junction_tolerance), ("--name", args.name)):
        if value is not None:
            raise OptionError(f"{option} is an option of --floor (without it, --corridor names the survey)")
    if args.cells is None:
        raise OptionError("--cells: required to survey one corridor (or give --floor CORRIDORS.geojson)")
    if args.cells < 1 or not args.cell_length > 0 or args.samples < 2:
        raise OptionError(
            f"need --cells >= 1, --cell-length > 0 and --samples >= 2, got {args.cells}, "
            f"{args.cell_length}, {args.samples}"
        )
    warn_cell_length(args.cell_length)
    check_output(args.out, (), overwrite=True)  # an existing survey is resumed, not replaced
    driver, info = _connect(args)
    missing: list[int] = []
    try:
        metadata = _survey_metadata(args, info, "nav (bar aligned with the corridor)")
        try:
            writer = SurveyWriter(
                args.out,
                n_cells=args.cells,
                cell_length_m=args.cell_length,
                unit="a.u.",
                corridor=args.corridor,
                device=info.describe(),
                metadata=metadata,
            )
        except ValueError as exc:
            raise OptionError(str(exc)) from None
        with writer:
            done = args.cells - len(writer.missing)
            print(
                f"survey: {info.describe()} on {args.port}; {args.out}: {done}/{args.cells} cells done",
                file=sys.stderr,
            )
            run_survey(
                driver,
                writer,
                n_samples=args.samples,
                input=sys.stdin,
                output=sys.stdout,
                err=sys.stderr,
                interactive=sys.stdin.isatty(),
                accept_warnings=args.accept_warnings,
                cell_length_m=args.cell_length,
                mag_rate_hz=min(driver.rate_hz, args.mag_max_hz),
            )
            missing = writer.missing
    finally:
        driver.close()
    if missing and not args.allow_gaps:
        raise SurveyIncomplete(
            f"{len(missing)} of {args.cells} cells missing ({ranges(missing)}); "
            f"the {args.cells - len(missing)} recorded are kept in {args.out}: "
            "run again with the same --out to measure the rest "
            "(or --allow-gaps to accept the gaps)"
        )
    return 0


def _survey_metadata(args: argparse.Namespace, info: Any, frame: str) -> dict[str, str]:
    import datetime as dt

    return {
        "device_id": info.device_id_hex,
        "product_code": info.product_code,
        "firmware": info.firmware,
        "port": args.port,
        "baud": str(args.baud),
        "rate_hz": str(args.rate),
        "samples": str(args.samples),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "frame": frame,
        "source": "magloc survey",
    }


def _survey_floor(args: argparse.Namespace) -> int:
    """``magloc survey --floor``: the bar survey of every corridor of a floor into one version-2 file."""
    from pathlib import Path

    from sessions.floor import JUNCTION_TOLERANCE_M
    from sessions.floor_geojson import read_corridor_lines
    from sessions.floor_writer import FloorSurveyWriter, n_cells_along, resumable_floor
    from sessions.import_cli import floor_summary
    from sessions.outputs import check_output, warn_cell_length
    from sessions.survey_import import MAX_CELLS

    from .survey import SurveyIncomplete, floor_ranges, run_floor_survey

    if args.cells is not None:
        raise OptionError("--cells is for one corridor; with --floor each line's length / G gives its cells")
    if args.corridor:
        raise OptionError(
            "--corridor is for one corridor; with --floor the GeoJSON's lines are the corridors"
        )
    if not args.cell_length > 0 or args.samples < 2:
        raise OptionError(
            f"need --cell-length > 0 and --samples >= 2, got {args.cell_length}, {args.samples}"
        )
    tolerance = JUNCTION_TOLERANCE_M if args.junction_tolerance is None else args.junction_tolerance
    if not tolerance >= 0:
        raise OptionError(f"--junction-tolerance must be >= 0, got {tolerance}")
    warn_cell_length(args.cell_length)
    lines = read_corridor_lines(args.floor)
    for line in lines:
        n = n_cells_along(line.xy, args.cell_length)
        if n > MAX_CELLS:
            raise OptionError(
                f"--cell-length: corridor {line.name!r} ({line.length_m:.2f} m) would have {n} cells of "
                f"{args.cell_length:g} m, more than {MAX_CELLS}"
            )
    check_output(args.out, (args.floor,), overwrite=True)  # an existing floor survey is resumed
    resumable_floor(args.out, cell_length_m=args.cell_length, lines=lines)  # another layout: refused now
    name = args.name or Path(args.floor).stem
    driver, info = _connect(args)
    missing: dict[str, list[int]] = {}
    try:
        metadata = _survey_metadata(
            args, info, "floor (the bar along each corridor; cells rotated by the line's heading)"
        )
        metadata["floor"] = Path(args.floor).name
        metadata["junction_tolerance_m"] = f"{tolerance:g}"
        try:
            writer = FloorSurveyWriter(
                args.out,
                name=name,
                cell_length_m=args.cell_length,
                lines=lines,
                unit="a.u.",
                device=info.describe(),
                metadata=metadata,
                junction_tolerance_m=tolerance,
            )
        except ValueError as exc:
            raise OptionError(f"--floor: {exc}") from None
        with writer:
            total = sum(writer.n_cells(i) for i in range(len(lines)))
            done = total - sum(len(writer.missing(i)) for i in range(len(lines)))
            print(
                f"survey: {info.describe()} on {args.port}; {args.out}: floor {name!r}, {len(lines)} "
                f"corridors, {done}/{total} cells done",
                file=sys.stderr,
            )
            run_floor_survey(
                driver,
                writer,
                n_samples=args.samples,
                input=sys.stdin,
                output=sys.stdout,
                err=sys.stderr,
                interactive=sys.stdin.isatty(),
                accept_warnings=args.accept_warnings,
                mag_rate_hz=min(driver.rate_hz, args.mag_max_hz),
            )
            missing = {n: writer.missing(i) for i, n in enumerate(writer.names)}
            floor = writer.floor()
    finally:
        driver.close()
    for summary in floor_summary(floor):
        print(f"survey: {summary}", file=sys.stderr)
    n_missing = sum(len(m) for m in missing.values())
    if n_missing and not args.allow_gaps:
        raise SurveyIncomplete(
            f"{n_missing} of {total} cells missing ({floor_ranges(list(missing), list(missing.values()))}); "
            f"the {total - n_missing} recorded are kept in {args.out}: "
            "run again with the same --out to measure the rest "
            "(or --allow-gaps to accept the gaps)"
        )
    return 0


# --------------------------------------------------------------------------------------------------- walk


def _register_walk(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("walk", help="log an MTi continuously to a crash-safe MCAP walk file")
    _port_options(p, 100)
    add_output(p, "the MCAP walk file to write (never an existing one)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    p.add_argument(
        "--label", action="append", default=[], help="KEY=VALUE label (e.g. person=P1), or a note; repeatable"
    )
    p.set_defaults(func=_walk)


def parse_labels(items: list[str]) -> dict[str, str]:
    labels: dict[str, str] = {}
    notes = []
    for item in items:
        key, sep, value = item.partition("=")
        if sep and key.strip() and " " not in key.strip():
            key, value = key.strip(), value.strip()
            if not value:
                raise OptionError(f"--label {key}= has no value")
            if key in labels:
                raise OptionError(f"--label {key} given twice ({labels[key]!r} and {value!r})")
            labels[key] = value
        else:
            notes.append(item)
    if notes:
        labels["note"] = "; ".join(notes)
    return labels


def _walk(args: argparse.Namespace) -> int:
    import signal
    import threading

    from sessions.outputs import check_output

    from .errors import PortError
    from .walklog import record_walk

    if args.duration is not None and not args.duration > 0:
        raise OptionError(f"--duration must be positive, got {args.duration}")
    # never replace an earlier recording by accident
    check_output(args.out, (), args.overwrite, writes="MCAP")
    labels = parse_labels(args.label)
    labels.setdefault("source", "magloc walk")
    stop = threading.Event()

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # During the handshake Ctrl-C / SIGTERM end the command at once (nothing is recorded yet); once
    # recording, they only ask the recorder to finish the file.
    previous = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        driver, info = _connect(args)
        for s in previous:
            signal.signal(s, lambda signum, frame: stop.set())
        print(
            f"walk: recording {info.describe()} at {driver.rate_hz:g} Hz to {args.out}"
            + (f" for {args.duration:g} s" if args.duration else " until Ctrl-C"),
            file=sys.stderr,
        )
        extra = {
            "port": args.port,
            "baud": str(args.baud),
            "device_id": info.device_id_hex,
            "product_code": info.product_code,
            "firmware": info.firmware,
        }
        try:
            summary = record_walk(
                driver,
                args.out,
                rate_hz=driver.rate_hz,
                labels=labels,
                device=info.describe(),
                duration_s=args.duration,
                stop=stop,
                extra_metadata=extra,
            )
        except PortError as exc:
            driver.close()
            partial = getattr(exc, "summary", None)
            if partial is None:
                raise
            print("\n".join(partial.lines()), file=sys.stdout, flush=True)
            raise PortError(f"{exc}; the {partial.samples} samples before are kept in {args.out}") from None
        try:
            driver.go_to_config()  # stop the stream politely
        except RecorderError:
            pass
        finally:
            driver.close()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    print("\n".join(summary.lines()), flush=True)
    return 0


# ---------------------------------------------------------------------------------------- recover, convert


def _recover(args: argparse.Namespace) -> int:
    from sessions.mcap_walk import recover_mcap_report
    from sessions.outputs import check_output
    from sessions.safe_open import regular_file

    regular_file(args.file)  # a FIFO, a folder or a link loop is one line before anything else
    if args.out is not None:
        check_output(args.out, [args.file], args.overwrite, writes="MCAP")
    out = args.out or args.file
    done = recover_mcap_report(args.file, out)
    state = "was finished" if done.was_finished else f"was unfinished ({done.cut})"
    dropped = []
    if done.damage:
        dropped.append(done.damage)
    if done.invalid:
        dropped.append(f"{done.invalid} invalid message(s) left out")
    lost = f"; {'; '.join(dropped)}" if dropped else ""
    print(f"recover: {args.file} {state}{lost}; {done.written} messages written to {out} (read back: ok)")
    return 0


def _convert(args: argparse.Namespace) -> int:
    from sessions import load_walk, save_walk
    from sessions.outputs import check_output
    from sessions.safe_open import regular_file

    regular_file(args.file)
    check_output(args.out, [args.file], args.overwrite)
    walk = load_walk(args.file)
    save_walk(walk, args.out)
    print(
        f"convert: {walk.n_samples} samples ({walk.duration_s:.2f} s, {walk.gaps.shape[0]} gaps)"
        f" -> {args.out}"
    )
    return 0
