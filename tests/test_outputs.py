"""No command writes over its own input, over a folder, or over an existing file unless told to."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sessions import SessionError, load_survey
from sessions.outputs import check_output

ROOT = Path(__file__).resolve().parents[1]
MAGLOC = [sys.executable, "-c", "import sys, magloc_cli; sys.exit(magloc_cli.main())"]


def magloc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*MAGLOC, *args], capture_output=True, text=True, cwd=ROOT, timeout=120)


def _csv(path: Path) -> Path:
    path.write_text("position_m,mag_x,mag_y,mag_z\n0.2,1,2,3\n0.7,1,2,3\n1.3,2,2,3\n")
    return path


def test_check_output_refusals(tmp_path: Path) -> None:
    src = _csv(tmp_path / "in.csv")
    with pytest.raises(SessionError, match="is also the input"):
        check_output(src, [src], overwrite=True)
    with pytest.raises(SessionError, match="is also the input"):
        check_output(tmp_path / "sub" / ".." / "in.csv", [src], overwrite=True)
    with pytest.raises(SessionError, match="exists; pass --overwrite"):
        check_output(src, [tmp_path / "other.csv"])
    assert check_output(src, [tmp_path / "other.csv"], overwrite=True) == src
    with pytest.raises(SessionError, match="is a folder"):
        check_output(tmp_path, [], overwrite=True)
    with pytest.raises(SessionError, match="does not exist"):
        check_output(tmp_path / "no" / "o.h5")
    assert check_output(tmp_path / "o.h5", [src]) == tmp_path / "o.h5"
    with pytest.raises(SessionError, match="this command writes HDF5, not MCAP: name it w.h5"):
        check_output(tmp_path / "w.mcap")
    with pytest.raises(SessionError, match="this command writes MCAP, not HDF5: name it w.mcap"):
        check_output(tmp_path / "w.H5", writes="MCAP")
    assert check_output(tmp_path / "w.dat", writes="MCAP") == tmp_path / "w.dat"  # other names are fine


def _one_error_line(done: subprocess.CompletedProcess[str], command: str, message: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"magloc {command}: error: "), done.stderr
    assert message in lines[0]


def test_import_survey_never_writes_over_its_input(tmp_path: Path) -> None:
    src = _csv(tmp_path / "in.csv")
    before = src.read_bytes()
    args = ("import", "survey", str(src), "--cell-length", "1", "--unit", "uT")
    _one_error_line(magloc(*args, "--out", str(src), "--overwrite"), "import", "is also the input")
    assert src.read_bytes() == before


def test_existing_outputs_need_overwrite_and_are_kept_without_it(tmp_path: Path) -> None:
    src = _csv(tmp_path / "in.csv")
    out = tmp_path / "s.h5"
    args = ("import", "survey", str(src), "--cell-length", "1", "--unit", "uT", "--out", str(out))
    assert magloc(*args).returncode == 0
    first = out.read_bytes()
    _csv(src).write_text(src.read_text() + "1.6,9,9,9\n")
    _one_error_line(magloc(*args), "import", "exists; pass --overwrite")
    assert out.read_bytes() == first
    assert magloc(*args, "--overwrite").returncode == 0
    assert load_survey(out).count.tolist() == [2, 2]
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["walk", "--port", "/dev/magloc-no-such-port"], "earlier.mcap"),
        (["walk", "--port", "/dev/magloc-no-such-port", "--view", "{tmp}/in.csv"], "earlier.mcap"),
        (["simulate", "survey", "--cells", "5"], "earlier.h5"),
        (["convert", "{tmp}/in.csv"], "earlier.h5"),
    ],
)
def test_recordings_and_conversions_refuse_an_existing_out_before_doing_anything(
    tmp_path: Path, argv: list[str], name: str
) -> None:
    _csv(tmp_path / "in.csv")
    earlier = tmp_path / name
    earlier.write_bytes(b"an earlier recording")
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    done = magloc(*args, "--out", str(earlier))
    _one_error_line(done, argv[0], "exists; pass --overwrite")
    assert earlier.read_bytes() == b"an earlier recording"


def test_out_in_a_missing_folder_or_a_folder_is_one_line_and_leaves_no_temporary(tmp_path: Path) -> None:
    src = _csv(tmp_path / "in.csv")
    args = ("import", "survey", str(src), "--cell-length", "1", "--unit", "uT", "--overwrite")
    _one_error_line(magloc(*args, "--out", str(tmp_path / "no" / "s.h5")), "import", "does not exist")
    _one_error_line(magloc(*args, "--out", str(tmp_path)), "import", "is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]


def test_an_out_that_is_a_symlink_loop_is_one_line(tmp_path: Path) -> None:
    import os

    loop = tmp_path / "loop.h5"
    os.symlink(loop, loop)
    done = subprocess.run(
        [sys.executable, "-m", "magloc_cli", "simulate", "survey", "--cells", "5", "--out", str(loop)],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
        timeout=60,
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "symbolic link to nothing (or a loop)" in done.stderr
