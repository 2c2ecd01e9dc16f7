"""``magloc experiment realdata``: every real dataset the project has, with independent matching and with
tracking, and a leave-one-dataset-out choice of settings (docs/algorithm.md, "How settings were chosen").

Datasets (each a set of (map, walk) cases; a walk is never localized on a map made from itself):

- ``kaist``: the two KAIST N1 walks (Android, hand-held) on the 0.5 m grid and on the 2017 map, each map
  with the walks' own ends (grid path from x = 8.4: 0.6 / 62.3 m; 2017 path from x = 8.05:
  0.95 / 62.65 m);
- ``ipin-21`` … ``ipin-24``: the IPIN 2023 museum routes (../shared/data only), walked out and back four
  times by two phones: a map from one phone's two walks (``magloc map``) and the other phone's two walks
  localized on it, and the other way round; truth = the landmark fixes.  Each walk is cut to its fixes
  (2 s before the first, for the still period), as a user would start and stop the recording.

Every case runs with ~10 m segments (``segment_length_m = 10``) from the hand-held profile, for each
candidate of :data:`CANDIDATES`.  The figures per dataset: segments, located, located starts within 1 m and
2 m, directions right, distance error per walk, α̂ and ĥ.  The leave-one-dataset-out run picks, for each
dataset, the candidate that scores best on all the others and reports it on the one left out: the
out-of-sample figures, beside the in-sample ones (the candidate best on all datasets).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sessions.model import Survey, Walk

from ..estimator import localize
from ..evaluation import evaluate
from ..settings import AlphaRefit, LocalizerSettings
from .common import ExperimentResult, quiet

SEGMENT_LENGTH_M = 10.0
"""The issue's ~10 m segments."""


def _candidates() -> dict[str, dict[str, Any]]:
    """Every combination of three one-knob changes to the hand-held profile, each motivated by a failure
    seen on the development data: a stricter γ4 (doubtful fixes), a direction margin (fixes whose
    direction the field does not tell), a cut at long standstills (segments spanning a turn-round on the
    spot)."""
    out: dict[str, dict[str, Any]] = {}
    for gamma4 in (1.5, 1.3):
        for margin in (None, 2.0):
            for pause in (None, 5.0):
                kw = {"gamma4": gamma4, "direction_margin": margin, "pause_cut_s": pause}
                name = f"g4 {gamma4:g}, margin {margin or '-'}, pause cut {pause or '-'}"
                out[name] = kw
    return out


CANDIDATES = _candidates()
"""The settings the leave-one-dataset-out run chooses among (overrides of the hand-held profile with
~10 m segments): 2 × 2 × 2 values of γ4, ``direction_margin`` and ``pause_cut_s``."""

ALPHA_REFITS: dict[str, dict[str, Any]] = {
    "straight": {"alpha_refit": "straight", "in_place_steps": False},
    "through-turns": {"alpha_refit": "through-turns", "in_place_steps": False},
    "through-turns+track": {"alpha_refit": "through-turns+track", "in_place_steps": False},
    "legs": {"alpha_refit": "legs", "in_place_steps": False},
    "legs, in-place steps": {"alpha_refit": "legs", "in_place_steps": True},
    "legs-warped 0.05, in-place steps": {
        "alpha_refit": "legs-warped",
        "in_place_steps": True,
        "warp_sigma": 0.05,
    },
    "legs-warped 0.1, in-place steps": {
        "alpha_refit": "legs-warped",
        "in_place_steps": True,
        "warp_sigma": 0.1,
    },
}
"""The α refits (``RefinementSettings.alpha_refit``, with or without ``StepSettings.in_place_steps``) the
leave-one-dataset-out run chooses among, after the placement candidate, by the walks' distance errors (the
refit moves no start, so the placement score cannot tell them apart; the in-place steps move a few, and
the figures reported are those of the run with the option chosen); the first is the refit as it was
before them, the last two the legs with α free along them (``leg_warp``) at two values of ``warp_sigma``."""

