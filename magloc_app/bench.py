"""``magloc bench``: the localizer's benchmarks (:func:`localizer.bench.run_bench`), the Xbus stream
decoder's (:func:`recorder.bench_codec.bench_decode`), measured in one run."""

from __future__ import annotations

from typing import Any


def run_bench(quick: bool = False) -> dict[str, Any]:
    from localizer.bench import run_bench as localizer_bench
    from recorder.bench_codec import bench_decode

    out = localizer_bench(quick=quick)
    codec = bench_decode(0.3 if quick else 2.0)
    out.update({f"xbus_{k}": v for k, v in codec.items()})
    out.update(_floor_scene(10 if quick else 50, 50 if quick else 200))
    return out


def _floor_scene(n_corridors: int, n_cells: int) -> dict[str, float]:
    """The viewer's floor scene (:mod:`viewer.floor_bench`): nodes and build time for a grid floor."""
    import contextlib
    import io

    from viewer.floor_bench import grid_floor, scene_cost

    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner is not a figure
        cost = scene_cost(grid_floor(n_corridors, n_cells))
    key = f"viewer_floor_{cost.corridors}x{n_cells}"
    return {
        f"{key}_geometry_nodes": float(cost.geometry_nodes),
        f"{key}_label_nodes": float(cost.label_nodes),
        f"{key}_build_s": cost.build_s,
    }
