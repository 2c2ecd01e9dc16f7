"""Where the 3-D scene puts the walks' rows, their segments and every text label: plain geometry, no viser.

The rows lie in a *layout plane* with coordinates ``(x, u)`` in metres: x along the corridor (the nav
frame's x), u up the rows.  The scene draws the point ``(x, u)`` at ``(x, y0 + u, z0 + u)``: the rows climb
behind and above the corridor like a staircase, so one step of u is one step up the screen from the front
(x–z), from above (x–y) and from any view between, and a layout in which no two label boxes overlap shows
no overlapping text in those views.  Labels are billboards of a fixed size in metres (viser's ``scene``
font mode), ``em_m`` high, so their boxes are known here: :func:`label_box`.

Each walk gets a band, bottom to top: its '?' segments (x by time), its located segments on lanes (a lane
holds segments that do not overlap along x; a round trip needs two), and a header line with the walk's
name and, for the selected walk, the selected segment's caption.  A segment's label goes above its bar
where it fits (the whole text, else the segment's number alone), else it is left out: the bar still
selects the segment, and the caption names it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Anchor = Literal["bottom-center", "top-center", "bottom-left"]

EM_PER_CORRIDOR = 1.0 / 85.0
"""Label height (em) as a fraction of the corridor's length: about 12 px when the corridor spans the view."""
LINE_EM = 1.35
"""Height of a line of text, em (fonts' ascent + descent: DejaVu Sans 1.16, Liberation Sans 1.12, Segoe UI
1.33); a label's background adds 20 % of a line around the text (viser's label renderer)."""
LABEL_PAD_EM = 0.2 * LINE_EM
BOX_EM = LINE_EM + LABEL_PAD_EM
"""Height of a label's box (text and background), em."""
BAR_EM = 0.35
"""Thickness of a segment's clickable bar, em."""
GAP_EM = 0.12
"""Space between a bar and its label, and between two labels, em."""
LANE_EM = BAR_EM + 2 * GAP_EM + BOX_EM
"""Distance between two lanes that each have room for their labels, em."""
DENSE_LANE_EM = 0.55
"""Distance between lanes of a walk with more than ``MAX_LABELLED_LANES`` lanes (no room for labels)."""
MAX_LABELLED_LANES = 8
BAND_GAP_EM = 1.0
"""Space between two walks' bands, em."""
MIN_BAR_EM = 0.4
"""Shortest bar (a '?' segment of a moment), em."""
CAPTION_MIN_EM_FRACTION = 0.45
"""A caption too long for its header line is drawn smaller, down to this fraction of the em."""

# Advance widths, em, a little above DejaVu Sans' (the widest common sans-serif; Arial/Liberation Sans,
# Helvetica, Roboto and SF are narrower): what a label's text needs at most.
_NARROW = dict.fromkeys(" .,:;!|'·ilIjf", 0.40)
_WIDTH_EM: dict[str, float] = {
    **dict.fromkeys("0123456789", 0.66),
    **dict.fromkeys("abcdeghknopqsuvxyz", 0.66),
    **dict.fromkeys("rt()[]-/", 0.45),
    **dict.fromkeys("mwMW", 1.02),
    **dict.fromkeys("ABCDEFGHJKLNOPQRSTUVXYZ", 0.82),
    **_NARROW,
    "?": 0.56,
    "_": 0.52,
}
_OTHER_EM = 1.02
"""Any other character (→, ▶, γ, …)."""


def em_for_length(length_m: float) -> float:
    """The label height (em, metres) of a corridor ``length_m`` long."""
    return max(float(length_m), 1e-3) * EM_PER_CORRIDOR


def text_width_em(text: str) -> float:
    """Width of ``text`` in em, at least what a sans-serif browser font needs (one line)."""
    return float(sum(_WIDTH_EM.get(c, _OTHER_EM) for c in text))


