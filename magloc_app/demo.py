"""``magloc demo``: the whole tool with no hardware (it drives the emulator, the recorder, the localizer
and the viewer, so it lives above them all, in the top-level wiring).

Steps (docs/demo.md): start virtual MTis (``recorder.emulator.MtiEmulator`` on pseudo-terminals, in
threads), survey the simulated corridor through ``magloc survey`` (scripted: the bar is moved before each
line), record walks of three simulated persons at once through ``magloc walk`` (real time, 100 Hz), attach
the simulator's truth to each walk (``<name>.h5`` beside the raw ``<name>.mcap``), localize them, print a
summary and open the viewer.  ``--simulated`` skips the emulator and the recorder (labelled as such).
"""

from __future__ import annotations

import dataclasses
import logging
import shlex
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from viewer import model
from viewer.errors import ViewerError

if TYPE_CHECKING:
    from localizer.results import Localization
    from sessions import Walk, synthetic

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoPerson:
    """One simulated walker of the demo: its label, the emulator's person seed and its route."""

    label: str
    seed: int
    route: str


@dataclass(frozen=True)
class DemoPlan:
    """Sizes of a demo run."""

    cells: int
    cell_length_m: float
    samples: int
    """Magnetometer samples averaged per survey cell."""
    survey_rate_hz: int
    persons: tuple[DemoPerson, ...]
    corridor_seed: int = 1


FULL = DemoPlan(
    cells=60,
    cell_length_m=1.495,
    samples=500,
    survey_rate_hz=2000,
    persons=(
        DemoPerson("A", 1, "1-60"),
        DemoPerson("B", 2, "60-1"),
        DemoPerson("C", 3, "1-30,30-1,1-30"),
    ),
)
"""About two minutes: the paper's 60-cell corridor; three walks recorded at the same time."""

FAST = DemoPlan(
    cells=24,
    cell_length_m=1.495,
    samples=200,
    survey_rate_hz=2000,
    persons=(
        DemoPerson("A", 1, "1-18"),
        DemoPerson("B", 2, "24-8"),
        DemoPerson("C", 3, "1-12,12-4"),
    ),
)
"""Well under a minute, for CI."""

WALK_RATE_HZ = 100
SURVEY_BAUD = 2_000_000
WALK_MARGIN_S = 0.5
SURVEY_ATTEMPTS = 5
"""Times the demo measures a rejected cell again (the bar stays at that cell) before the survey fails."""


def magloc_command() -> list[str]:
    """How to run the ``magloc`` dispatcher as a subprocess (the installed one, same interpreter)."""
    return [sys.executable, "-m", "magloc_cli"]


def _show(cmd: list[str], out: TextIO) -> None:
    shown = ["magloc", *cmd[len(magloc_command()) :]]
    print("  $ " + shlex.join(shown), file=out, flush=True)


# -------------------------------------------------------------------------------------------- recording


def survey_through_recorder(plan: DemoPlan, path: Path, out: TextIO) -> None:
    """Survey every cell of the emulator's corridor with ``magloc survey`` (scripted stdin)."""
    from recorder.emulator import EmulatorSettings, MtiEmulator

    settings = EmulatorSettings(
        cells=plan.cells,
        cell_length_m=plan.cell_length_m,
        corridor_seed=plan.corridor_seed,
        carry_s=0.0,
        mag_max_hz=plan.survey_rate_hz,
        baud=115_200,
    )
    emu = MtiEmulator(settings)
    port = emu.start()
    cmd = [
        *magloc_command(),
        "survey",
        "--port",
        port,
        "--baud",
        str(SURVEY_BAUD),
        "--rate",
        str(plan.survey_rate_hz),
        "--mag-max-hz",
        str(plan.survey_rate_hz),
        "--cells",
        str(plan.cells),
        "--cell-length",
        str(plan.cell_length_m),
        "--samples",
        str(plan.samples),
        "--corridor",
        "demo (emulated)",
        "--out",
        str(path),
    ]
    _show(cmd, out)
    try:
        proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert proc.stdin is not None and proc.stdout is not None
        for cell in range(1, plan.cells + 1):
            emu.move_to_cell(cell)  # carry the virtual bar, then name the cell it stands at
            for _attempt in range(SURVEY_ATTEMPTS):
                proc.stdin.write(f"{cell}\n")
                proc.stdin.flush()
                line = proc.stdout.readline()  # one line answers each input line
                if not line or line.rstrip().endswith(" ok"):
                    break
                print(f"    {line.strip()} (measuring it again)", file=out, flush=True)
            if not line.rstrip().endswith(" ok"):
                break  # the survey ends with this cell missing and says so
            if cell == 1 or cell == plan.cells or cell % 10 == 0:
                print(f"    {line.strip()}", file=out, flush=True)
        proc.stdin.write("q\n")
        proc.stdin.flush()
        _, err = proc.communicate(timeout=60)
    finally:
        emu.stop()
    if proc.returncode != 0:
        raise ViewerError(f"magloc survey failed (exit {proc.returncode}): {err.strip().splitlines()[-1:]}")


