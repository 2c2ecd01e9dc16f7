"""Damaged session files through every command (issue 13 items 1, 2, 3, 6).

Seeded damage (truncations, flipped bytes, zeroed blocks) of a survey, an HDF5 walk and an MCAP walk, in
magloc's checksummed format and in the older unchecksummed one, plus files that are not session files at
all (empty, a directory, a FIFO, link loops, other kinds).  Each is given to ``session info``, ``session
check``, ``localize``, ``convert``, ``recover`` and the viewer's loaders; every run happens in a forked
child of this process under a 30 s limit.  Asserted: no hang, no crash, no traceback, exit 0 or 2, an
error is one line ``magloc <command>: error: <file>: ...``, the inputs are unchanged, and a damaged file
in the checksummed format that still loads either gives the original data or says it is damaged.
"""

from __future__ import annotations

import hashlib
import io
import logging
import os
import pickle
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

import magloc_cli
from sessions import SessionError, load_survey, load_walk
from sessions.mcap_walk import McapWalkWriter, read_walk_mcap
from sessions.safe_open import run_guarded

ROOT = Path(__file__).resolve().parents[1]
HANG_LIMIT_S = 30.0
GUARD_LIMIT = "5"  # MAGLOC_HDF5_TIMEOUT_S in the children: a damaged file that spins gives up after 5 s


# ------------------------------------------------------------------------------------ running in a fork