@dataclass(frozen=True)
class RowsPlane:
    """Where the layout plane is in the scene: the point ``(x, u)`` is drawn at ``(x, y0 + u, z0 + u)``."""

    y0: float
    z0: float

    def to_scene(self, x: float, u: float) -> tuple[float, float, float]:
        """The scene point (nav frame, metres) of the layout point ``(x, u)``."""
        return (float(x), self.y0 + float(u), self.z0 + float(u))


@dataclass(frozen=True)
class Box:
    """A rectangle of the layout plane: ``x0..x1`` along the corridor, ``u0..u1`` up the rows (metres)."""

    x0: float
    x1: float
    u0: float
    u1: float

    def overlaps(self, other: Box) -> bool:
        """Whether the two boxes share more than an edge."""
        return self.x0 < other.x1 and other.x0 < self.x1 and self.u0 < other.u1 and other.u0 < self.u1

    def union(self, other: Box) -> Box:
        return Box(
            min(self.x0, other.x0), max(self.x1, other.x1), min(self.u0, other.u0), max(self.u1, other.u1)
        )


def label_size_m(text: str, em_m: float) -> tuple[float, float]:
    """(width, height) of a label's box in metres: the text plus its background's padding."""
    return (text_width_em(text) + LABEL_PAD_EM) * em_m, BOX_EM * em_m


def label_box(text: str, em_m: float, x: float, u: float, anchor: Anchor) -> Box:
    """The box a label of ``text`` covers when its anchor point is at ``(x, u)``."""
    w, h = label_size_m(text, em_m)
    x0 = x if anchor == "bottom-left" else x - w / 2
    u0 = u - h if anchor == "top-center" else u
    return Box(x0, x0 + w, u0, u0 + h)


@dataclass(frozen=True)
class Label:
    """A text at an anchor point ``(x, u)`` of the layout plane, ``em_m`` metres high."""

    text: str
    x: float
    u: float
    anchor: Anchor
    em_m: float

    @property
    def box(self) -> Box:
        return label_box(self.text, self.em_m, self.x, self.u, self.anchor)


@dataclass(frozen=True)
class SegmentSpec:
    """What the layout needs of one segment: where its bar runs (``x_start`` → ``x_end``, metres; a '?'
    segment's x comes from its time) and its label, whole and short."""

    index: int
    located: bool
    x_start: float
    x_end: float
    text: str
    short: str


@dataclass(frozen=True)
class WalkSpec:
    name: str
    segments: Sequence[SegmentSpec]


@dataclass(frozen=True)
class SegmentPlace:
    """A segment's bar (``x_start`` → ``x_end`` at height ``u``) and its label, if one fits."""

    walk: int
    index: int
    located: bool
    x_start: float
    x_end: float
    u: float
    label: Label | None

    def bar(self, em_m: float) -> Box:
        lo, hi = sorted((self.x_start, self.x_end))
        return Box(lo, hi, self.u - BAR_EM * em_m / 2, self.u + BAR_EM * em_m / 2)


@dataclass(frozen=True)
class Band:
    """One walk's rows: ``u0..u1``; its header line starts at ``header_u`` and holds ``name``."""

    walk: int
    u0: float
    u1: float
    header_u: float
    lanes: int
    name: Label