def walks_through_recorder(plan: DemoPlan, folder: Path, out: TextIO) -> dict[str, Path]:
    """Record every person's walk with ``magloc walk`` at the same time, one emulator each."""
    from recorder.emulator import EmulatorSettings, MtiEmulator

    emulators, procs, paths = [], [], {}
    try:
        for person in plan.persons:
            settings = EmulatorSettings(
                cells=plan.cells,
                cell_length_m=plan.cell_length_m,
                corridor_seed=plan.corridor_seed,
                walk=True,
                route=person.route,
                person_seed=person.seed,
            )
            emu = MtiEmulator(settings)
            duration = emu.prepare_walk()
            port = emu.start()
            emulators.append(emu)
            path = folder / f"demo-walk-{person.label}.mcap"  # run_demo removed an earlier run's demo-* files
            cmd = [
                *magloc_command(),
                "walk",
                "--port",
                port,
                "--rate",
                str(WALK_RATE_HZ),
                "--out",
                str(path),
                "--duration",
                f"{duration + WALK_MARGIN_S:.1f}",
                "--label",
                f"person={person.label}",
                "--label",
                f"route={person.route}",
            ]
            _show(cmd, out)
            procs.append(
                (person, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
            )
            paths[person.label] = path
        longest = max(e.prepare_walk() for e in emulators)
        print(
            f"  recording {len(procs)} walks at once in real time (~{longest:.0f} s)…", file=out, flush=True
        )
        for person, proc in procs:
            _, err = proc.communicate(timeout=longest + 120)
            if proc.returncode != 0:
                raise ViewerError(
                    f"magloc walk for person {person.label} failed (exit {proc.returncode}): "
                    f"{' '.join(err.strip().splitlines()[-1:])}"
                )
    finally:
        for _, proc in procs:
            if proc.poll() is None:
                proc.kill()
        for emu in emulators:
            emu.stop()
    return paths


def _corridor(plan: DemoPlan) -> synthetic.CorridorField:
    """The emulator's corridor (``EmulatorSettings`` defaults: earth field 0.65 a.u.)."""
    from sessions import synthetic

    return synthetic.make_corridor(
        plan.cells * plan.cell_length_m, seed=plan.corridor_seed, earth_magnitude=0.65
    )


def simulated_truth(plan: DemoPlan, person: DemoPerson) -> Walk:
    """The emulator's walk for ``person`` simulated again here: the same samples, with its truth."""
    from sessions import synthetic

    field = synthetic.make_corridor(
        plan.cells * plan.cell_length_m, seed=plan.corridor_seed, earth_magnitude=0.65
    )
    walker = synthetic.random_person(person.seed, f"person-{person.seed}")
    return synthetic.simulate_walk(
        field,
        walker,
        route=synthetic.parse_route(person.route),
        cell_length_m=plan.cell_length_m,
        rate_hz=WALK_RATE_HZ,
        seed=person.seed,
    )


def with_truth(recorded: Walk, sim: Walk) -> Walk:
    """The recorded walk with the simulation's truth, after checking they are the same samples."""
    n = min(recorded.n_samples, sim.n_samples)
    if n < 10 or not np.allclose(recorded.mag_body[:n], sim.mag_body[:n], atol=1e-4):
        raise ViewerError("the recorded walk does not match its simulation: cannot attach the truth")
    labels = dict(recorded.labels)
    labels["truth"] = "sessions.synthetic.simulate_walk (same person, route and seed as the emulator)"
    return dataclasses.replace(recorded, truth=sim.truth, labels=labels)


# ------------------------------------------------------------------------------------------- simulated


def simulate_sessions(plan: DemoPlan, folder: Path, out: TextIO) -> tuple[Path, dict[str, Path]]:
    """The same sessions straight from the simulator (no emulator, no recorder)."""
    from sessions import save_survey, save_walk, synthetic

    field = synthetic.make_corridor(
        plan.cells * plan.cell_length_m, seed=plan.corridor_seed, earth_magnitude=0.65
    )
    survey = synthetic.simulate_survey(
        field,
        n_cells=plan.cells,
        cell_length_m=plan.cell_length_m,
        samples=plan.samples,
        seed=plan.corridor_seed,
        corridor="demo (simulated, not through the emulator)",
    )
    survey_path = folder / "demo-survey.h5"
    save_survey(survey, survey_path)
    print(f"  simulated survey -> {survey_path}", file=out)
    paths = {}
    for person in plan.persons:
        walk = simulated_truth(plan, person)
        labels = {
            "person": person.label,
            "route": person.route,
            "source": "simulated, not through the emulator",
        }
        walk = dataclasses.replace(walk, labels=labels)
        path = folder / f"demo-walk-{person.label}.h5"
        save_walk(walk, path)
        print(f"  simulated walk {person.label} ({person.route}) -> {path}", file=out)
        paths[person.label] = path
    return survey_path, paths


# ---------------------------------------------------------------------------------------------- summary


@dataclass(frozen=True)
class WalkSummary:
    label: str
    route: str
    located: int
    segments: int
    start_cells: str
    """Estimated/true start cell per segment ('?' when not located)."""
    distance_m: float
    true_distance_m: float | None
    alpha_hat: float | None
    alpha_true: float | None
    h_hat: list[float] | None
    h_true: list[float] | None


def summarize(label: str, route: str, walk: Walk, loc: Localization) -> WalkSummary:
    from localizer.evaluation import evaluate

    ev = evaluate(walk, loc, label)
    cells = " ".join(
        f"{s.start_cell}/{s.true_start_cell}" if s.located else f"?/{s.true_start_cell}" for s in ev.segments
    )
    return WalkSummary(
        label=label,
        route=route,
        located=sum(1 for s in ev.segments if s.located),
        segments=len(ev.segments),
        start_cells=cells,
        distance_m=ev.total_distance_m,
        true_distance_m=ev.true_total_distance_m,
        alpha_hat=ev.alpha_hat,
        alpha_true=ev.alpha_true,
        h_hat=ev.h_hat,
        h_true=ev.h_true,
    )


def _vec(v: list[float] | None) -> str:
    return "-" if v is None else "[" + " ".join(f"{x:+.2f}" for x in v) + "]"


def summary_table(rows: list[WalkSummary]) -> str:
    """The demo's summary: one line per walk."""
    head = (
        f"{'walk':5s} {'route':16s} {'located':>8s} {'dist m':>7s} {'true m':>7s} {'alpha^':>7s} "
        f"{'alpha':>7s} {'h^':>20s} {'h true':>20s}  start cells est/true"
    )
    lines = [head]
    for r in rows:
        true_d = "-" if r.true_distance_m is None else f"{r.true_distance_m:.1f}"
        a_hat = "-" if r.alpha_hat is None else f"{r.alpha_hat:.4f}"
        a_true = "-" if r.alpha_true is None else f"{r.alpha_true:.4f}"
        lines.append(
            f"{r.label:5s} {r.route:16s} {f'{r.located}/{r.segments}':>8s} {r.distance_m:7.1f} {true_d:>7s} "
            f"{a_hat:>7s} {a_true:>7s} {_vec(r.h_hat):>20s} {_vec(r.h_true):>20s}  {r.start_cells}"
        )
    return "\n".join(lines)


def unlocated_legend(reasons: list[str], min_points: int) -> str:
    """What the '?' cells of the summary mean, counted by reason."""
    short = sum(r.startswith("too short") for r in reasons)
    doubtful = sum(r.startswith("g = ") for r in reasons)
    other = len(reasons) - short - doubtful
    parts = []
    if short:
        parts.append(f"{short} too short (fewer than {min_points} points: a turn or the end of a leg)")
    if doubtful:
        parts.append(f"{doubtful} doubtful (confidence g above gamma4, rejected rather than guessed)")
    if other:
        parts.append(f"{other} with no fit")
    return "? = not located: " + ", ".join(parts) + "; magloc localize or the viewer gives each reason"


# ---------------------------------------------------------------------------------------------- driver


def run_demo(
    *,
    out: str | None = None,
    fast: bool = False,
    view: bool = True,
    port: int = 8080,
    simulated: bool = False,
    stream: TextIO | None = None,
    stop: threading.Event | None = None,
) -> int:
    """Run the demo; returns 0.  Raises ViewerError when a step fails."""
    from localizer.estimator import localize
    from localizer.settings import LocalizerSettings
    from sessions import load_survey, load_walk, save_walk

    stream = stream or sys.stdout
    plan = FAST if fast else FULL
    folder = model.recordings_folder(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ViewerError(f"cannot create the recordings folder {folder}: {exc.strerror}") from None
    earlier = sorted(
        p for pattern in ("demo-*.h5", "demo-*.mcap", "demo-*.tmp") for p in folder.glob(pattern)
    )
    for old in earlier:  # the demo's own files: a fresh run, not a mix of this run's and the last one's
        old.unlink()
    t0 = time.monotonic()
    how = "simulated, not through the emulator" if simulated else "virtual MTi emulator + the real recorder"
    print(
        f"magloc demo{' --fast' if fast else ''}: {plan.cells} cells of {plan.cell_length_m} m, "
        f"{len(plan.persons)} walkers; sessions in {folder} ({how})",
        file=stream,
        flush=True,
    )
    if earlier:
        print(f"  (replaced the {len(earlier)} demo-* files of an earlier demo there)", file=stream)
    walk_h5: dict[str, Path] = {}
    if simulated:
        survey_path, walk_h5 = simulate_sessions(plan, folder, stream)
    else:
        survey_path = folder / "demo-survey.h5"
        print("1. survey the emulated corridor (scripted: the bar is moved before each cell)", file=stream)
        survey_through_recorder(plan, survey_path, stream)
        print(f"2. record {len(plan.persons)} walks through the recorder", file=stream)
        mcaps = walks_through_recorder(plan, folder, stream)
        print("3. attach the simulator's truth (HDF5 copies beside the MCAP files)", file=stream)
        for person in plan.persons:
            recorded = load_walk(mcaps[person.label])
            walk = with_truth(recorded, simulated_truth(plan, person))
            path = folder / f"demo-walk-{person.label}.h5"
            save_walk(walk, path)
            walk_h5[person.label] = path
            print(f"  {mcaps[person.label].name} ({walk.n_samples} samples) -> {path.name}", file=stream)
    print("4. localize (profile belt)", file=stream, flush=True)
    survey = load_survey(survey_path)
    settings = LocalizerSettings.belt()
    rows = []
    reasons: list[str] = []
    for person in plan.persons:
        walk = load_walk(walk_h5[person.label])
        loc = localize(
            survey, walk, settings, survey_name=survey_path.name, walk_name=walk_h5[person.label].name
        )
        rows.append(summarize(person.label, person.route, walk, loc))
        reasons += [r.rejected_because or "" for r in loc.segments if not r.located]
    print(summary_table(rows), file=stream)
    if reasons:
        print(unlocated_legend(reasons, settings.matching.min_points), file=stream)
    print(f"done in {time.monotonic() - t0:.1f} s", file=stream, flush=True)
    walks = [str(walk_h5[p.label]) for p in plan.persons]
    view_cmd = shlex.join(["magloc", "view", str(survey_path), *walks])
    print(f"open them again with: {view_cmd}", file=stream, flush=True)
    if not view:
        return 0
    from viewer.app import run_view

    stop = stop or threading.Event()
    if fast:
        stop.set()  # start the viewer, build the page once, stop
    return run_view(str(survey_path), walks, port=port, folder=str(folder), stop=stop, banner="magloc demo")
