"""magloc's joins (not in the paper): a doubtful, rejected or short segment matched again joined to its
straight neighbour, since a longer stretch of field is more distinctive (``join_doubtful_g``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .placement import Context, Placement, Prior, corridor_of, place, run_search
from .search import Match, Signature
from .segments import Cut, Segment, span


def with_joins(ctx: Context, seg: Segment, bz: np.ndarray, prior: Prior | None) -> Placement:
    """:func:`~localizer.placement.place`, then — with ``join_doubtful_g`` set — a doubtful, rejected or
    short segment matched again joined to its neighbour (:func:`joined`)."""
    s = ctx.settings
    placed = place(ctx, seg, bz, prior)
    if s.refinement.join_doubtful_g is None:
        return placed
    match = placed.match
    short = (
        seg.peak_sum < s.refinement.join_short_fraction * s.resolved_gamma3()
    )  # too short alone may still join
    if short or match is None or placed.reason is not None or match.g > s.refinement.join_doubtful_g:
        doubted = None if short or placed.reason is not None else match
        join = joined(ctx, seg, bz, doubted, prior)
        if join is not None:
            return replace(
                placed, match=join.match, method=join.method, reason=None, joined_to=join.joined_to
            )
    return placed


def joined(
    ctx: Context, seg: Segment, bz: np.ndarray, match: Match | None, prior: Prior | None
) -> Placement | None:
    """A doubtful or short segment matched again joined to its straight neighbour — the next segment
    when the walk goes on straight after it, else the previous one.  The segment's own placement is read
    off the joined fix: it starts where the join starts (or ends where the join ends), at the joined
    fix's α and direction.  Returns the placement when the joined fix is located and, for a doubtful
    one, more confident than ``match``; else None."""
    s = ctx.settings
    k = seg.index - 1
    segs = ctx.prep.segments
    steps = ctx.prep.steps
    if seg.cut_reason == Cut.LENGTH and k + 1 < len(segs):
        nb, forward = segs[k + 1], True
        union = span(steps, seg, nb)
    elif k > 0 and segs[k - 1].cut_reason == Cut.LENGTH:
        nb, forward = segs[k - 1], False
        union = span(steps, nb, seg)
    else:
        return None
    if not forward and prior is not None:  # the join starts where the previous segment did
        prev = ctx.results[k - 1]
        prior = Prior(prev.start_m, s.tracking.track_sigma_m) if prev.start_m is not None else None
    joint = place(ctx, union, bz, prior)
    fix = joint.match
    if fix is None or joint.reason is not None or (match is not None and fix.g >= match.g):
        return None
    start = fix.start_m if forward else fix.end_m - fix.direction.sign * seg.length_m(fix.alpha)
    corridor = corridor_of(ctx.sig, fix)
    if corridor is not None and ctx.sig.graph is not None:  # a floor: dead reckoning stays on the corridor
        offset = float(ctx.sig.graph.offset_m[corridor])
        start = offset + min(max(start - offset, 0.0), float(ctx.sig.graph.length_m[corridor]))
    near = Prior(start, 0.25, corridor=corridor)  # on the joined fix's corridor
    own = run_search(ctx.sig, ctx.prep, seg, np.array([fix.alpha]), bz, s, (fix.direction,), near)
    if own is not None and abs(own.start_m - start) > s.tracking.track_sigma_m:
        own = None  # its few points fit anywhere (the prior is as weak as their fit is loose): read it off
    if own is None:  # a single point: nothing to fit, so the joined fix's point at its place stands for it
        own = _one_point(ctx.sig, fix, start, seg.length_m(fix.alpha), 0 if forward else -1)
    # its own points place it; α, C and h are the joined fix's (far better determined over the join)
    own = replace(own, g=fix.g, f1=fix.f1, f2=fix.f2, C=fix.C, h=fix.h)
    return Placement(own, joint.method, None, joint.n_points, joined_to=nb.index)


def _one_point(sig: Signature, joint: Match, start_m: float, length_m: float, i: int) -> Match:
    """The placement of a one-point segment read off a joined fix: its point is the join's point ``i``
    (first or last in walking order); α, C, h, f̄ and g are the join's."""
    k = int(round((start_m / sig.cell_length_m - 0.5) * sig.subcell + sig.lead))
    return replace(
        joint,
        first_index=k,
        start_m=start_m,
        end_m=start_m + joint.direction.sign * length_m,
        n_points=1,
        y_body=joint.y_body[[i]],
        z_nav=joint.z_nav[[i]],
    )