@dataclass
class RowsLayout:
    """Every walk's band, every segment's bar and the labels that fit (see the module's docstring)."""

    length_m: float
    em_m: float
    bands: list[Band] = field(default_factory=list)
    segments: list[SegmentPlace] = field(default_factory=list)

    def labels(self) -> list[Label]:
        """Every label drawn: the walks' names and the segments' labels that fit."""
        out = [b.name for b in self.bands]
        out += [s.label for s in self.segments if s.label is not None]
        return out

    @property
    def hidden(self) -> int:
        """Segments drawn without a label (no room)."""
        return sum(1 for s in self.segments if s.label is None)

    def place(self, walk: int, index: int) -> SegmentPlace | None:
        for s in self.segments:
            if s.walk == walk and s.index == index:
                return s
        return None

    def caption(self, walk: int, index: int, text: str) -> Label | None:
        """The selected segment's caption: on its walk's header line, right of the name, as near above the
        segment as the line allows, smaller when it is too long for the line."""
        band = next((b for b in self.bands if b.walk == walk), None)
        seg = self.place(walk, index)
        if band is None or seg is None:
            return None
        lo = band.name.box.x1 + GAP_EM * self.em_m
        hi = max(self.length_m, lo + self.em_m)
        width, _ = label_size_m(text, self.em_m)
        em = self.em_m * min(1.0, (hi - lo) / width)
        em = max(em, CAPTION_MIN_EM_FRACTION * self.em_m)
        width, _ = label_size_m(text, em)
        mid = 0.5 * (seg.x_start + seg.x_end)
        x = min(max(mid, lo + width / 2), max(hi - width / 2, lo + width / 2))
        return Label(text, x, band.header_u, "bottom-center", em)

    def extent(self) -> Box:
        """The layout plane's bounding box: bars, labels, and a header line as long as the corridor."""
        box = Box(0.0, self.length_m, 0.0, 0.0)
        for b in self.bands:
            box = box.union(Box(0.0, self.length_m, b.u0, b.u1)).union(b.name.box)
        for s in self.segments:
            box = box.union(s.bar(self.em_m))
            if s.label is not None:
                box = box.union(s.label.box)
        return box


class _Placer:
    """Boxes already taken; a label goes where it overlaps none of them."""

    def __init__(self, gap_m: float) -> None:
        self.gap = gap_m
        self._boxes = np.zeros((0, 4))

    def add(self, box: Box) -> None:
        self._boxes = np.vstack([self._boxes, [box.x0, box.x1, box.u0, box.u1]])

    def free(self, box: Box) -> bool:
        b, g = self._boxes, self.gap
        hit = (
            (box.x0 < b[:, 1] + g) & (b[:, 0] < box.x1 + g) & (box.u0 < b[:, 3] + g) & (b[:, 2] < box.u1 + g)
        )
        return not bool(hit.any())


def _lanes(segments: Sequence[SegmentSpec], tolerance_m: float) -> list[int]:
    """Lane of each segment (in order): the lowest lane whose bars it does not overlap by more than
    ``tolerance_m`` (the next segment of a leg starts where the previous ended)."""
    lanes: list[list[tuple[float, float]]] = []
    out = []
    for s in segments:
        lo, hi = sorted((s.x_start, s.x_end))
        for k, taken in enumerate(lanes):
            if all(min(hi, b) - max(lo, a) <= tolerance_m for a, b in taken):
                taken.append((lo, hi))
                out.append(k)
                break
        else:
            lanes.append([(lo, hi)])
            out.append(len(lanes) - 1)
    return out


def _inside(label: Label, length_m: float) -> Label:
    """``label`` moved along x so that it stays over the corridor (when it is not longer than it)."""
    box = label.box
    if box.x1 - box.x0 >= length_m:
        return label
    shift = max(0.0, -box.x0) - max(0.0, box.x1 - length_m)
    return Label(label.text, label.x + shift, label.u, label.anchor, label.em_m) if shift else label


