"""``magloc experiment kaist``: the KAIST N1 7th-floor corridor walks (real Android data, hand-held phone),
imported from ``kaist-n1-7f/`` (found by :func:`kaist_folder`) and localized with the hand-held profile,
both maps, with and without tracking, printed against the targets of the real-recordings issue."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LocalizerError
from ..estimator import localize
from ..evaluation import evaluate
from ..settings import LocalizerSettings

# The presets of docs/import.md: the corridor along y ≈ 21.1 (grid) / 20.65 (2017 map), x 8.4 … 71.4.
GRID_PATH = (8.4, 21.1, 71.4, 21.1)
MAP2017_PATH = (8.05, 20.65, 71.05, 20.65)
EAST = ("walk-190107-east", 0.6, 62.3)
WEST = ("walk-190107-west", 62.3, 0.6)
TRUE_LENGTH_M = 61.7
KAIST = "kaist-n1-7f"


def kaist_folder(data: str | None = None) -> Path:
    """The KAIST recordings' folder. The first of: ``--data`` (``data``), then ``$MAGLOC_DATA`` — each names
    the folder holding ``kaist-n1-7f/`` or that folder itself, and is used alone when given — then
    ``../shared/data/kaist-n1-7f`` beside the checkout, then the checkout's ``tests/data/kaist-n1-7f`` (the
    MIT-licensed copy the tests read)."""
    given, what = (data, "give --data DIR") if data else (os.environ.get("MAGLOC_DATA"), "$MAGLOC_DATA")
    if given:
        root = Path(given) / KAIST
        if not root.is_dir() and (Path(given) / "floor-grid-0.5m.csv").is_file():
            root = Path(given)  # it named the KAIST folder itself
        if not root.is_dir():
            raise LocalizerError(f"{root}: the KAIST recordings are not there ({what})")
        return root
    checkout = Path(__file__).resolve().parents[2]
    searched = [checkout.parent / "shared" / "data" / KAIST, checkout / "tests" / "data" / KAIST]
    for root in searched:
        if root.is_dir():
            return root
    raise LocalizerError(
        f"the KAIST recordings are in neither {searched[0]} nor {searched[1]} "
        "(give --data DIR or set $MAGLOC_DATA)"
    )


MAPS = {
    "grid 0.5 m": ("floor-grid-0.5m.csv", GRID_PATH),
    "map 1 m 2017": ("corridor-map-1m-2017.csv", MAP2017_PATH),
}
"""The two KAIST maps: file and corridor path (docs/import.md's presets)."""


def kaist_maps(root: Path) -> dict[str, tuple[Any, tuple[float, ...]]]:
    """Both maps imported along their corridor paths (G = 1 m): name → (survey, path)."""
    from sessions.importers import import_survey_csv

    return {
        name: (import_survey_csv(root / csv, unit="uT", cell_length_m=1.0, path_xy=path)[0], path)
        for name, (csv, path) in MAPS.items()
    }


KAIST_CORRIDORS = Path(__file__).resolve().parents[2] / "docs" / "examples" / "kaist-n1-7f-corridors.geojson"
"""The floor's corridor lines (grid metres); its corridor ``north`` is ``GRID_PATH``, the walks' corridor."""
KAIST_WALK_CORRIDOR = "north"


def kaist_floor(root: Path, cell_length_m: float = 1.0) -> Any:
    """The whole 7th floor (:class:`sessions.Floor`): the 0.5 m grid imported along the corridors of
    ``docs/examples/kaist-n1-7f-corridors.geojson`` (``magloc import survey floor-grid-0.5m.csv --unit uT
    --cell-length 1 --floor …``).  Corridor 0, ``north``, starts at ``GRID_PATH``'s first point and runs
    along +x, so its cells and signature are those of ``kaist_maps(root)["grid 0.5 m"]`` and the walks'
    positions of :func:`kaist_walks` (``EAST``, ``WEST``) are metres along it."""
    from sessions.floor_geojson import read_corridor_lines
    from sessions.importers import import_floor_csv

    lines = read_corridor_lines(KAIST_CORRIDORS)
    floor, _ = import_floor_csv(
        root / MAPS["grid 0.5 m"][0],
        lines,
        unit="uT",
        cell_length_m=cell_length_m,
        name="kaist-n1-7f",
        lines_source=KAIST_CORRIDORS.name,
    )
    return floor


def kaist_walks(root: Path, path: tuple[float, ...] = GRID_PATH) -> list[tuple[str, Any]]:
    """Both walks with their ends measured along ``path`` (EAST/WEST give them along the grid's path,
    from x = 8.4; the 2017 map's path starts at x = 8.05, so there they are 0.95 and 62.65 m)."""
    from sessions.importers import import_walk_android

    shift = GRID_PATH[0] - path[0]
    return [
        (name, import_walk_android(root / name, unit="uT", start_at=a + shift, end_at=b + shift)[0])
        for name, a, b in (EAST, WEST)
    ]


def kaist_experiment(data: str | None, settings: LocalizerSettings | None = None) -> Any:
    """Both walks on both maps, with several segment lengths, with and without tracking and joins.

    ``settings`` (given when the command line set any): each run starts from them instead of the
    hand-held profile, its segment length, tracking and joins set on top."""
    from .common import ExperimentResult

    root = kaist_folder(data)
    maps = kaist_maps(root)
    (grid, _), (map17, _) = maps["grid 0.5 m"], maps["map 1 m 2017"]
    walks = kaist_walks(root)
    walks_by_map = {"grid 0.5 m": walks, "map 1 m 2017": kaist_walks(root, MAP2017_PATH)}

    base = settings or LocalizerSettings.handheld()
    lines = [
        f"KAIST N1 7F corridor, hand-held phone (profile {base.profile.value}"
        + (", settings as given" if settings is not None else "")
        + "), G = 1 m; truth: the walks' known ends (measured along each map's path), interpolated "
        "linearly in step count"
    ]
    transforms = map_transforms(grid, map17, walks)
    lines.extend(transforms.pop("lines"))
    rows: list[dict[str, Any]] = []
    runs = [(10_000.0, "whole walk", False, True), (10.0, "10 m", False, True), (10.0, "10 m", True, True)]
    runs += [(10.0, "10 m", False, False), (10.0, "10 m", True, False)]  # the same without joins
    runs += [(22.0, "22 m", False, True), (22.0, "22 m", True, True)]
    for map_name, survey in (("grid 0.5 m", grid), ("map 1 m 2017", map17)):
        independent: dict[tuple[float, bool], dict[str, Any]] = {}
        for seg_len, label, track, join in runs:
            joins = base.refinement.join_doubtful_g if join else None
            run = base.replace(segment_length_m=seg_len, track=track, join_doubtful_g=joins)
            row = _run(survey, walks_by_map[map_name], run, map_name, label, lines)
            mode = ("tracking" if track else "independent") + ("" if join else ", no joins")
            pct, pct_loc = row["within_2_m_pct"], 100.0 * row["within_2_m"] / max(row["locatable"], 1)
            lines.append(
                f"{map_name:13} {label:10} {mode:23}: {row['within_2_m']}/{row['segments']} segments start "
                f"within 2 m ({pct:.0f} %; {pct_loc:.0f} % of the {row['locatable']} long enough to "
                f"locate), {row['located']} located ({row['joined']} joined), {row['direction_correct']} "
                f"directions right; distance {row['total_error_pct']:+.2f} % in all ("
                + ", ".join(f"{e:+.2f} %" for e in row["distance_error_pct"])
                + " by walk)"
            )
            if not track:
                independent[(seg_len, join)] = row
            elif (seg_len, join) in independent:
                lines.extend(
                    _tracking_changes(independent[(seg_len, join)], row, f"{map_name:13} {label:10}")
                )
            rows.append({"map": map_name, "segment_length_m": seg_len, "track": track, "joins": join, **row})
    lines.append(
        "targets: whole walk right, start within 2 m, distance within 2 %; 10 m: >= 95 % of segments "
        "within 2 m with tracking, >= 85 % without, every located direction right, total distance within "
        "2 % (grid); >= 90 % with tracking on the 2017 map"
    )
    return ExperimentResult(
        "\n".join(lines), {"runs": rows, "data": str(Path(root)), "map_transforms": transforms}
    )


def _run(
    survey: Any,
    walks: list[tuple[str, Any]],
    settings: LocalizerSettings,
    map_name: str,
    label: str,
    lines: list[str],
) -> dict[str, Any]:
    """Both walks against one map with one setting: the counts of the targets, summed over the walks."""
    tot = dict(segments=0, locatable=0, located=0, within_2_m=0, direction_correct=0, joined=0)
    dist_errs, walked, true_walked = [], 0.0, 0.0
    per_segment: list[dict[str, Any]] = []
    for name, walk in walks:
        loc = localize(survey, walk, settings, walk_name=name)
        ev = evaluate(walk, loc, name)
        sm = ev.summary()
        for k in ("segments", "locatable", "located", "within_2_m", "direction_correct"):
            tot[k] += int(sm[k])
        tot["joined"] += sum(1 for r in loc.segments if r.located and r.joined_to is not None)
        dist_errs.append(float(sm["distance_error_pct"] or 0.0))
        walked += ev.total_distance_m
        true_walked += ev.true_total_distance_m or 0.0
        for r, t in zip(loc.segments, ev.segments, strict=True):
            per_segment.append(
                {"walk": name, "index": r.index, "error_m": t.start_error_m, "method": r.method_text}
            )
        if label == "whole walk" and ev.segments:
            first = ev.segments[0]
            err = first.start_error_m if first.start_error_m is not None else float("nan")
            lines.append(
                f"  {map_name:13} {label:10} {name}: {len(ev.segments)} segment(s), first "
                f"{'located' if first.located else 'not located'}, start error {err:+.2f} m, "
                f"direction {first.direction} (true {first.true_direction}), distance "
                f"{ev.total_distance_m:.1f} m ({sm['distance_error_pct']:+.2f} % of {TRUE_LENGTH_M} m)"
            )
    return {
        **tot,
        "within_2_m_pct": 100.0 * tot["within_2_m"] / max(tot["segments"], 1),
        "distance_error_pct": dist_errs,
        "total_error_pct": 100.0 * (walked - true_walked) / true_walked if true_walked else float("nan"),
        "per_segment": per_segment,
    }


def _tracking_changes(alone: dict[str, Any], tracked: dict[str, Any], where: str) -> list[str]:
    """Where tracking moved a segment across the 2 m line: recovered (a wrong or missing fix made right)
    or lost (a right one made wrong)."""

    def ok(e: float | None) -> bool:
        return e is not None and abs(e) <= 2.0

    def fmt(seg: dict[str, Any]) -> str:
        e = seg["error_m"]
        return ("not located" if e is None else f"{e:+.1f} m") + f" ({seg['method'] or 'not placed'})"

    out = []
    for a, t in zip(alone["per_segment"], tracked["per_segment"], strict=True):
        if ok(a["error_m"]) != ok(t["error_m"]):
            what = "recovered" if ok(t["error_m"]) else "lost"
            out.append(
                f"  {where} {t['walk']} segment {t['index']}: tracking {what} it: independent {fmt(a)}, "
                f"tracking {fmt(t)}"
            )
    return out


def _yaw_tilt_deg(C: np.ndarray) -> tuple[float, float]:
    return float(np.degrees(np.arctan2(C[1, 0], C[0, 0]))), float(
        np.degrees(np.arccos(np.clip(C[2, 2], -1, 1)))
    )


def map_transforms(grid: Any, map17: Any, walks: list[tuple[str, Any]]) -> dict[str, Any]:
    """How the 2017 map's axes relate to the grid's: fitted directly between the two maps (Lemma 1 over
    the cells both have), and recovered from the localizer's own fits of each whole walk against each map
    (y = C_g z_g + h_g = C_17 z_17 + h_17 gives z_17 = C_17ᵀ C_g z_g + C_17ᵀ (h_g − h_17))."""
    from ..kabsch import kabsch

    a, b = map17.signature_nav, grid.signature_nav
    both = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    C, h, f = kabsch(a[both], b[both])
    yaw, tilt = _yaw_tilt_deg(C)
    out: dict[str, Any] = {
        "direct": {
            "yaw_deg": yaw,
            "tilt_deg": tilt,
            "offset_uT": [float(v) for v in h],
            "rms_residual_uT": float(np.sqrt(f)),
            "cells": int(both.sum()),
        },
        "from_walks": [],
    }
    lines = [
        f"2017 map vs grid, fitted directly over {int(both.sum())} cells: z_2017 = R z_grid + t with R a "
        f"{yaw:+.1f} deg turn about the vertical (tilt {tilt:.1f} deg), t = {_fmt(h)} uT "
        f"(|t| {np.linalg.norm(h):.1f} uT), RMS residual {np.sqrt(f):.1f} uT"
    ]
    # the raw walk against each map: no hard-iron estimate, whose offset would be taken out of the fit
    settings = LocalizerSettings.handheld(segment_length_m=10_000.0, estimate_hard_iron=False)
    for name, walk in walks:
        fits = []
        for survey in (grid, map17):
            loc = localize(survey, walk, settings, walk_name=name)
            first = next((r for r in loc.segments if r.located and r.C is not None and r.h is not None), None)
            fits.append(first)
        g, m = fits
        if g is None or m is None or g.C is None or m.C is None:
            continue
        R = m.C.T @ g.C
        t = m.C.T @ (np.asarray(g.h) - np.asarray(m.h))
        wy, wt = _yaw_tilt_deg(R)
        out["from_walks"].append(
            {"walk": name, "yaw_deg": wy, "tilt_deg": wt, "offset_uT": [float(v) for v in t]}
        )
        lines.append(
            f"  from the localizer's fits of {name} against both maps: {wy:+.1f} deg (tilt {wt:.1f} deg), "
            f"t = {_fmt(t)} uT"
        )
    out["lines"] = lines
    return out


def _fmt(v: Any) -> str:
    return "[" + " ".join(f"{x:+.1f}" for x in v) + "]"
