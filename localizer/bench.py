"""The localizer's benchmarks: throughput of the segment search, memory on a huge corridor, a 1-hour walk —
each beside a straightforward baseline measured in the same run (``magloc bench``, with the Xbus
decoder's from :mod:`magloc_app.bench`)."""

from __future__ import annotations

import functools
import time
import tracemalloc
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from .search import floor_signature, prepare_signature, search
from .settings import LocalizerSettings


def _smooth_signature(n_cells: int, rng: np.random.Generator) -> np.ndarray:
    base = np.array([0.35, 0.15, -0.5])
    noise = rng.normal(0.0, 0.08, size=(n_cells + 8, 3))
    kernel = np.exp(-0.5 * (np.arange(-4, 5) / 1.5) ** 2)
    kernel /= kernel.sum()
    smooth = np.stack([np.convolve(noise[:, i], kernel, mode="valid") for i in range(3)], axis=1)
    return base + smooth[:n_cells] * 2.5


def _segment_points(
    z: np.ndarray,
    start: int,
    alphas: np.ndarray,
    alpha_true: float,
    rng: np.random.Generator,
    n_true: int = 15,
) -> list[np.ndarray]:
    """The same walked stretch resampled for each α (a stand-in for the resampling of Fig. 6)."""
    C = Rotation.from_euler("zyx", [40, 5, -3], degrees=True).as_matrix()
    h = np.array([0.1, -0.3, 0.2])
    x_true = np.arange(n_true, dtype=float)
    ys = []
    for a in alphas:
        n = int(np.floor((n_true - 1) * a / alpha_true)) + 1
        x = start + np.arange(n) * alpha_true / a
        zi = np.stack([np.interp(x, np.arange(len(z)), z[:, i]) for i in range(3)], axis=1)
        ys.append(zi @ C.T + h + rng.normal(0, 0.005, size=zi.shape))
    del x_true
    return ys


def bench_search(seconds: float = 1.0) -> dict[str, float]:
    """Candidates per second of :func:`localizer.search.search` on the paper's grid (11 α × 60 cells × 2
    directions, segments of ~15 points), and of a per-candidate ``Rotation.align_vectors`` loop."""
    rng = np.random.default_rng(7)
    settings = LocalizerSettings.paper()
    z = _smooth_signature(60, rng)
    sig = prepare_signature(z, 1.495, 1)
    alphas = np.array(settings.alpha_grid())
    ys = _segment_points(z, 20, alphas, 0.042, rng)
    bz = Rotation.from_euler("zyx", [40, 5, -3], degrees=True).as_matrix() @ np.array([0.0, 0.0, 1.0])
    n_cand = sum(2 * (60 - len(y) + 1) for y in ys)
    search(sig, ys, alphas, bz, settings.matching)  # warm-up
    reps = 0
    t0 = time.perf_counter()
    while True:
        search(sig, ys, alphas, bz, settings.matching)
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            break
    fast = reps * n_cand / dt

    # Baseline: one align_vectors call per candidate, on centred points, as the obvious implementation.
    done = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds / 2:
        for y in ys:
            n = len(y)
            for direction in (1, -1):
                yy = y if direction == 1 else y[::-1]
                yc = yy - yy.mean(axis=0)
                for m in range(60 - n + 1):
                    zz = z[m : m + n]
                    zc = zz - zz.mean(axis=0)
                    rot, _ = Rotation.align_vectors(yc, zc)
                    float(np.mean(np.sum((yc - rot.apply(zc)) ** 2, axis=1)))
                    done += 1
    slow = done / (time.perf_counter() - t0)
    full_grid_ms = 1000.0 * n_cand / fast
    return {
        "candidates_per_s": fast,
        "align_vectors_candidates_per_s": slow,
        "ratio": fast / slow,
        "paper_grid_candidates": float(n_cand),
        "paper_grid_ms": full_grid_ms,
    }