IPIN_PHONES = {21: ("SM-G930F", (1, 2), (3, 4))}
"""Which repetitions each phone walked (README of the data): trial → (phone of the first pair, first pair,
second pair)."""
for _t in (22, 23, 24):
    IPIN_PHONES[_t] = ("SM-A520F", (1, 2), (3, 4))
IPIN_FOLDER = "ipin2023-t3-floor-2"

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Case:
    """One walk localized on one map."""

    dataset: str
    map_name: str
    walk_name: str
    survey: Survey
    walk: Walk


def _kaist_cases(data: str | None) -> list[Case]:
    from .kaist import kaist_folder, kaist_maps, kaist_walks

    root = kaist_folder(data)
    cases = []
    for map_name, (survey, path) in kaist_maps(root).items():
        for name, walk in kaist_walks(root, path):  # each map with the walks' own ends along its path
            cases.append(Case("kaist", map_name, name, survey, walk))
    return cases


def ipin_folder(data: str | None) -> Path | None:
    """The IPIN walks: ``--data``/``$MAGLOC_DATA`` (the folder holding ``ipin2023-t3-floor-2/``), else
    ../shared/data beside the checkout; None when absent (they are not copied into tests/data)."""
    import os

    given = data or os.environ.get("MAGLOC_DATA")
    checkout = Path(__file__).resolve().parents[2]
    for root in ([Path(given)] if given else []) + [checkout.parent / "shared" / "data"]:
        for folder in (root / IPIN_FOLDER, root):
            if (folder / "trial21-rep01.txt.gz").is_file():
                return folder
    return None


def _ipin_cases(folder: Path) -> list[Case]:
    from ..route_map import build_route_map, read_mapping_walk

    cases = []
    for trial, (phone_a, first, second) in IPIN_PHONES.items():
        walks = {r: read_mapping_walk(str(folder / f"trial{trial}-rep{r:02d}.txt.gz")) for r in (1, 2, 3, 4)}
        for map_reps, walk_reps in ((first, second), (second, first)):
            survey, _ = build_route_map([(f"rep{r:02d}", walks[r]) for r in map_reps], 1.0)
            phone = phone_a if map_reps == first else "the other phone"
            map_name = f"map of reps {map_reps[0]:02d}+{map_reps[1]:02d} ({phone})"
            for r in walk_reps:
                w = walks[r]
                assert w.truth is not None and w.truth.time_s is not None
                w = w.between(float(w.truth.time_s[0]) - 2.0, float(w.truth.time_s[-1]) + 0.5)
                cases.append(Case(f"ipin-{trial}", map_name, f"trial{trial}-rep{r:02d}", survey, w))
    return cases


def _run_case(case: Case, settings: LocalizerSettings) -> dict[str, Any]:
    loc = localize(case.survey, case.walk, settings, walk_name=case.walk_name)
    ev = evaluate(case.walk, loc, case.walk_name)
    located = [s for s in ev.segments if s.located and s.start_error_m is not None]
    errs = [abs(float(s.start_error_m)) for s in located if s.start_error_m is not None]
    sm = ev.summary()
    return {
        "dataset": case.dataset,
        "map": case.map_name,
        "walk": case.walk_name,
        "segments": len(ev.segments),
        "located": len(located),
        "within_1_m": sum(e <= 1.0 for e in errs),
        "within_2_m": sum(e <= 2.0 for e in errs),
        "direction_wrong": sum(
            1 for s in located if s.true_direction is not None and s.direction != s.true_direction
        ),
        "distance_m": ev.total_distance_m,
        "true_distance_m": ev.true_total_distance_m,
        "distance_error_pct": sm["distance_error_pct"],
        "alpha_hat": _num(loc.alpha_final),
        "h_hat": [float(v) for v in loc.h_final * loc.scale] if np.all(np.isfinite(loc.h_final)) else None,
    }


