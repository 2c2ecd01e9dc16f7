"""Corridor centre lines as GeoJSON: read and write the lines a floor is laid along.

The file is a GeoJSON ``FeatureCollection`` whose every feature is a ``LineString`` with a ``name``
property (unique, non-empty)::

    {"type": "FeatureCollection",
     "features": [{"type": "Feature",
                   "properties": {"name": "north"},
                   "geometry": {"type": "LineString", "coordinates": [[0, 0], [40, 0]]}}]}

Coordinates are **metres in the survey grid's own x, y** (the positions of the survey CSV), not WGS 84
longitude/latitude as RFC 7946 would have it: a floor plan has no place on the globe.  Each line's first
vertex is where its corridor's cell 1 starts.  Anything else (not JSON, another geometry, a position with
other than two numbers, a line of fewer than two distinct points, a missing or repeated name) is one
:class:`~sessions.errors.SessionError` line naming the feature.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SessionError
from .floor import Floor
from .safe_open import regular_file

MAX_BYTES = 50_000_000
"""A corridor file larger than this is not a floor plan (refused before reading)."""


@dataclass(frozen=True, eq=False)
class CorridorLine:
    """One corridor's centre line.

    Attributes
    ----------
    name : str
        The corridor's name (the feature's ``name`` property).
    xy : ndarray, shape (K >= 2, 2)
        Vertices in metres (the grid's x, y); cells run from the first.
    properties : dict
        The feature's other properties, kept as read (written back by :func:`write_corridor_lines`).
    """

    name: str
    xy: np.ndarray
    properties: dict[str, object]

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.xy, axis=0), axis=1).sum())


def _feature_label(k: int, name: object) -> str:
    return f"feature {k + 1}" + (f" ({name!r})" if isinstance(name, str) and name else "")


def _position(source: object, label: str, i: int, value: object) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        got = f"{len(value)} values" if isinstance(value, list) else type(value).__name__
        raise SessionError(source, f"{label}: position {i + 1} must be [x, y] in metres, got {got}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SessionError(
                source, f"{label}: position {i + 1} has a non-numeric or non-finite value {v!r}"
            )
        out.append(float(v))
    return out[0], out[1]


def parse_corridor_lines(document: object, source: str | os.PathLike[str] = "") -> list[CorridorLine]:
    """Corridor lines from an already decoded GeoJSON document (see the module docstring)."""
    where: object = Path(source) if source else ""
    if not isinstance(document, dict) or document.get("type") != "FeatureCollection":
        kind = document.get("type") if isinstance(document, dict) else type(document).__name__
        raise SessionError(where, f"expected a GeoJSON FeatureCollection of LineStrings, got {kind!r}")
    features = document.get("features")
    if not isinstance(features, list) or not features:
        raise SessionError(where, "the FeatureCollection has no features (one LineString per corridor)")
    lines: list[CorridorLine] = []
    seen: dict[str, int] = {}
    for k, feature in enumerate(features):
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            raise SessionError(where, f"feature {k + 1} is not a GeoJSON Feature")
        props = feature.get("properties")
        props = props if isinstance(props, dict) else {}
        name = props.get("name")
        label = _feature_label(k, name)
        if not isinstance(name, str) or not name.strip():
            raise SessionError(where, f'{label} has no "name" property (each corridor needs a unique name)')
        name = name.strip()
        if name in seen:
            raise SessionError(where, f"{label}: the name {name!r} is used by feature {seen[name] + 1} too")
        seen[name] = k
        geometry = feature.get("geometry")
        gtype = geometry.get("type") if isinstance(geometry, dict) else None
        if gtype != "LineString":
            raise SessionError(
                where, f"{label}: geometry must be a LineString, got {gtype if gtype else 'none'}"
            )
        assert isinstance(geometry, dict)  # a LineString's geometry, checked just above
        coords = geometry.get("coordinates")
        if not isinstance(coords, list):
            raise SessionError(where, f"{label}: LineString coordinates must be a list of [x, y]")
        xy = np.array([_position(where, label, i, c) for i, c in enumerate(coords)], dtype=np.float64)
        if xy.shape[0] < 2:
            raise SessionError(where, f"{label}: a corridor line needs at least 2 points, got {xy.shape[0]}")
        step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        if np.any(step <= 0):
            i = int(np.flatnonzero(step <= 0)[0])
            raise SessionError(where, f"{label}: position {i + 2} repeats position {i + 1}")
        rest = {key: value for key, value in props.items() if key != "name"}
        lines.append(CorridorLine(name=name, xy=xy, properties=rest))
    return lines


def read_corridor_lines(path: str | os.PathLike[str]) -> list[CorridorLine]:
    """Read corridor lines from a GeoJSON file (see the module docstring)."""
    source = regular_file(path)
    size = source.stat().st_size
    if size > MAX_BYTES:
        raise SessionError(source, f"is {size} bytes; a corridor file is at most {MAX_BYTES}")
    try:
        text = source.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SessionError(source, "is not UTF-8 text (expected GeoJSON)") from None
    except OSError as exc:
        raise SessionError(source, f"cannot be read: {exc.strerror or exc}") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SessionError(
            source, f"is not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    except RecursionError:
        raise SessionError(source, "is not usable JSON (nested too deeply)") from None
    return parse_corridor_lines(document, source)


def corridor_lines_document(lines: Sequence[CorridorLine]) -> dict[str, object]:
    """The GeoJSON FeatureCollection of ``lines``."""
    return {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": line.name, **line.properties},
                "geometry": {
                    "type": "LineString",
                    "coordinates": [[round(float(x), 6), round(float(y), 6)] for x, y in line.xy],
                },
            }
            for line in lines
        ],
    }


def floor_corridor_lines(floor: Floor) -> list[CorridorLine]:
    """A floor's corridor lines (its polylines, floor metres)."""
    return [CorridorLine(name=c.name, xy=c.polyline_xy, properties={}) for c in floor.corridors]


def write_corridor_lines(lines: Sequence[CorridorLine], path: str | os.PathLike[str]) -> Path:
    """Write ``lines`` as GeoJSON to ``path`` (readable back by :func:`read_corridor_lines`)."""
    target = Path(path)
    features = corridor_lines_document(lines)["features"]
    assert isinstance(features, list)
    body = ",\n".join(" " + json.dumps(f, ensure_ascii=False) for f in features)
    text = '{"type": "FeatureCollection", "features": [\n' + body + "\n]}\n"
    try:
        target.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise SessionError(target, f"cannot be written: {exc.strerror or exc}") from None
    return target


__all__ = [
    "CorridorLine",
    "corridor_lines_document",
    "floor_corridor_lines",
    "parse_corridor_lines",
    "read_corridor_lines",
    "write_corridor_lines",
]
