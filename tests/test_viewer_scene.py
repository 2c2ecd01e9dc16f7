"""The viewer's scene and GUI state, server side (no browser): what nodes exist and how they change."""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from localizer.settings import LocalizerSettings
from sessions import Survey, load_walk, save_survey, save_walk, synthetic
from viewer import camera, layout, model
from viewer.errors import ViewerError
from viewer.follow import Follower
from viewer.scene import ViewerState
from viewer.segments import LEFT_RGB, RIGHT_RGB, UNKNOWN_RGB
from viewer.timeline import PLAY_TICK_S
from viewer.walk_panel import segment_option

CELLS = 32
G = 1.495
MISSING_CELL = 32
"""Beyond the walked cells: the localizer never places a segment over a missing cell."""


def _save_sessions(folder: Path, route: str, missing: list[int]) -> tuple[Path, Path]:
    """A simulated corridor survey (``missing`` cells left out) and one walk along ``route``, saved."""
    field = synthetic.make_corridor(CELLS * G, seed=3)
    survey = synthetic.simulate_survey(field, n_cells=CELLS, cell_length_m=G, samples=200, seed=3)
    save_survey(survey.without_cells(missing), folder / "survey.h5")
    person = synthetic.random_person(4, "P")
    walk = synthetic.simulate_walk(field, person, route=synthetic.parse_route(route), cell_length_m=G, seed=4)
    save_walk(walk, folder / "walk.h5")
    return folder / "survey.h5", folder / "walk.h5"


@contextlib.contextmanager
def _open_state(survey_path: Path, walk_paths: list[Path], **kw: Any) -> Iterator[ViewerState]:
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    st = ViewerState(server, survey_path, walk_paths, folder=survey_path.parent, **kw)
    try:
        yield st
    finally:
        st.close()
        server.stop()


