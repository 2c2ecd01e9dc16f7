"""``magloc bench``: the localizer's benchmarks (:func:`localizer.bench.run_bench`) and the Xbus stream
decoder's (:func:`recorder.bench_codec.bench_decode`), measured in one run."""

from __future__ import annotations

from typing import Any


def run_bench(quick: bool = False) -> dict[str, Any]:
    from localizer.bench import run_bench as localizer_bench
    from recorder.bench_codec import bench_decode

    out = localizer_bench(quick=quick)
    codec = bench_decode(0.3 if quick else 2.0)
    out.update({f"xbus_{k}": v for k, v in codec.items()})
    return out