def layout_rows(walks: Sequence[WalkSpec], length_m: float, em_m: float | None = None) -> RowsLayout:
    """Lay out the bands of ``walks`` (bottom to top in that order) over a corridor ``length_m`` long."""
    em = em_for_length(length_m) if em_m is None else float(em_m)
    out = RowsLayout(length_m=float(length_m), em_m=em)
    placer = _Placer(GAP_EM * em / 2)
    pending: list[tuple[int, SegmentSpec, float, bool]] = []  # (place index, spec, anchor u, below the bar)
    u = 0.0
    for wi, walk in enumerate(walks):
        u0 = u
        located = [s for s in walk.segments if s.located]
        unknown = [s for s in walk.segments if not s.located]
        u_unknown = u + BOX_EM * em + GAP_EM * em + BAR_EM * em / 2 if unknown else None
        u_lane0 = (
            (u_unknown + BAR_EM * em + 2 * GAP_EM * em) if u_unknown is not None else u + BAR_EM * em / 2
        )
        lane_of = dict(zip((s.index for s in located), _lanes(located, 0.5 * em), strict=True))
        n_lanes = max(lane_of.values(), default=-1) + 1
        pitch = (LANE_EM if n_lanes <= MAX_LABELLED_LANES else DENSE_LANE_EM) * em
        for s in walk.segments:
            if s.located:
                su = u_lane0 + lane_of[s.index] * pitch
                label_u, below = su + (BAR_EM / 2 + GAP_EM) * em, False
            else:
                assert u_unknown is not None
                su = u_unknown
                label_u, below = su - (BAR_EM / 2 + GAP_EM) * em, True
            x0, x1 = s.x_start, s.x_end
            if abs(x1 - x0) < MIN_BAR_EM * em:
                mid = 0.5 * (x0 + x1)
                x0, x1 = mid - MIN_BAR_EM * em / 2, mid + MIN_BAR_EM * em / 2
            place = SegmentPlace(wi, s.index, s.located, x0, x1, su, None)
            out.segments.append(place)
            placer.add(place.bar(em))
            pending.append((len(out.segments) - 1, s, label_u, below))
        top_lane = u_lane0 + max(n_lanes - 1, 0) * pitch if n_lanes else (u_unknown or u)
        header_u = top_lane + (BAR_EM / 2 + 2 * GAP_EM) * em + (BOX_EM * em if n_lanes else 0.0)
        name = Label(walk.name, 0.0, header_u, "bottom-left", em)
        u1 = header_u + BOX_EM * em
        placer.add(Box(-math.inf, math.inf, header_u, u1))  # the header line: the name and the caption
        out.bands.append(Band(wi, u0, u1, header_u, n_lanes, name))
        u = u1 + BAND_GAP_EM * em
    # labels: whole texts first (in time order, walk by walk), then the numbers alone where those did not fit
    for attempt in ("text", "short"):
        for i, spec, label_u, below in pending:
            place = out.segments[i]
            if place.label is not None:
                continue
            text = spec.text if attempt == "text" else spec.short
            if attempt == "short" and text == spec.text:
                continue
            label = _inside(
                Label(text, 0.5 * (place.x_start + place.x_end), label_u,
                      "top-center" if below else "bottom-center", em),
                length_m,
            )  # fmt: skip
            if placer.free(label.box):
                placer.add(label.box)
                out.segments[i] = SegmentPlace(
                    place.walk, place.index, place.located, place.x_start, place.x_end, place.u, label
                )
    return out


def cell_label_step(n_cells: int, cell_length_m: float, em_m: float) -> int:
    """Every how many cells the floor is numbered: the documented rhythm (every cell up to 15 cells, every
    5th up to 80, every 10th beyond), widened to a 1-2-5 step wherever the numbers would touch."""
    every = 1 if n_cells <= 15 else 5 if n_cells <= 80 else 10
    need = _cell_label_spacing_m(n_cells, em_m)
    steps = (every, *(m * 10**k for k in range(12) for m in (1, 2, 5) if m * 10**k > every))
    return next(s for s in steps if s * cell_length_m >= need)


def _cell_label_spacing_m(n_cells: int, em_m: float) -> float:
    """How far apart two floor numbers' anchors must be: the widest number's box and a gap."""
    widest, _ = label_size_m(str(max(n_cells, 1)), em_m)
    return widest + GAP_EM * em_m


def cell_label_numbers(n_cells: int, cell_length_m: float, em_m: float) -> list[int]:
    """The cells numbered on the floor: cell 1 and every ``cell_label_step``-th cell (the first of those
    left out when it would touch cell 1's number)."""
    every = cell_label_step(n_cells, cell_length_m, em_m)
    multiples = [m for m in range(every, n_cells + 1, every) if m != 1]
    if multiples and (multiples[0] - 1) * cell_length_m < _cell_label_spacing_m(n_cells, em_m):
        multiples = multiples[1:]
    return [1, *multiples]
