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
    from . import load_survey, load_walk, session_kind

    out: dict[str, object]
    if session_kind(args.file) == "survey":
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
            text = f"{value:.6g}" if isinstance(value, float) else value  # --json keeps full precision
            print(f"{key:16s} {text}")
    return 0