@pytest.fixture(scope="module")
def sessions(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    folder = tmp_path_factory.mktemp("rec")
    survey, walk = _save_sessions(folder, "1-30,30-12", [MISSING_CELL])
    (folder / "broken.h5").write_bytes(b"not an hdf5 file at all")
    return survey, walk, folder / "broken.h5"


@pytest.fixture()
def state(sessions: tuple[Path, Path, Path]) -> Iterator[ViewerState]:
    survey_path, walk_path, _ = sessions
    with _open_state(survey_path, [walk_path]) as st:
        yield st


def test_corridor_cells_and_one_arrow_per_surveyed_cell(state: ViewerState) -> None:
    assert state.n_grid_cells == CELLS
    assert state.signature.cell_lines.points.shape == (CELLS + 1, 2, 3)  # boundaries of CELLS cells
    assert state.signature.arrows.points.shape == (CELLS - 1, 2, 3)  # the missing cell has no arrow
    assert MISSING_CELL not in set(state.signature.arrow_cells.tolist())
    assert 1 in state.signature.cell_label_numbers and len(state.signature.cell_label_numbers) < CELLS


def test_missing_cell_is_flagged(state: ViewerState) -> None:
    assert [f.cell for f in state.signature.flags if f.reason == "missing"] == [MISSING_CELL]
    assert state.signature.flag_points.visible
    assert f"cell {MISSING_CELL}: missing" in state.signature_panel.md.content


def test_segments_coloured_by_direction_and_unknown_apart(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None
    located = [s for s in loc.segments if s.located]
    unknown = [s for s in loc.segments if not s.located]
    assert located, "the simulated walk should have located segments"
    assert state.segments.lines.points.shape[0] == len(located)
    colors = state.segments.lines.colors.reshape(len(located), 2, 3)
    for s, c in zip(located, colors, strict=True):
        want = RIGHT_RGB if s.direction == "right" else LEFT_RGB
        assert tuple(c[0]) == want
    assert RIGHT_RGB != LEFT_RGB
    pts = state.segments.lines.points
    lanes = [state.segments.rows.place(0, s.index) for s in located]  # the first (only) walk's lanes
    u = np.array([p.u for p in lanes if p is not None])
    assert u.size == len(located)
    plane = state.segments.plane
    np.testing.assert_allclose(pts[:, 0, 1], plane.y0 + u, atol=1e-4)  # on its lane: y and z climb alike
    np.testing.assert_allclose(pts[:, 0, 2], plane.z0 + u, atol=1e-4)
    assert np.all(pts[:, 0, 2] == pts[:, 1, 2])
    np.testing.assert_allclose(
        np.asarray(pts[:, 0, 0], float), np.array([s.start_m for s in located], float), atol=1e-5
    )
    if unknown:
        assert state.segments.unknown_lines.visible
        assert state.segments.unknown_lines.points.shape[0] == len(unknown)
        unknown_z = state.segments.unknown_lines.points[:, :, 2]
        assert np.all(unknown_z < pts[:, :, 2].min())  # a lane of its own, below
        assert tuple(state.segments.unknown_lines.colors.reshape(-1, 3)[0]) == UNKNOWN_RGB


def test_selecting_a_segment_highlights_its_cells_and_shows_the_fit(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None
    located = [s for s in loc.segments if s.located]
    assert not state.selection.box.visible
    first = located[0]
    state.select_segment(first.index)
    assert state.selection.box.visible and state.selection.fit_measured.visible
    lo, hi = sorted((first.start_cell or 0, first.end_cell or 0))
    assert state.selection.box.position[0] == pytest.approx(0.5 * (lo - 1 + hi) * G, abs=1e-5)
    assert state.selection.fit_measured.points.shape[0] == first.match.n_points if first.match else 0
    assert "accepted" in state.walk_panel.segment_md.content and "γ4" in state.walk_panel.segment_md.content
    before = tuple(state.selection.box.position)
    state.select_segment(located[-1].index)
    assert tuple(state.selection.box.position) != before or located[-1].start_cell == first.start_cell
    state.select_segment(None)
    assert not state.selection.box.visible and not state.selection.fit_measured.visible


@dataclasses.dataclass(frozen=True)
class _Click:
    """What viser passes to a scene node's click callback (only the field the viewer reads)."""

    instance_index: int | None


def _click(state: ViewerState, instance: int | None) -> None:
    """Fire the pick node's click callbacks as viser does when the browser reports a click."""
    assert state.segments.pick_node is not None
    callbacks = [entry.callback for entry in state.segments.pick_node._impl.click_cb]
    assert callbacks, "the segment bars have no click callback"
    for cb in callbacks:
        cb(_Click(instance))


def test_every_segment_has_a_clickable_bar_on_its_line(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None and state.segments.pick_node is not None
    assert len(state.segments.pick_targets) == len(loc.segments)
    positions = np.asarray(state.segments.pick_node.batched_positions)
    assert positions.shape == (len(loc.segments), 3)
    lines = np.concatenate([state.segments.lines.points, state.segments.unknown_lines.points]).reshape(-1, 6)
    ends = np.array([[*t.start, *t.end] for t in state.segments.pick_targets])
    np.testing.assert_allclose(np.sort(ends, axis=0), np.sort(lines, axis=0), atol=1e-4)  # one bar per line
    np.testing.assert_allclose(positions, 0.5 * (ends[:, :3] + ends[:, 3:]), atol=1e-4)  # centred on it


def test_clicking_a_segment_selects_it_like_the_dropdown(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None
    by_index = {s.index: s for s in loc.segments}
    i = next(i for i, t in enumerate(state.segments.pick_targets) if by_index[t.segment].located)
    target = state.segments.pick_targets[i]
    seg = by_index[target.segment]
    _click(state, i)
    assert state.selected_segment == seg.index
    assert str(state.walk_panel.segment_dropdown.value).startswith(f"{seg.index}: cells {seg.start_cell}")
    assert state.selection.box.visible and state.selection.fit_measured.visible
    assert f"**segment {seg.index}**" in state.walk_panel.segment_md.content
    assert state.selection.label.visible and "accepted" in state.selection.label.text
    np.testing.assert_allclose(state.selection.bar.points[0], [target.start, target.end], atol=1e-5)
    # the same segment chosen in the dropdown gives the same highlight
    box = tuple(state.selection.box.position)
    state.select_segment(None)
    state.walk_panel.segment_dropdown.value = segment_option(loc, seg.index)  # type: ignore[misc]  # its callback runs
    assert state.selected_segment == seg.index and tuple(state.selection.box.position) == box


def test_clicking_a_question_mark_segment_shows_why_it_was_rejected(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None
    by_index = {s.index: s for s in loc.segments}
    unknown = [i for i, t in enumerate(state.segments.pick_targets) if not by_index[t.segment].located]
    if not unknown:
        pytest.skip("this simulated walk has no '?' segment")
    _click(state, unknown[0])
    assert state.selected_segment == state.segments.pick_targets[unknown[0]].segment
    assert not state.selection.box.visible and state.selection.bar.visible
    assert "rejected" in state.selection.label.text and "rejected" in state.walk_panel.segment_md.content


def test_click_on_another_walks_segment_switches_walk_and_a_stale_click_is_ignored(
    state: ViewerState, sessions: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    _, walk_path, _ = sessions
    second = tmp_path / "second.h5"
    second.write_bytes(walk_path.read_bytes())
    state.add_walk_path(second)
    assert state.selected_walk == 0
    i = next(i for i, t in enumerate(state.segments.pick_targets) if t.walk == 1)
    _click(state, i)
    assert state.selected_walk == 1 and state.walk_panel.walk_dropdown.value == "second.h5"
    assert state.selected_segment == state.segments.pick_targets[i].segment
    before = state.selected_segment
    _click(state, len(state.segments.pick_targets) + 5)  # a click that raced a redraw
    _click(state, None)
    assert state.selected_segment == before


def test_fit_overlay_maps_the_measured_points_back_onto_the_signature(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None
    s = next(s for s in loc.segments if s.located and s.match is not None)
    assert s.match is not None
    y_nav, z_nav = model.fit_overlay_nav(s.match)
    # the walk's magnetometer noise is 0.005 a.u. per axis; a good fit leaves residuals of a few times it
    rms = float(np.sqrt(np.mean((y_nav - z_nav) ** 2)))
    assert rms < 0.05


def test_timeline_moves_the_walker_marker(state: ViewerState) -> None:
    e = state.entry()
    assert e is not None and e.walk is not None and e.loc is not None
    first = next(s for s in e.loc.segments if s.located)
    t1 = first.t_start_s + 0.2 * (first.t_end_s - first.t_start_s)
    t2 = first.t_start_s + 0.8 * (first.t_end_s - first.t_start_s)
    state.set_time(t1)
    x1 = float(state.walker.estimate.position[0])
    state.set_time(t2)
    x2 = float(state.walker.estimate.position[0])
    assert state.walker.estimate.visible and x2 != x1
    assert (x2 > x1) == (first.direction == "right")
    assert state.timeline.slider.value == pytest.approx(round(t2, 1))
    truth = model.true_position_m(e.walk, np.array([t2]))
    assert truth is not None and state.walker.truth.visible
    assert float(state.walker.truth.position[0]) == pytest.approx(float(truth[0]), abs=1e-4)
    # the estimate is within a few cells of the truth on a located segment
    assert abs(x2 - float(truth[0])) < 4 * G


def test_play_animates_the_timeline_and_pause_stops_it(state: ViewerState) -> None:
    state.timeline.speed_dropdown.value = "30x"  # type: ignore[misc]
    state.set_time(0.0)
    assert state.toggle_play() and state.timeline.play_button.label == "Pause"
    deadline = time.monotonic() + 20.0
    while state.time_s < 3.0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert state.time_s >= 3.0, "the player did not move the time"
    with state.lock:  # the player moves the time and then the slider, under the lock
        assert state.timeline.slider.value == pytest.approx(round(state.time_s, 1), abs=0.051)
    assert not state.toggle_play() and state.timeline.play_button.label == "Play"
    assert state.timeline.player is not None
    state.timeline.player.join(timeout=5.0)
    stopped = state.time_s
    time.sleep(3 * PLAY_TICK_S)
    assert state.time_s == stopped


def test_rerun_with_another_cell_length_changes_the_grid(state: ViewerState) -> None:
    before = state.n_grid_cells
    state.rerun(LocalizerSettings.belt(cell_length_m=2 * G))
    assert state.n_grid_cells == CELLS // 2 != before
    assert state.signature.cell_lines.points.shape[0] == CELLS // 2 + 1
    assert f"grid {CELLS // 2} cells" in state.walk_panel.walk_md.content


def test_rerun_form_builds_settings_and_rejects_bad_values(state: ViewerState) -> None:
    state.rerun_form.g_number.value = 0.0  # type: ignore[misc]
    state.rerun_form.gamma4_number.value = 0.5  # type: ignore[misc]
    settings = state.rerun_form.settings()
    assert settings.matching.gamma4 == 0.5 and settings.matching.cell_length_m is None
    assert settings.profile == "belt"
    state.rerun_form.alpha_min_number.value = 0.06  # type: ignore[misc]
    state.rerun_form.submit()
    assert "invalid settings" in state.rerun_form.md.content and "0.06" in state.rerun_form.md.content


def test_rerun_unchanged_keeps_the_pages_own_settings_and_another_profile_shows_its_defaults(
    sessions: tuple[Path, Path, Path],
) -> None:
    survey_path, walk_path, _ = sessions
    opened = LocalizerSettings.handheld(segment_length_m=10.0, gamma5=0.3)  # gamma5: not on the form
    with _open_state(survey_path, [walk_path], settings=opened) as st:
        assert (
            st.rerun_form.profile_dropdown.value == "handheld" and st.rerun_form.segment_number.value == 10.0
        )
        settings = st.rerun_form.settings()
        assert settings.profile == "handheld" and settings == opened  # re-running unchanged changes nothing
        st.rerun_form.profile_dropdown.value = "belt"  # type: ignore[misc]
        st.rerun_form.show_profile()  # what the dropdown's on_update does in the browser
        assert st.rerun_form.alpha_max_number.value == LocalizerSettings.belt().matching.alpha_max
        settings = st.rerun_form.settings()
        assert settings.profile == "belt" and settings == LocalizerSettings.belt()
        st.rerun_form.segment_number.value = 8.0  # type: ignore[misc]
        assert st.rerun_form.settings().segmentation.segment_length_m == 8.0


def test_bad_walk_file_is_reported_on_the_page(state: ViewerState, sessions: tuple[Path, Path, Path]) -> None:
    _, _, broken = sessions
    entry = state.add_walk_path(broken)
    assert entry.error.startswith("cannot read the walk:") and str(broken) not in entry.error
    assert entry.message.startswith(f"{broken}: cannot read the walk:")
    assert state.notice_md.content.count(str(broken)) == 1  # named once
    assert len(state.walks) == 2 and state.walks[0].loc is not None  # the good walk is still there


def test_picker_lists_the_folder_only_and_refuses_other_names(
    state: ViewerState, sessions: tuple[Path, Path, Path]
) -> None:
    names = state.files.refresh()
    assert names == ["broken.h5", "survey.h5", "walk.h5"]
    status = state.files.open("../../etc/passwd")
    assert "not a session file" in status
    assert len(state.walks) == 1
    status = state.files.open("walk.h5")
    assert "walk walk.h5 opened" in status


def test_fig9_vectors_join_the_origin_to_each_cells_vector() -> None:
    rng = np.random.default_rng(9)
    z = rng.normal(size=(12, 3))
    z[4] = np.nan
    z[7, 0] = 0.0  # a vector along y still leaves the origin
    for axes in ((0, 1), (0, 2)):
        x, y, cells = model.fig9_vectors(z, axes)
        assert np.all(np.diff(x) > 0)
        assert cells.tolist() == [m for m in range(1, 13) if m != 5]
        for row, m in zip(y, cells, strict=True):
            finite = np.flatnonzero(np.isfinite(row))
            assert finite.size == 2
            tips = {float(x[j]): float(row[j]) for j in finite}
            assert tips.pop(0.0) == 0.0
            ((tx, ty),) = tips.items()
            assert tx == pytest.approx(z[m - 1, axes[0]], abs=1e-8) and ty == z[m - 1, axes[1]]
    with pytest.raises(ViewerError, match=r"shape \(N, 3\), got \(4,\)"):
        model.fig9_vectors(np.zeros(4), (0, 1))


def test_fig9_plots_draw_one_vector_per_surveyed_cell(state: ViewerState) -> None:
    for plot in state.signature_panel.fig9_plots:
        assert len(plot.data) == 1 + (CELLS - 1) == len(plot.series)  # x, then the cells but the missing one
        assert "Fig. 9" in (plot.title or "")


def test_opening_a_survey_from_the_picker_rebuilds_the_page(state: ViewerState) -> None:
    before = [p.order for p in state.signature_panel.fig9_plots]
    status = state.files.open("survey.h5")
    assert status == "survey survey.h5 opened"
    assert [p.order for p in state.signature_panel.fig9_plots] == before
    assert state.signature.arrows.points.shape == (CELLS - 1, 2, 3)
    assert state.walks[0].loc is not None and state.segments.pick_targets


def test_cell_flags_for_high_std_and_low_count() -> None:
    n = 10
    sig = np.tile([0.3, 0.1, -0.5], (n, 1))
    std = np.full((n, 3), 0.004)
    std[3] = 0.05
    count = np.full(n, 1000)
    count[5] = 100
    survey = Survey("c", 1.0, sig, std, count)
    flags = {f.cell: f.reason for f in model.cell_flags(survey)}
    assert set(flags) == {4, 6}
    assert "std" in flags[4] and "samples" in flags[6]


def test_follower_adds_then_replaces_a_growing_walk(
    state: ViewerState, sessions: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    _, walk_path, _ = sessions
    full = load_walk(walk_path)
    growing = tmp_path / "growing.h5"
    half = full.n_samples // 2

    def cut(n: int) -> None:
        part = dataclasses.replace(
            full, time_s=full.time_s[:n], acc_body=full.acc_body[:n], mag_body=full.mag_body[:n],
            gyr_body=None if full.gyr_body is None else full.gyr_body[:n], truth=None,
        )  # fmt: skip
        save_walk(part, growing)

    follower = Follower(state, growing, interval_s=0.1)
    assert not follower.poll()  # not there yet
    assert "following growing.h5: waiting for the file" in state.notice_md.content
    growing.write_bytes(b"half a header")
    assert not follower.poll()
    assert "following growing.h5: cannot read yet" in state.notice_md.content
    cut(half)
    assert follower.poll()
    assert f"following growing.h5: {half} samples" in state.notice_md.content
    n_walks = len(state.walks)
    assert state.entry() is not None and state.entry().walk.n_samples == half  # type: ignore[union-attr]
    assert not follower.poll()  # unchanged
    cut(full.n_samples)
    assert follower.poll()
    assert len(state.walks) == n_walks
    assert state.entry().walk.n_samples == full.n_samples  # type: ignore[union-attr]


def test_follow_shows_a_real_mcap_walk_while_it_is_being_written(
    sessions: tuple[Path, Path, Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """``viewer.follow.follow`` against ``McapWalkWriter`` writing in a thread (the recorder's writer).

    The writer streams the simulated walk faster than real time in 4-s batches, flushing on its own
    timer; two thirds in, it waits (bounded) until the page shows a located segment, then writes the
    rest and finishes.  What the page showed while the file was unfinished is recorded and checked.
    """
    import logging
    import threading

    import viser

    from sessions.mcap_walk import McapWalkWriter, mcap_is_finished
    from viewer.follow import follow

    caplog.set_level(logging.DEBUG)
    survey_path, walk_path, _ = sessions
    full = load_walk(walk_path)
    mcap_path = tmp_path / "live.mcap"
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    states: list[ViewerState] = []
    stop, writer_done = threading.Event(), threading.Event()
    seen: list[tuple[int, int]] = []  # (samples, located segments) shown while the writer was running

    def shown() -> tuple[int, int]:
        if not states:
            return 0, 0
        with states[0].lock:  # what the page shows between two redraws
            e = states[0].entry()
            if e is None or e.walk is None:
                return 0, 0
            located = sum(s.located for s in e.loc.segments) if e.loc is not None else 0
            return e.walk.n_samples, located

    def write() -> None:
        batch = 400  # 4 s of the 100-Hz walk per batch
        ticks = np.round((full.time_s - full.time_s[0]) * 1e4).astype(np.int64)  # 0.1-ms device ticks
        with McapWalkWriter(
            mcap_path, device="simulated", labels={}, mag_unit=full.mag_unit, sample_rate_hz=100.0,
            flush_interval_s=0.25,
        ) as writer:  # fmt: skip
            for i0 in range(0, full.n_samples, batch):
                sl = slice(i0, i0 + batch)
                gyr = None if full.gyr_body is None else full.gyr_body[sl]
                counter = np.arange(full.n_samples)[sl] % 65536
                writer.add_samples(counter, ticks[sl], full.acc_body[sl], gyr, full.mag_body[sl])
                time.sleep(0.3)
                if i0 <= 2 * full.n_samples // 3 < i0 + batch:
                    deadline = time.monotonic() + 30.0
                    while shown()[1] == 0 and time.monotonic() < deadline:
                        time.sleep(0.05)
        writer_done.set()

    follower_thread = threading.Thread(
        target=follow,
        args=(survey_path, mcap_path, server),
        kwargs={"interval_s": 0.2, "stop": stop, "on_state": states.append},
        daemon=True,
    )
    follower_thread.start()
    writer_thread = threading.Thread(target=write, daemon=True)
    writer_thread.start()
    try:
        deadline = time.monotonic() + 60.0
        while not writer_done.is_set() and time.monotonic() < deadline:
            now = shown()
            if not writer_done.is_set() and (not seen or seen[-1] != now):
                seen.append(now)
            time.sleep(0.05)
        writer_thread.join(timeout=10.0)
        assert writer_done.is_set(), "the writer did not finish"
        assert mcap_is_finished(mcap_path)
        grew = sorted({n for n, _ in seen if n > 0})
        assert len(grew) >= 2 and grew[0] < full.n_samples, seen  # samples appeared batch by batch
        assert any(k > 0 and n < full.n_samples for n, k in seen), seen  # located before the end
        deadline = time.monotonic() + 20.0
        while shown()[0] < full.n_samples and time.monotonic() < deadline:
            time.sleep(0.05)
        assert shown()[0] == full.n_samples  # the finished file, all of it
        # a growing file and a walk with no steps yet are normal while recording: nothing to warn about,
        # and what the localizer notes (the survey's missing cell) is said once, not at every reading
        loud = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
        assert not [m for m in loud if "unfinished" in m or "cannot read" in m or "walking steps" in m], loud
        assert len(loud) == len(set(loud)) and len(loud) <= 2, loud
        assert any("recovered an unfinished MCAP walk" in r.getMessage() for r in caplog.records)
    finally:
        stop.set()
        follower_thread.join(timeout=10.0)
        server.stop()


@pytest.mark.parametrize("host", ["192.0.2.1", "no-such-host.invalid"])
def test_an_address_that_cannot_be_served_is_one_line_and_exit_2(
    host: str, sessions: tuple[Path, Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    import magloc_cli

    survey_path, _, _ = sessions
    code = magloc_cli.main(["view", str(survey_path), "--host", host, "--port", "0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith(f"magloc view: error: cannot serve on {host}:0"), err


def test_a_joined_or_track_lost_segment_says_how_it_was_placed(walk_factory, world) -> None:
    import dataclasses

    from localizer.estimator import localize
    from localizer.placement import Method
    from localizer.settings import LocalizerSettings
    from viewer.model import describe_segment

    loc = localize(world.survey, walk_factory(0, "1-30"), LocalizerSettings.belt())
    seg = next(s for s in loc.segments if s.located)
    plain = describe_segment(seg, 1.5)
    assert "joined" not in plain and "contradicted" not in plain
    joined = describe_segment(dataclasses.replace(seg, joined_to=2), 1.5)
    assert "matched joined to its straight neighbour" in joined
    lost = describe_segment(dataclasses.replace(seg, track_lost=True), 1.5)
    assert "contradicted the prediction" in lost
    by_walk = describe_segment(
        dataclasses.replace(seg, method=Method.TRACK_CONTINUITY, g=None),
        1.5,
    )
    assert "placed by the walk's continuity alone" in by_walk
    from viewer.selection import selection_caption

    assert "placed by continuity" in selection_caption(dataclasses.replace(seg, g=None), 1.5)
    assert "accepted" in selection_caption(seg, 1.5)


def test_view_takes_the_localizer_settings_like_localize() -> None:
    """``magloc view S W --profile handheld --track --segment-length 10`` reaches the viewer's settings."""
    import magloc_cli
    from localizer.cli import settings_from_args

    args = magloc_cli.build_parser().parse_args(
        [
            "view",
            "s.h5",
            "w.h5",
            "--profile",
            "handheld",
            "--track",
            "--segment-length",
            "10",
            "--gamma4",
            "1.4",
        ]
    )
    settings = settings_from_args(args)
    assert (
        settings.tracking.track
        and settings.segmentation.segment_length_m == 10.0
        and settings.matching.gamma4 == 1.4
    )
    assert settings.steps.level_magnetometer  # the handheld profile's
    assert args.host == "127.0.0.1"


def _drawn_label_boxes(st: ViewerState) -> list[tuple[str, layout.Box]]:
    """The box each text of the rows covers, computed from the label nodes themselves (text, position,
    height, anchor): every label is a scene-sized billboard on the rows' layout plane."""
    handles = (
        st.segments.row_labels
        + st.segments.segment_labels
        + ([st.selection.label] if st.selection.label.visible else [])
    )
    out = []
    for h in handles:
        assert h.font_size_mode == "scene"
        x, y, z = (float(v) for v in h.position)
        u = z - st.segments.plane.z0
        assert y - st.segments.plane.y0 == pytest.approx(u, abs=1e-4)  # on the layout plane
        out.append((h.text, layout.label_box(h.text, h.font_scene_height, x, u, h.anchor)))
    return out


def _assert_no_overlap(boxes: list[tuple[str, layout.Box]]) -> None:
    for i, (ta, a) in enumerate(boxes):
        for tb, b in boxes[i + 1 :]:
            assert not a.overlaps(b), f"{ta!r} {a} overlaps {tb!r} {b}"


def test_no_two_texts_overlap_on_a_round_trip_whatever_is_selected(tmp_path: Path) -> None:
    """A walk 1→20→5→25 (its legs over the same cells, short '?' segments side by side at the turns):
    no two labels overlap, and the caption of each selected segment overlaps none of them."""
    survey, walk = _save_sessions(tmp_path, "1-20,20-5,5-25", [])
    with _open_state(survey, [walk]) as st:
        loc = st.localization()
        assert loc is not None
        assert sum(not s.located for s in loc.segments) >= 2
        lanes = max(b.lanes for b in st.segments.rows.bands)
        assert lanes >= 2  # the legs back and forth are on lanes of their own
        boxes = _drawn_label_boxes(st)
        assert len(boxes) >= len(loc.segments) // 2 + 1  # most segments are labelled, the name is
        _assert_no_overlap(boxes)
        for s in loc.segments:
            st.select_segment(s.index)
            assert st.selection.label.visible and f"{s.index}:" in st.selection.label.text
            _assert_no_overlap(_drawn_label_boxes(st))


def test_a_long_walk_labels_what_fits_and_nothing_overlaps() -> None:
    """The layout of a 1-hour walk: 64 legs of the whole corridor, 390 segments with '?' turns: every
    segment gets a bar (each lane's bars apart), labels only where they fit, none overlapping."""
    L, G = 89.7, 1.495
    segments, k, t = [], 0, 0.0
    for leg in range(64):
        cells = range(0, 60, 10)
        for c in cells:
            k += 1
            a, b = c * G, (c + 10) * G
            x0, x1 = (a, b) if leg % 2 == 0 else (L - a, L - b)
            segments.append(layout.SegmentSpec(k, True, x0, x1, f"{k}: 22.1 m g 1.05", str(k)))
            t += 10.0
        k += 1
        segments.append(layout.SegmentSpec(k, False, t / 3900 * L, (t + 2) / 3900 * L, f"{k}: ?", str(k)))
    walks = [layout.WalkSpec("long.h5", segments), layout.WalkSpec("short.h5", segments[:7])]
    rows = layout.layout_rows(walks, L)
    assert len(rows.segments) == len(segments) + 7
    assert rows.bands[0].lanes == 64 and rows.bands[1].lanes == 1
    labels = rows.labels()
    assert 0 < rows.hidden < len(segments)  # some labels left out, not all
    boxes = [(lb.text, lb.box) for lb in labels]
    _assert_no_overlap(boxes)
    bars = [p.bar(rows.em_m) for p in rows.segments]
    for text, box in boxes:  # a text covers no bar
        assert not any(box.overlaps(b) for b in bars), text
    by_lane: dict[float, list[layout.Box]] = {}
    for b in bars:
        by_lane.setdefault(round(0.5 * (b.u0 + b.u1), 6), []).append(b)
    for lane in by_lane.values():
        lane.sort(key=lambda b: b.x0)
        assert all(b.x0 >= a.x1 - 0.5 * rows.em_m for a, b in zip(lane, lane[1:], strict=False))
    for p in rows.segments[:50]:  # every caption fits its header line, beside the name
        cap = rows.caption(p.walk, p.index, f"▶ {p.index}: cells 31→40 · g 1.05 vs γ4 1.5 → accepted")
        assert cap is not None and not any(cap.box.overlaps(b) for _, b in boxes if _ != cap.text)


def test_a_long_walk_in_the_viewer_has_no_overlapping_text(tmp_path: Path) -> None:
    legs = ",".join(["1-30,30-1"] * 6)
    survey, walk = _save_sessions(tmp_path, legs, [])
    with _open_state(survey, [walk]) as st:
        loc = st.localization()
        assert loc is not None and len(loc.segments) > 30
        _assert_no_overlap(_drawn_label_boxes(st))
        st.select_segment(loc.segments[len(loc.segments) // 2].index)
        _assert_no_overlap(_drawn_label_boxes(st))


def test_floor_numbers_do_not_touch(state: ViewerState) -> None:
    boxes = []
    for h in state.signature.cell_labels:
        assert h.font_size_mode == "scene" and h.anchor == "top-center"
        x = float(h.position[0])
        boxes.append((h.text, layout.label_box(h.text, h.font_scene_height, x, 0.0, "top-center")))
    assert [int(t) for t, _ in boxes] == state.signature.cell_label_numbers
    _assert_no_overlap(boxes)
    for n, G_ in ((30, 1.495), (60, 1.495), (200, 0.5), (20_000, 1.5), (12, 1.0)):
        em = layout.em_for_length(n * G_) * 0.8
        numbers = layout.cell_label_numbers(n, G_, em)
        xs = [(m - 0.5) * G_ for m in numbers]
        _assert_no_overlap(
            [
                (str(m), layout.label_box(str(m), em, x, 0.0, "top-center"))
                for m, x in zip(numbers, xs, strict=True)
            ]
        )


def _initial_pose(st: ViewerState) -> camera.CameraPose:
    cam = st.server.initial_camera
    return camera.CameraPose(tuple(cam.position), tuple(cam.look_at), float(cam.fov))  # type: ignore[arg-type]


def _drawn_points(st: ViewerState) -> np.ndarray:
    """Every point of what the scene draws, read from its nodes: the floor's corners, the cell lines, the
    arrows, the segments' lines, and the four corners of every text's box (the floor's numbers hang in
    front of and below the floor; the rows' texts lie on the rows' plane)."""
    L, W = st.corridor_length_m, 2.0
    pts = [np.array([[x, y, 0.0] for x in (0.0, L) for y in (-W / 2, W / 2)])]
    for node in (st.signature.cell_lines, st.signature.arrows, st.segments.lines, st.segments.unknown_lines):
        if node.visible:
            pts.append(np.asarray(node.points, float).reshape(-1, 3))
    for h in st.signature.cell_labels:
        box = layout.label_box(h.text, h.font_scene_height, float(h.position[0]), 0.0, h.anchor)
        y, d = float(h.position[1]), box.u1 - box.u0
        pts.append(np.array([[x, y - d * a, -d * (1 - a)] for x in (box.x0, box.x1) for a in (0.0, 1.0)]))
    for _, box in _drawn_label_boxes(st):
        pts.append(
            np.array([st.segments.plane.to_scene(x, u) for x in (box.x0, box.x1) for u in (box.u0, box.u1)])
        )
    return np.concatenate(pts)


def _inside(ndc: np.ndarray, region: tuple[float, float, float, float]) -> bool:
    x0, x1, y0, y1 = region
    t = 1e-6
    return bool(
        np.all((ndc[:, 0] >= x0 - t) & (ndc[:, 0] <= x1 + t) & (ndc[:, 1] >= y0 - t) & (ndc[:, 1] <= y1 + t))
    )


def test_the_first_view_frames_everything_drawn_names_included(state: ViewerState) -> None:
    """The initial camera sees every point drawn (floor, numbers, arrows, rows, the walks' names and the
    caption) inside the window left of the GUI panel, and what is drawn spans that region."""
    loc = state.localization()
    assert loc is not None
    state.select_segment(loc.segments[-1].index)  # a caption on the header line too
    w, h = camera.WINDOW_PX
    x0, x1, y0, y1 = region = camera.region(w, h)
    ndc, depth = camera.project(_drawn_points(state), _initial_pose(state), w / h)
    assert np.all(depth > 0)
    assert _inside(ndc, region), (ndc.min(axis=0), ndc.max(axis=0), region)
    fill = max(np.ptp(ndc[:, 0]) / (x1 - x0), np.ptp(ndc[:, 1]) / (y1 - y0))
    assert fill > 0.9  # framed, not floating small in the middle
    names = [b for t, b in _drawn_label_boxes(state) if t in {e.name for e in state.walks}]
    assert names and all(b.x0 >= 0.0 for b in names)  # the names start at the corridor's first cell


@pytest.mark.parametrize("view", ["overview", "top", "side"])
def test_camera_views_frame_the_scene(state: ViewerState, view: camera.View) -> None:
    for w, h in ((1440, 860), (1280, 720), (900, 1000)):
        pose = state.camera_pose(view, w, h)
        x0, x1, y0, y1 = camera.region(w, h)
        ndc, depth = camera.project(_drawn_points(state), pose, w / h)
        assert np.all(depth > 0)
        assert _inside(ndc, (x0, x1, y0, y1)), (view, w, h, ndc.min(axis=0), ndc.max(axis=0))
        assert max(np.ptp(ndc[:, 0]) / (x1 - x0), np.ptp(ndc[:, 1]) / (y1 - y0)) > 0.9


def test_the_top_view_keeps_the_walks_apart(
    state: ViewerState, sessions: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    """From above, two walks' rows do not fall onto one another (the rows climb in y as in z)."""
    _, walk_path, _ = sessions
    second = tmp_path / "second.h5"
    second.write_bytes(walk_path.read_bytes())
    state.add_walk_path(second)
    pose = state.camera_pose("top")
    names = [np.array(h.position, float) for h in state.segments.row_labels]
    (a, b), _ = camera.project(np.array(names), pose, camera.WINDOW_PX[0] / camera.WINDOW_PX[1])
    band = state.segments.rows.bands[0]
    assert abs(b[1] - a[1]) > 0.02  # apart on the screen
    assert band.u1 < state.segments.rows.bands[1].u0


def test_fig12_range_holds_every_alpha_point_with_room(state: ViewerState) -> None:
    loc = state.localization()
    assert loc is not None
    lo, hi = state.convergence.alpha_plot.scales["y"]["range"]
    x, a_star, a_hat, a_true = (np.asarray(d, float) for d in state.convergence.alpha_plot.data)
    values = np.concatenate([a_star, a_hat, a_true])
    values = values[np.isfinite(values)]
    assert values.size >= 3
    span = values.max() - values.min()
    assert lo <= values.min() - 0.08 * span and hi >= values.max() + 0.08 * span  # points not on an edge
    k = np.array([s.index for s in loc.segments], float)
    assert x[0] < k.min() and x[-1] > k.max()  # nor at the left or right edge
    assert np.isnan(a_star[0]) and np.isnan(a_star[-1])
    assert all(
        p.padding is not None and p.padding[0] > 0
        for p in (state.convergence.alpha_plot, state.convergence.h_plot, state.timeline.acc_plot)
    )


def test_play_sends_the_traces_data_only(state: ViewerState) -> None:
    """What blanked the plots during Play: every tick re-sent the traces' series and scales with their data
    (each a message that makes the browser's uPlot apply its options again, losing its x scale).  A tick
    now sends data alone; the options are set once per walk."""
    sent: list[tuple[str, str]] = []
    for plot, name in ((state.timeline.acc_plot, "acc"), (state.timeline.mag_plot, "mag")):
        queue = plot._queue_update

        def record(prop: str, value: Any, queue: Any = queue, name: str = name) -> None:
            sent.append((name, prop))
            queue(prop, value)

        plot._queue_update = record  # type: ignore[method-assign]
    for t in (2.0, 2.3, 2.6, 9.0, 30.0):
        state.set_time(t)
    assert sent and {prop for _, prop in sent} == {"data"}, sent
    lo, hi = state.timeline.acc_plot.scales["y"]["range"]
    from localizer.steps import acc_norm

    e = state.entry()
    assert e is not None and e.walk is not None
    norm = acc_norm(e.walk.acc_body)
    assert lo < norm.min() and hi > norm.max()  # the whole walk's range: it holds while the window moves


def test_a_broken_walk_first_in_the_list_is_not_the_one_selected(sessions: tuple[Path, Path, Path]) -> None:
    survey_path, walk_path, broken = sessions
    with _open_state(survey_path, [broken, walk_path]) as st:
        assert st.walks[0].error and st.selected_walk == 1
        assert st.walk_panel.walk_dropdown.value == walk_path.name and st.localization() is not None


def test_a_walk_the_localizer_cannot_take_is_named_once(
    sessions: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    survey_path, walk_path, _ = sessions
    full = load_walk(walk_path)
    still = tmp_path / "still.h5"
    n = 400
    save_walk(
        dataclasses.replace(
            full, time_s=full.time_s[:n], acc_body=np.tile([0.0, 0.0, 9.81], (n, 1)),
            mag_body=full.mag_body[:n], gyr_body=None if full.gyr_body is None else full.gyr_body[:n],
            truth=None,
        ),
        still,
    )  # fmt: skip
    with _open_state(survey_path, [walk_path, still]) as st:
        e = st.walks[1]
        assert e.error.startswith("the localizer failed:"), e.error
        assert st.notice_md.content.count("still.h5") == 1
        st.select_walk(1)
        assert st.walk_panel.walk_md.content.count("still.h5") == 1, st.walk_panel.walk_md.content


def test_the_rerun_line_says_what_the_form_did(state: ViewerState) -> None:
    state.rerun_form.alpha_min_number.value = 0.06  # type: ignore[misc]
    state.rerun_form.submit()
    assert "invalid settings" in state.rerun_form.md.content
    state.rerun_form.profile_dropdown.value = "paper"  # type: ignore[misc]  # picking a profile fills the form only
    assert "paper" in state.rerun_form.md.content and "re-run" in state.rerun_form.md.content
    assert "invalid" not in state.rerun_form.md.content and state.profile == "belt"
    state.rerun_form.alpha_min_number.value = 0.06  # type: ignore[misc]
    state.rerun_form.submit()
    assert "invalid settings" in state.rerun_form.md.content
    state.rerun(LocalizerSettings.belt())  # a valid re-run, by any path, clears it
    assert state.rerun_form.md.content.startswith("re-ran 1 walk(s) with profile belt")


def test_signature_plots_use_the_localizers_au_for_physical_units(sessions: tuple[Path, Path, Path]) -> None:
    from sessions import load_survey

    survey = load_survey(sessions[0])
    z, _, scale = model.signature_au(survey)
    assert scale == 1.0 and np.array_equal(z, survey.signature_nav, equal_nan=True)
    for unit, factor in (("uT", 49.0), ("nT", 49_000.0)):
        physical = dataclasses.replace(
            survey, signature_nav=survey.signature_nav * factor, std_nav=survey.std_nav * factor, unit=unit
        )
        z, std, scale = model.signature_au(physical)  # 1 a.u. = 49 µT, as localizer.units converts
        assert scale == factor
        np.testing.assert_allclose(z, survey.signature_nav, equal_nan=True)
        np.testing.assert_allclose(std, survey.std_nav, equal_nan=True)