def _num(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _totals(rows: list[dict[str, Any]]) -> dict[str, Any]:
    keys = ("segments", "located", "within_1_m", "within_2_m", "direction_wrong")
    t: dict[str, Any] = {k: sum(int(r[k]) for r in rows) for k in keys}
    t["within_2_m_pct"] = 100.0 * t["within_2_m"] / t["located"] if t["located"] else math.nan
    t["within_1_m_pct"] = 100.0 * t["within_1_m"] / t["located"] if t["located"] else math.nan
    errs = [abs(r["distance_error_pct"]) for r in rows if r["distance_error_pct"] is not None]
    t["max_abs_distance_error_pct"] = max(errs) if errs else math.nan
    t["walks_within_2_pct"] = sum(e <= 2.0 for e in errs)
    t["walks"] = len(rows)
    return t


def _distance_score(by_mode: dict[str, list[dict[str, Any]]], keep: set[str]) -> tuple[int, float]:
    """What the choice of the α refit maximises over the walks of ``keep`` (both modes): the number within
    2 % of their distance, then the smaller mean |distance error|."""
    errs = [
        abs(float(r["distance_error_pct"]))
        for rs in by_mode.values()
        for r in rs
        if r["dataset"] in keep and r["distance_error_pct"] is not None
    ]
    return (sum(e <= 2.0 for e in errs), -float(np.mean(errs)) if errs else 0.0)


def _score(by_mode: dict[str, dict[str, Any]]) -> float:
    """What the choice maximises: the mean of the two modes' within-2 m rates (of located segments), less
    5 points per wrong direction (a wrong direction must cost more than a '?')."""
    rates = [t["within_2_m_pct"] for t in by_mode.values() if math.isfinite(t["within_2_m_pct"])]
    wrong = sum(t["direction_wrong"] for t in by_mode.values())
    return (float(np.mean(rates)) if rates else 0.0) - 5.0 * wrong


def _line(label: str, t: dict[str, Any]) -> str:
    return (
        f"{label:34} {t['segments']:>4} {t['located']:>4} {t['within_1_m']:>4} {t['within_2_m']:>4} "
        f"{t['within_2_m_pct']:>6.1f} {t['direction_wrong']:>4} {t['walks_within_2_pct']:>3}/{t['walks']:<3} "
        f"{t['max_abs_distance_error_pct']:>7.2f}"
    )


HEADER = (
    f"{'':34} {'segs':>4} {'loc':>4} {'<1m':>4} {'<2m':>4} {'%<2m':>6} {'dir-':>4} {'d<2%':>7} {'max|d|%':>7}"
)


def realdata_experiment(data: str | None, settings: LocalizerSettings | None = None) -> ExperimentResult:
    """Run every case with every candidate (or only ``settings`` when given), both modes."""
    with quiet("localizer.estimator"):
        cases = _kaist_cases(data)
        folder = ipin_folder(data)
        if folder is not None:
            cases += _ipin_cases(folder)
        datasets = sorted({c.dataset for c in cases}, key=lambda d: (d != "kaist", d))
        candidates = (
            {"as given": settings}
            if settings is not None
            else {
                name: LocalizerSettings.handheld(segment_length_m=SEGMENT_LENGTH_M).replace(**kw)
                for name, kw in CANDIDATES.items()
            }
        )
        rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
        for cname, base in candidates.items():
            for mode, s in (
                ("independent", base.replace(track=False)),
                ("tracking", base.replace(track=True)),
            ):
                rows[(cname, mode)] = [_run_case(c, s) for c in cases]
    modes = ("independent", "tracking")
    # the α refit (RefinementSettings.alpha_refit) runs after every segment is placed: it changes no start
    # or direction, only α̂ and so each walk's distance, so it is chosen (per fold, after the placement
    # candidate) by the walks' distance errors on the other datasets, among ALPHA_REFITS
    given = candidates["as given"] if settings is not None else None
    alpha_options: dict[str, dict[str, Any]] = ALPHA_REFITS
    if given is not None:  # the given settings' own refit only
        refit, in_place = given.refinement.alpha_refit.value, given.steps.in_place_steps
        kw: dict[str, Any] = {"alpha_refit": refit, "in_place_steps": in_place}
        warped = given.refinement.alpha_refit == AlphaRefit.LEGS_WARPED
        if warped:
            kw["warp_sigma"] = given.refinement.warp_sigma
        name = refit + (f" {given.refinement.warp_sigma:g}" if warped else "")
        alpha_options = {name + (", in-place steps" if in_place else ""): kw}
    by_alpha: dict[tuple[str, str], dict[str, list[dict[str, Any]]]] = {}

    def alpha_rows(cname: str, option: str) -> dict[str, list[dict[str, Any]]]:
        if (cname, option) not in by_alpha:
            base = candidates[cname]
            kw = alpha_options[option]
            if base.replace(**kw) == base:
                by_alpha[(cname, option)] = {m: rows[(cname, m)] for m in modes}
            else:
                with quiet("localizer.estimator"):
                    by_alpha[(cname, option)] = {
                        m: [_run_case(c, base.replace(track=m == "tracking", **kw)) for c in cases]
                        for m in modes
                    }
        return by_alpha[(cname, option)]

    def totals(cname: str, mode: str, keep: set[str], option: str | None = None) -> dict[str, Any]:
        got = rows[(cname, mode)] if option is None else alpha_rows(cname, option)[mode]
        return _totals([r for r in got if r["dataset"] in keep])

    def score(cname: str, keep: set[str]) -> float:
        return _score({m: totals(cname, m, keep) for m in modes})

    def alpha_choice(cname: str, keep: set[str]) -> str:
        return max(alpha_options, key=lambda o: _distance_score(alpha_rows(cname, o), keep))

    everything = set(datasets)
    in_sample = max(candidates, key=lambda c: score(c, everything))
    alpha_in = alpha_choice(in_sample, everything)
    lines = [
        "Real recordings, ~10 m segments (segment_length_m 10), profile handheld; truth: KAIST walks' ends "
        "(interpolated in step count), IPIN landmark fixes (interpolated in time)"
        + ("" if folder is not None else "; the IPIN walks are not here (../shared/data), KAIST only"),
        f"candidates: {', '.join(candidates)}; in-sample choice (best on all datasets): {in_sample}",
        f"alpha refit (chosen after the candidate, by the walks' distance errors): "
        f"{', '.join(alpha_options)}; in-sample choice: {alpha_in}",
        HEADER,
    ]
    per_dataset: list[dict[str, Any]] = []
    out_rows: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for d in datasets:
        others = everything - {d}
        chosen = max(candidates, key=lambda c: score(c, others)) if others else in_sample
        alpha_out = alpha_choice(chosen, others) if others else alpha_in
        entry: dict[str, Any] = {
            "dataset": d,
            "out_of_sample_choice": chosen,
            "in_sample_choice": in_sample,
            "out_of_sample_alpha_refit": alpha_out,
            "in_sample_alpha_refit": alpha_in,
        }
        for mode in modes:
            entry[f"{mode}_out_of_sample"] = totals(chosen, mode, {d}, alpha_out)
            entry[f"{mode}_in_sample"] = totals(in_sample, mode, {d}, alpha_in)
            lines.append(
                _line(f"{d} {mode[:5]}, out ({chosen}; {alpha_out})", entry[f"{mode}_out_of_sample"])
            )
            lines.append(_line(f"{d} {mode[:5]}, in ({in_sample}; {alpha_in})", entry[f"{mode}_in_sample"]))
        o_ind, o_trk = entry["independent_out_of_sample"], entry["tracking_out_of_sample"]
        entry["tracking_not_worse"] = o_trk["within_2_m"] >= o_ind["within_2_m"]
        per_dataset.append(entry)
        out_rows[d] = {m: [r for r in alpha_rows(chosen, alpha_out)[m] if r["dataset"] == d] for m in modes}
    for mode in modes:
        pooled = _totals([r for d in datasets for r in out_rows[d][mode]])
        lines.append(_line(f"all {mode}, out of sample", pooled))
        lines.append(
            _line(
                f"all {mode}, in sample ({in_sample}; {alpha_in})",
                totals(in_sample, mode, everything, alpha_in),
            )
        )
    worse = [e["dataset"] for e in per_dataset if not e["tracking_not_worse"]]
    lines.append(
        "targets (out of sample): >= 90 % of located starts within 2 m with tracking, >= 85 % without; "
        "tracking never worse than independent on a dataset"
        + (f" (worse on {', '.join(worse)})" if worse else " (holds)")
        + "; every direction right; each walk's distance within 2 %"
    )
    # uncalibrated magnetometers: every walk again with a hard-iron offset of 50-300 µT (seeded), localized
    # with the in-sample choice; the same within-2 m rates are the target
    uncalibrated: dict[str, dict[str, Any]] = {}
    with quiet("localizer.estimator"):
        offset_cases = _uncalibrated(cases)
        for mode in modes:
            s = candidates[in_sample].replace(track=mode == "tracking", **alpha_options[alpha_in])
            calibrated = totals(in_sample, mode, everything, alpha_in)
            t = _totals([_run_case(c, s) for c in offset_cases])
            uncalibrated[mode] = {"calibrated": calibrated, "uncalibrated": t}
            lines.append(_line(f"all {mode}, uncalibrated (+50-300 µT)", t))
    lines.append(
        "per walk (out of sample, tracking): "
        + "; ".join(_walk_text(r) for d in datasets for r in out_rows[d]["tracking"])
    )
    return ExperimentResult(
        "\n".join(lines),
        {
            "datasets": per_dataset,
            "candidates": {k: v.to_json() for k, v in candidates.items()},
            "in_sample_choice": in_sample,
            "alpha_refits": list(alpha_options),
            "in_sample_alpha_refit": alpha_in,
            "runs": {f"{c} / {m}": r for (c, m), r in rows.items()},
            "alpha_refit_runs": {
                f"{c} / {o} / {m}": r for (c, o), by in by_alpha.items() for m, r in by.items()
            },
            "ipin": str(folder) if folder is not None else None,
            "uncalibrated": uncalibrated,
        },
    )


HARD_IRON_UT = (50.0, 300.0)
"""The offsets added for the uncalibrated runs, µT (Android's uncalibrated magnetometers report 50-300)."""


def _uncalibrated(cases: list[Case], seed: int = 2023) -> list[Case]:
    """Each case's walk with a body-frame offset of random direction and a magnitude in HARD_IRON_UT (the
    walk's unit is µT), the same offset for a walk on every map."""
    import dataclasses

    rng = np.random.default_rng(seed)
    offsets: dict[str, np.ndarray] = {}
    out = []
    for c in cases:
        if c.walk_name not in offsets:
            d = rng.normal(size=3)
            offsets[c.walk_name] = d / np.linalg.norm(d) * rng.uniform(*HARD_IRON_UT)
        walk = dataclasses.replace(c.walk, mag_body=c.walk.mag_body + offsets[c.walk_name])
        out.append(dataclasses.replace(c, walk=walk))
    return out


def _walk_text(r: dict[str, Any]) -> str:
    d = r["distance_error_pct"]
    a = r["alpha_hat"]
    return (
        f"{r['walk']} on {r['map']}: {r['within_2_m']}/{r['located']}/{r['segments']}, "
        f"{'-' if d is None else f'{d:+.1f}'} %, α̂ {'-' if a is None else f'{a:.3f}'}"
    )