def in_child(fn: Callable[[], int], limit_s: float = HANG_LIMIT_S) -> tuple[str, int, str, str]:
    """Run ``fn`` in a forked child with stdout/stderr to files; ("exit", code, out, err), ("signal",
    signum, ...) or ("hang", 0, ...) after ``limit_s``."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out_p, err_p = Path(tmp, "out"), Path(tmp, "err")
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            code = 99
            try:
                out_fd = os.open(out_p, os.O_WRONLY | os.O_CREAT, 0o600)
                err_fd = os.open(err_p, os.O_WRONLY | os.O_CREAT, 0o600)
                os.dup2(out_fd, 1)
                os.dup2(err_fd, 2)
                sys.stdout = io.TextIOWrapper(os.fdopen(1, "wb", closefd=False), write_through=True)
                sys.stderr = io.TextIOWrapper(os.fdopen(2, "wb", closefd=False), write_through=True)
                logging.getLogger().handlers.clear()  # pytest's; magloc_cli.main installs its own
                os.environ["MAGLOC_HDF5_TIMEOUT_S"] = GUARD_LIMIT
                code = fn()
            except BaseException:  # noqa: BLE001
                import traceback

                traceback.print_exc()
                code = 99
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        deadline = time.monotonic() + limit_s
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return "hang", 0, out_p.read_text(errors="replace"), err_p.read_text(errors="replace")
            time.sleep(0.01)
        out, err = out_p.read_text(errors="replace"), err_p.read_text(errors="replace")
    if os.WIFSIGNALED(status):
        return "signal", os.WTERMSIG(status), out, err
    return "exit", os.WEXITSTATUS(status), out, err


def cli(argv: list[str]) -> tuple[str, int, str, str]:
    return in_child(lambda: magloc_cli.main(argv))


# ----------------------------------------------------------------------------------------- the files


def _legacy_copy(src: Path, dst: Path) -> None:
    """The same session in the format magloc wrote before: HDF5 defaults, no checksums at all."""
    with h5py.File(src, "r") as a, h5py.File(dst, "w") as b:
        for k, v in a.attrs.items():
            if k != "strings_crc32":
                b.attrs[k] = v

        def copy(name: str, obj: object) -> None:
            if isinstance(obj, h5py.Dataset):
                target = b.create_dataset(name, data=obj[()])
            else:
                target = b.require_group(name)
            for k, v in obj.attrs.items():  # type: ignore[attr-defined]
                if k != "crc32":
                    target.attrs[k] = v

        a.visititems(copy)


def _mcap_from(walk_h5: Path, dst: Path) -> None:
    w = load_walk(walk_h5)
    stf = np.round(w.time_s / 1e-4).astype(np.int64)
    assert w.gyr_body is not None
    with McapWalkWriter(dst, device="sim", labels=w.labels, sample_rate_hz=w.sample_rate_hz) as mw:
        for a in range(0, w.n_samples, 100):
            b = min(w.n_samples, a + 100)
            mw.add_samples(np.arange(a, b), stf[a:b], w.acc_body[a:b], w.gyr_body[a:b], w.mag_body[a:b])
            mw.flush()  # one chunk per 100 samples


def _damaged(data: bytes, seed: int) -> list[tuple[str, bytes]]:
    """Seeded damaged copies of ``data``: truncations, flipped bytes, zeroed blocks."""
    rng = random.Random(seed)
    n = len(data)
    out = [(f"cut{k}", data[:k]) for k in (0, 1, 8, n // 4, n // 2, (3 * n) // 4, n - 1)]
    for i in range(5):
        d = bytearray(data)
        for _ in range(1 if i < 3 else 4):
            d[rng.randrange(n)] ^= 1 << rng.randrange(8)
        out.append((f"flip{i}", bytes(d)))
    for i, size in enumerate((64, 1164, 4096)):
        d = bytearray(data)
        start = rng.randrange(max(1, n - size))
        d[start : start + size] = bytes(min(size, n - start))
        out.append((f"zero{i}", bytes(d)))
    return out


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    base = tmp_path_factory.mktemp("damage")
    s, w = base / "S.h5", base / "W.h5"
    assert magloc_cli.main(["simulate", "survey", "--out", str(s), "--cells", "20", "--samples", "100"]) == 0
    assert (
        magloc_cli.main(
            ["simulate", "walk", "--survey", str(s), "--out", str(w), "--route", "1-20", "--rate", "50"]
        )
        == 0
    )
    _legacy_copy(s, base / "S-legacy.h5")
    _legacy_copy(w, base / "W-legacy.h5")
    _mcap_from(w, base / "W.mcap")
    bases = {
        "survey": (s, "survey", True),
        "survey-legacy": (base / "S-legacy.h5", "survey", False),
        "walk-h5": (w, "walk", True),
        "walk-h5-legacy": (base / "W-legacy.h5", "walk", False),
        "walk-mcap": (base / "W.mcap", "walk", True),
    }
    # Warm up: import what the commands import lazily, so that each forked run pays only for its work.
    assert magloc_cli.main(["localize", "--survey", str(s), str(w)]) == 0
    import viewer.model  # noqa: F401

    damaged = base / "damaged"
    damaged.mkdir()
    files: list[tuple[str, Path, str, str, bool]] = []  # id, path, kind, base name, checksummed
    for seed, (name, (path, kind, checked)) in enumerate(bases.items()):
        for label, data in _damaged(path.read_bytes(), seed):
            p = damaged / f"{name}-{label}{path.suffix}"
            p.write_bytes(data)
            files.append((f"{name}-{label}", p, kind, name, checked))
    return {"dir": base, "survey": s, "walk": w, "bases": bases, "files": files}


def _specials(base: Path) -> list[tuple[str, Path]]:
    d = base / "specials"
    d.mkdir(exist_ok=True)
    (d / "empty.h5").write_bytes(b"")
    (d / "folder.h5").mkdir(exist_ok=True)
    fifo = d / "fifo.h5"
    if not fifo.exists():
        os.mkfifo(fifo)
    for a, b in (("loop-a.h5", "loop-b.h5"), ("loop-b.h5", "loop-a.h5")):
        if not (d / a).is_symlink():
            (d / a).symlink_to(d / b)
    if not (d / "dangling.h5").is_symlink():
        (d / "dangling.h5").symlink_to(d / "nowhere.h5")
    (d / "text.h5").write_text("cell,x,y,z\n1,0,0,0\n")
    return [
        ("empty", d / "empty.h5"),
        ("directory", d / "folder.h5"),
        ("fifo", fifo),
        ("symlink-loop", d / "loop-a.h5"),
        ("dangling-symlink", d / "dangling.h5"),
        ("text", d / "text.h5"),
    ]


def _digest(path: Path) -> str:
    if path.is_symlink() or not path.is_file():
        return f"special {path.is_symlink()} {os.path.lexists(path)}"
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _view_survey(path: Path) -> Callable[[], int]:
    def run() -> int:
        from viewer.model import load_survey_checked

        try:
            load_survey_checked(path)
        except Exception as exc:  # noqa: BLE001 - the assertion looks at what it says
            print(f"magloc view: error: {exc}", file=sys.stderr)
            return 2
        return 0

    return run


def _view_walk(path: Path) -> Callable[[], int]:
    def run() -> int:
        from viewer.model import load_walk_entry

        entry = load_walk_entry(path)
        if entry.error:
            print(f"magloc view: error: {entry.message}", file=sys.stderr)
            return 2
        return 0

    return run


def _runs(path: Path, kind: str, world: dict, out_dir: Path) -> list[tuple[str, str, Callable[[], int]]]:
    """(name, magloc command, what to run) for one input file of ``kind`` ("survey", "walk", "any")."""
    p = str(path)
    runs: list[tuple[str, str, Callable[[], int]]] = [
        ("session info", "session", lambda: magloc_cli.main(["session", "info", p])),
        ("session check", "session", lambda: magloc_cli.main(["session", "check", p])),
    ]
    if kind in ("survey", "any"):
        runs.append(
            (
                "localize (as survey)",
                "localize",
                lambda: magloc_cli.main(["localize", "--survey", p, str(world["walk"])]),
            )
        )
        runs.append(("view (survey)", "view", _view_survey(path)))
    if kind in ("walk", "any"):
        runs.append(
            (
                "localize (as walk)",
                "localize",
                lambda: magloc_cli.main(["localize", "--survey", str(world["survey"]), p]),
            )
        )
        runs.append(
            (
                "convert",
                "convert",
                lambda: magloc_cli.main(["convert", p, "--out", str(out_dir / "c.h5"), "--overwrite"]),
            )
        )
        runs.append(
            (
                "recover",
                "recover",
                lambda: magloc_cli.main(["recover", p, "--out", str(out_dir / "r.mcap"), "--overwrite"]),
            )
        )
        runs.append(("view (walk)", "view", _view_walk(path)))
    return runs


def _assert_clean(name: str, command: str, path: Path, result: tuple[str, int, str, str]) -> str:
    how, code, out, err = result
    where = f"{name} on {path.name}"
    assert how != "hang", f"{where}: still running after {HANG_LIMIT_S} s"
    assert how == "exit", f"{where}: killed by signal {code}\n{err}"
    assert "Traceback" not in err and code != 99, f"{where}: traceback\n{err}"
    assert code in (0, 2), f"{where}: exit code {code}\n{err}"
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln and not ln.startswith(("WARNING ", "INFO ", "DEBUG "))]
        assert len(lines) == 1, f"{where}: expected one error line, got\n{err}"
        assert lines[0].startswith(f"magloc {command}: error: "), f"{where}: {lines[0]}"
        if path.name not in lines[0]:
            return "error not naming the file"  # e.g. the localizer's own checks on altered data
        return "error"
    return "ok"


# --------------------------------------------------------------------------------------------- tests


def test_every_damaged_file_through_every_command(world: dict, tmp_path: Path) -> None:
    files = [(i, p, kind) for i, p, kind, _, _ in world["files"]]  # type: ignore[attr-defined]
    files += [(i, p, "any") for i, p in _specials(world["dir"])]  # type: ignore[arg-type]
    before = {p: _digest(p) for _, p, _ in files}
    outcomes: dict[str, int] = {}
    unnamed = []
    for ident, path, kind in files:
        for name, command, run in _runs(path, kind, world, tmp_path):
            outcome = _assert_clean(name, command, path, in_child(run))
            outcomes[outcome] = outcomes.get(outcome, 0) + 1
            if outcome == "error not naming the file":
                unnamed.append(f"{name} on {ident}")
    # Only damage nothing can detect (the old unchecksummed format) gets past the readers to a later check.
    assert all("legacy" in u for u in unnamed), unnamed
    assert {p: _digest(p) for _, p, _ in files} == before, "an input file was changed"
    print(f"\n{len(files)} files, {sum(outcomes.values())} runs: {outcomes}")
    assert outcomes.get("error", 0) > len(files)  # most damage is refused, not shrugged off


def _same_walk(a: object, b: object) -> bool:
    names = ("time_s", "acc_body", "mag_body", "gyr_body", "gaps")
    return all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in names) and all(
        getattr(a, k) == getattr(b, k) for k in ("labels", "mag_unit", "sample_rate_hz", "device")
    )


def _same_survey(a: object, b: object) -> bool:
    return pickle.dumps(a) == pickle.dumps(b)


def test_damage_to_a_checksummed_file_is_never_silent(world: dict) -> None:
    """Every damaged copy of a file in the checksummed formats either fails, loads the original data,
    or logs a warning (skipped chunk, cut file, text attributes changed)."""
    silent = []
    for ident, path, kind, base, checked in world["files"]:  # type: ignore[attr-defined]
        if not checked:
            continue
        original_path = world["bases"][base][0]  # type: ignore[index]

        def run(path: Path = path, kind: str = kind, original_path: Path = original_path) -> int:
            logging.getLogger().setLevel(logging.WARNING)
            seen: list[str] = []

            class Keep(logging.Handler):
                def emit(self, record: logging.LogRecord) -> None:
                    seen.append(record.getMessage())

            logging.getLogger().addHandler(Keep())
            load = load_survey if kind == "survey" else load_walk
            original = load(original_path)
            try:
                got = load(path)
            except SessionError:
                return 0
            same = _same_survey(got, original) if kind == "survey" else _same_walk(got, original)
            return 0 if same or seen else 3

        how, code, _, err = in_child(run)
        assert how == "exit" and code in (0, 3), f"{ident}: {how} {code}\n{err}"
        if code == 3:
            silent.append(ident)
    assert silent == []


def test_legacy_files_stay_readable(world: dict) -> None:
    bases = world["bases"]
    assert _same_survey(load_survey(bases["survey-legacy"][0]), load_survey(world["survey"]))  # type: ignore[index]
    assert _same_walk(load_walk(bases["walk-h5-legacy"][0]), load_walk(world["walk"]))  # type: ignore[index]


def test_a_flipped_byte_in_an_mcap_chunk_is_reported_and_the_chunk_skipped(
    world: dict, tmp_path: Path, caplog
) -> None:
    src = world["bases"]["walk-mcap"][0]  # type: ignore[index]
    data = bytearray(Path(src).read_bytes())
    at = len(data) // 3  # inside a chunk (the summary is at the end, the header at the start)
    data[at] ^= 0x10
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    original = read_walk_mcap(src)
    with caplog.at_level("WARNING"):
        walk = read_walk_mcap(bad)
    assert "damaged chunk" in caplog.text
    assert walk.n_samples < original.n_samples and walk.gaps.shape[0] >= 1  # a hole, seen as a gap
    how, code, out, err = cli(["session", "check", str(bad)])
    assert (how, code) == ("exit", 2) and "chunk 5" in err and "DAMAGED" in out, err
    assert "data section" not in err  # that part is intact: only the damaged chunk is named
    how, code, out, err = cli(["recover", str(bad), "--out", str(tmp_path / "r.mcap")])
    assert (how, code) == ("exit", 0) and "damaged chunk" in out and "read back: ok" in out
    assert read_walk_mcap(tmp_path / "r.mcap").n_samples == walk.n_samples


def test_recover_never_writes_what_it_cannot_read_back(world: dict, tmp_path: Path, monkeypatch) -> None:
    import sessions.mcap_walk as mw

    src = world["bases"]["walk-mcap"][0]  # type: ignore[index]
    real = mw._valid_message
    monkeypatch.setattr(
        mw, "_read_back", lambda *a: (_ for _ in ()).throw(SessionError(src, "read back failed"))
    )
    out = tmp_path / "r.mcap"
    with pytest.raises(SessionError, match="read back failed"):
        mw.recover_mcap(src, out)
    assert not out.exists() and not (tmp_path / "r.mcap.tmp").exists()
    monkeypatch.undo()
    assert real is mw._valid_message


def test_recover_drops_messages_that_are_not_imu_samples(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "odd.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("magloc.ImuSample", "jsonschema", b"{}")
        cid = w.register_channel("/imu", "json", sid)
        for i in range(20):
            good = b'{"packet_counter":%d,"sample_time_fine":%d,"acc":[0,0,9.8],"gyr":null,"mag":[1,0,0]}' % (
                i,
                i * 100,
            )
            w.add_message(cid, log_time=i, data=good if i != 7 else b'{"packet_counter":"x"}', publish_time=i)
        w.finish()
    with pytest.raises(SessionError, match="message 7 is not a magloc.ImuSample"):
        read_walk_mcap(path)
    how, code, out, err = cli(["recover", str(path), "--out", str(tmp_path / "r.mcap")])
    assert (how, code) == ("exit", 0), err
    assert "1 invalid message(s) left out" in out and "19 messages written" in out
    assert read_walk_mcap(tmp_path / "r.mcap").n_samples == 19


def test_guard_turns_a_crash_and_a_hang_into_one_error(tmp_path: Path, monkeypatch) -> None:
    f = tmp_path / "x.h5"
    f.write_bytes(b"\x89HDF\r\n\x1a\n")
    with pytest.raises(SessionError, match=r"crashed \(SIGSEGV\)"):
        run_guarded(f, _segfault)
    monkeypatch.setenv("MAGLOC_HDF5_TIMEOUT_S", "1")
    with pytest.raises(SessionError, match="still reading it after 1 s"):
        run_guarded(f, time.sleep, 3600)
    with pytest.raises(SessionError, match="RuntimeError: bad symbol table"):
        run_guarded(f, _raise_runtime)


def _segfault() -> None:
    os.kill(os.getpid(), signal.SIGSEGV)  # runs in the guard's child: its own pid


def _raise_runtime() -> None:
    raise RuntimeError("bad symbol table node signature")


def test_hdf5_checksums_are_written_and_detect_a_flipped_data_byte(world: dict, tmp_path: Path) -> None:
    s = world["survey"]
    with h5py.File(s, "r") as f:  # type: ignore[arg-type]
        assert f.id.get_create_plist().get_version()[0] >= 2  # checksummed superblock / object headers
        assert all(f[name].fletcher32 for name in ("signature_nav", "std_nav", "count"))
        offset = f["signature_nav"].id.get_chunk_info(0).byte_offset
    data = bytearray(Path(s).read_bytes())  # type: ignore[arg-type]
    data[offset + 3] ^= 0x01
    bad = tmp_path / "bad.h5"
    bad.write_bytes(bytes(data))
    with pytest.raises(SessionError, match="signature_nav"):
        load_survey(bad)


@pytest.mark.parametrize("special", ["fifo", "symlink-loop", "directory"])
def test_special_inputs_through_the_real_command(world: dict, tmp_path: Path, special: str) -> None:
    path = dict(_specials(world["dir"]))[special]  # type: ignore[arg-type]
    words = {"fifo": "FIFO", "symlink-loop": "symbolic link loop", "directory": "directory"}[special]
    for argv in (
        ["localize", "--survey", str(path), str(world["walk"])],
        ["recover", str(path), "--out", str(tmp_path / "r.mcap")],
        ["convert", str(path), "--out", str(tmp_path / "c.h5")],
        ["session", "info", str(path)],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "magloc_cli", *argv],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=HANG_LIMIT_S,
        )
        assert proc.returncode == 2, (argv, proc.stderr)
        assert proc.stderr.count("\n") == 1 and words in proc.stderr, (argv, proc.stderr)
        assert proc.stderr.startswith(f"magloc {argv[0]}: error: {path}: "), proc.stderr
