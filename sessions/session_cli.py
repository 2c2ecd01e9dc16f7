"""``magloc session info FILE``: what a session file holds, in one screen."""

from __future__ import annotations

import argparse

import numpy as np

from .cli_values import add_json, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("session", help="inspect session files (surveys and walks)")
    ssub = p.add_subparsers(dest="session_command", metavar="ACTION", required=True)
    info = ssub.add_parser("info", help="summarise a survey or walk file (HDF5 or MCAP)")
    info.add_argument("file", help="a survey or walk file")
    add_json(info)
    info.set_defaults(func=_info)
    check = ssub.add_parser(
        "check",
        help="verify a survey or walk file end to end (checksums, every record) and say what is damaged",
    )
    check.add_argument("file", help="a survey or walk file (HDF5 or MCAP)")
    check.set_defaults(func=_check)


def _check(args: argparse.Namespace) -> int:
    from .check import check_session
    from .errors import SessionError

    report = check_session(args.file)
    print("\n".join(report.lines()), flush=True)
    if not report.ok:
        raise SessionError(args.file, "damaged: " + "; ".join(report.problems))
    return 0


def _info(args: argparse.Namespace) -> int:
    from . import load_floor, load_survey, load_walk, session_kind

    out: dict[str, object]
    if session_kind(args.file) == "survey" and len((floor := load_floor(args.file)).corridors) > 1:
        norms = np.linalg.norm(np.vstack([c.signature_floor for c in floor.corridors]), axis=1)
        finite = norms[np.isfinite(norms)]
        out = {
            "kind": "floor survey",
            "floor": floor.name,
            "corridors": [
                {
                    "name": c.name,
                    "n_cells": c.n_cells,
                    "line_length_m": c.line_length_m,
                    "missing_cells": [int(i) + 1 for i in np.flatnonzero(c.count <= 0)],
                }
                for c in floor.corridors
            ],
            "junctions": [
                {
                    "xy": list(j.xy),
                    "corridors": [{"name": floor.corridors[c].name, "at_m": s} for c, s in j.members],
                }
                for j in floor.junctions
            ],
            "n_cells": floor.n_cells,
            "cell_length_m": floor.cell_length_m,
            "length_m": floor.length_m,
            "unit": floor.unit,
            "device": floor.device,
            "created": floor.created,
            "field_norm_min": float(finite.min()) if finite.size else None,
            "field_norm_max": float(finite.max()) if finite.size else None,
        }
    elif session_kind(args.file) == "survey":
        survey = load_survey(args.file)
        norms = np.linalg.norm(survey.signature_nav, axis=1)
        finite = norms[np.isfinite(norms)]
        out = {
            "kind": "survey",
            "corridor": survey.corridor,
            "n_cells": survey.n_cells,
            "cell_length_m": survey.cell_length_m,
            "length_m": survey.length_m,
            "unit": survey.unit,
            "device": survey.device,
            "created": survey.created,
            "missing_cells": survey.missing_cells,
            "field_norm_min": float(finite.min()) if finite.size else None,
            "field_norm_max": float(finite.max()) if finite.size else None,
        }
    else:
        walk = load_walk(args.file)
        out = {
            "kind": "walk",
            "samples": walk.n_samples,
            "duration_s": walk.duration_s,
            "sample_rate_hz": walk.sample_rate_hz,
            "mag_unit": walk.mag_unit,
            "gyroscope": walk.gyr_body is not None,
            "packet_gaps": int(walk.gaps.shape[0]),
            "packets_missing": int(walk.gaps[:, 1].sum()) if walk.gaps.size else 0,
            "labels": walk.labels,
            "device": walk.device,
            "truth": walk.truth.kind if walk.truth is not None else None,
        }
    if args.json:
        print_json(out)
    else:
        for key, value in out.items():
            if key == "corridors" and isinstance(value, list):
                for c in value:
                    gaps = f", missing cells {c['missing_cells']}" if c["missing_cells"] else ""
                    line = f"{c['name']}: {c['n_cells']} cells, line {c['line_length_m']:.6g} m{gaps}"
                    print(f"{'corridor':16s} {line}")
                continue
            if key == "junctions" and isinstance(value, list):
                for j in value:
                    on = ", ".join(f"{m['name']} at {m['at_m']:.6g} m" for m in j["corridors"])
                    print(f"{'junction':16s} ({j['xy'][0]:.6g}, {j['xy'][1]:.6g}): {on}")
                continue
            text = f"{value:.6g}" if isinstance(value, float) else value  # --json keeps full precision
            print(f"{key:16s} {text}")
    return 0