def bench_long_corridor(n_cells: int = 20_000, n_alpha: int = 41) -> dict[str, float]:
    """One segment searched over a 20 000-cell corridor × 41 α values × 2 directions: time and peak
    memory allocated by numpy during the search (tracemalloc)."""
    rng = np.random.default_rng(11)
    z = _smooth_signature(n_cells, rng)
    sig = prepare_signature(z, 1.0, 1)
    settings = LocalizerSettings.paper(alpha_min=0.03, alpha_max=0.07, alpha_step=0.001)
    alphas = np.array(settings.alpha_grid()[:n_alpha])
    ys = _segment_points(z, n_cells // 2, alphas, 0.045, rng)
    bz = Rotation.from_euler("zyx", [40, 5, -3], degrees=True).as_matrix() @ np.array([0.0, 0.0, 1.0])
    tracemalloc.start()
    t0 = time.perf_counter()
    m = search(sig, ys, alphas, bz, settings.matching)
    dt = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    n_cand = sum(2 * (n_cells - len(y) + 1) for y in ys)
    found = m is not None and abs(m.first_index - n_cells // 2) <= 1
    return {
        "long_corridor_cells": float(n_cells),
        "long_corridor_alphas": float(len(alphas)),
        "long_corridor_s": dt,
        "long_corridor_peak_mb": peak / 1e6,
        "long_corridor_candidates_per_s": n_cand / dt,
        "long_corridor_found": float(found),
    }


def bench_hour_walk(duration_s: float = 3600.0) -> dict[str, float]:
    """Simulate a walk of ``duration_s`` (round trips on a 60-cell corridor) and time its localization."""
    from sessions import synthetic

    from .estimator import localize

    field = synthetic.make_corridor(60 * 1.495, seed=3)
    survey = synthetic.simulate_survey(field, n_cells=60, cell_length_m=1.495, samples=200, seed=3)
    person = synthetic.paper_persons(3)[0]
    leg_s = 89.7 / (person.step_length_m * person.cadence_hz) + 3.0
    legs = max(1, int(round(duration_s / leg_s)))
    route = [(1, 60) if i % 2 == 0 else (60, 1) for i in range(legs)]
    t0 = time.perf_counter()
    walk = synthetic.simulate_walk(field, person, route=route, cell_length_m=1.495, seed=4)
    sim_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    loc = localize(survey, walk, LocalizerSettings.belt())
    dt = time.perf_counter() - t0
    t0 = time.perf_counter()  # tracking (each segment also matched without the prior) and joins
    localize(survey, walk, LocalizerSettings.belt(track=True, join_doubtful_g=1.1))
    dt_tracked = time.perf_counter() - t0
    return {
        "hour_walk_duration_s": walk.duration_s,
        "hour_walk_segments": float(len(loc.segments)),
        "hour_walk_s": dt,
        "hour_walk_tracked_joined_s": dt_tracked,
        "hour_walk_simulate_s": sim_s,
    }


def _batched_svd_search(z: np.ndarray, part: np.ndarray, ys: list[np.ndarray]) -> float:
    """The plain batched-numpy search the issue measures against: every window's centred points gathered,
    S by one einsum, one ``np.linalg.svd`` per candidate over the stacked 3×3 matrices (Lemma 1), the
    windows across a corridor's end left out.  Returns the least cost."""
    best = np.inf
    for y in ys:
        n = len(y)
        W = np.lib.stride_tricks.sliding_window_view(z, (n, 3))[:, 0]  # (P, n, 3)
        inside = part[: len(W)] == part[n - 1 :]
        Wc = W - W.mean(axis=1, keepdims=True)
        e_z = np.einsum("pni,pni->p", Wc, Wc) / n
        for yy in (y, y[::-1]):
            yc = yy - yy.mean(axis=0)
            S = np.einsum("ni,pnj->pij", yc, Wc) / n
            U, sv, Vt = np.linalg.svd(S)
            d = np.sign(np.linalg.det(U @ Vt))
            cost = (yc * yc).sum() / n + e_z - 2.0 * (sv[:, 0] + sv[:, 1] + d * sv[:, 2])
            best = min(best, float(np.min(np.where(inside, cost, np.inf))))
    return best


def _floor_world(n_corridors: int, n_cells: int, rng: np.random.Generator) -> tuple[Any, list[np.ndarray]]:
    zs = [_smooth_signature(n_cells, rng) for _ in range(n_corridors)]
    sig = floor_signature(zs, 1.495, 1, 0.5, tuple(() for _ in range(n_corridors)))
    return sig, zs


def _fastest(call: Any, seconds: float, min_calls: int = 1) -> float:
    """The shortest of repeated calls of ``call`` over about ``seconds`` (at least ``min_calls``), s."""
    best, start, calls = np.inf, time.perf_counter(), 0
    while calls < min_calls or time.perf_counter() - start < seconds:
        t0 = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - t0)
        calls += 1
    return float(best)


def _fastest_interleaved(fast: Any, slow: Any, seconds: float, rounds: int = 5) -> tuple[float, float]:
    """The shortest call of each of two functions (s), their calls interleaved over ``rounds`` rounds —
    one call of ``slow``, then ``fast`` for about as long — so that both meet the same spells of the
    machine's other work rather than one side alone (on this shared machine the ratio still moves by
    about a third between runs with the numpy closed form: 18-27x for the 50 x 200 floor in three runs,
    2026-12-17; 32.8-34.4x with the compiled one, 2026-12-24)."""
    fast_s = slow_s = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        slow()
        took = time.perf_counter() - t0
        slow_s = min(slow_s, took)
        fast_s = min(fast_s, _fastest(fast, max(took, seconds / rounds)))
    return float(fast_s), float(slow_s)


def bench_floor_search(
    seconds: float = 1.0, sizes: tuple[tuple[int, int], ...] = ((6, 70), (50, 200))
) -> dict:
    """One segment (11 α × 2 directions, ~15 points) searched on floors of ``n_corridors × n_cells`` in one
    batch, against :func:`_batched_svd_search` in the same run: candidates per second of both (each from
    its fastest call), their ratio, and the time per segment for each size (its growth with the floor's
    total length)."""
    out: dict[str, float] = {}
    settings = LocalizerSettings.paper()
    alphas = np.array(settings.alpha_grid())
    bz = Rotation.from_euler("zyx", [40, 5, -3], degrees=True).as_matrix() @ np.array([0.0, 0.0, 1.0])
    for n_c, n_cells in sizes:
        rng = np.random.default_rng(13)
        sig, zs = _floor_world(n_c, n_cells, rng)
        ys = _segment_points(zs[n_c // 3], n_cells // 4, alphas, 0.042, rng)
        n_cand = sum(2 * (sig.z_nav.shape[0] - len(y) + 1) for y in ys)
        m = search(sig, ys, alphas, bz, settings.matching)  # warm-up (and the windows' cache)
        found = m is not None and int(sig.part[m.first_index]) == n_c // 3  # type: ignore[index]
        # each side's fastest call of several (the least disturbed by the machine's other work)
        part = sig.part
        assert part is not None
        fast_s, slow_s = _fastest_interleaved(
            functools.partial(search, sig, ys, alphas, bz, settings.matching),
            functools.partial(_batched_svd_search, sig.z_nav, part, ys),
            seconds,
        )
        key = f"floor_{n_c}x{n_cells}"
        out[f"{key}_cells"] = float(n_c * n_cells)
        out[f"{key}_segment_ms"] = 1000.0 * fast_s
        out[f"{key}_candidates_per_s"] = n_cand / fast_s
        out[f"{key}_batched_svd_candidates_per_s"] = n_cand / slow_s
        out[f"{key}_ratio"] = slow_s / fast_s
        out[f"{key}_found"] = float(found)
        out[f"{key}_ms_per_1000_cells"] = 1000.0 * fast_s / (n_c * n_cells / 1000.0)
    return out


def run_bench(quick: bool = False) -> dict[str, Any]:
    """The localizer's benchmarks (``magloc bench`` adds the Xbus decoder's: magloc_app.bench)."""
    out: dict[str, Any] = {}
    out.update(bench_search(0.3 if quick else 2.0))
    out.update(
        bench_floor_search(0.3 if quick else 2.0, ((6, 70), (10, 100)) if quick else ((6, 70), (50, 200)))
    )
    out.update(bench_long_corridor(2000 if quick else 20_000))
    out.update(bench_hour_walk(300.0 if quick else 3600.0))
    return out
