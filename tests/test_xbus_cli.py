"""``magloc xbus dump``: text and JSON output, stderr summary, one-line errors with exit code 2."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

import magloc_cli
from recorder import codec, xbus_cli

DATA = Path(__file__).resolve().parent / "data" / "xbus" / "einride-mti-g-710"  # tests/data/README.md


@pytest.fixture
def run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):  # type: ignore[no-untyped-def]
    """Run the real ``magloc`` dispatcher with only the ``xbus`` command registered."""

    def build_parser() -> argparse.ArgumentParser:
        parser = argparse.ArgumentParser(prog="magloc")
        parser.add_argument("-v", "--verbose", action="count", default=0)
        xbus_cli.register(parser.add_subparsers(dest="command", required=True))
        return parser

    monkeypatch.setattr(magloc_cli, "build_parser", build_parser)

    def _run(*argv: str) -> tuple[int, str, str]:
        code = magloc_cli.main(list(argv))
        out, err = capsys.readouterr()
        return code, out, err

    return _run


def _capture(k: int) -> Path:
    return DATA / str(k) / "output.bin"


def test_dump_json_lines_parse(run) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run("xbus", "dump", str(_capture(5)), "--json")
    assert code == 0
    lines = [json.loads(line) for line in out.splitlines()]
    assert len(lines) == 100 and all(line["mid"] == 0x36 for line in lines)
    first = lines[1]["data"]
    assert first["PacketCounter"] == 43799 and first["StatusWord"] == 0x01800005
    assert len(first["MagneticField"]) == 3 and isinstance(first["MagneticField"][0], float)
    assert sum("GnssPvtData" in line["data"] for line in lines) == 3
    assert "100 frames, 0 bad checksums" in err and "0 bytes skipped" in err


def test_dump_text_one_line_per_frame(run) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run("xbus", "dump", str(_capture(1)))
    assert code == 0
    lines = out.splitlines()
    assert len(lines) == 100
    assert lines[0].split()[:3] == ["0", "MTDATA2", "PacketCounter=43398"]
    assert "UtcTime=2019-01-20T13:47:24.121900000Z" in lines[0] and "StatusWord=0x01800007" in lines[0]


def test_dump_counts_corruption_and_decodes_other_messages(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    cfg = codec.Configuration(device_id=0x036008A6, output_mode=6)
    stream = (
        b"junk"
        + codec.device_id_reply(0x036008A6)
        + codec.configuration_reply(cfg)
        + codec.goto_config()[:-1]
        + b"\x00"  # bad checksum
        + codec.error_reply(0x04)
        + codec.output_configuration_reply([(0x1020, 0xFFFF), (0xC020, 100)])
        + codec.mtdata2_frame([(0x1020, 7), (0x7F10, b"\x01\x02")])
    )
    path = tmp_path / "mixed.bin"
    path.write_bytes(stream)
    code, out, err = run("xbus", "dump", str(path), "--json")
    assert code == 0
    got = [json.loads(line) for line in out.splitlines()]
    assert [g["mid"] for g in got] == [0x01, 0x0D, 0x42, 0xC1, 0x36]
    assert got[0]["data"] == {"DeviceID": "036008A6"}
    assert got[1]["data"]["device_id"] == 0x036008A6 and got[1]["data"]["output_mode"] == 6
    assert got[2]["data"]["code"] == 4 and "not implemented" in got[2]["data"]["meaning"]
    assert got[3]["data"]["entries"][1] == {"id": "0xC020", "name": "MagneticField(Float32)", "freq": 100}
    assert got[4]["data"] == {"PacketCounter": 7, "0x7F10": "0102"}
    assert "5 frames, 1 bad checksums" in err and "9 bytes skipped" in err and "2 resyncs" in err
    assert "0 false preambles, 0 false frames" in err


def test_missing_file_is_one_line_exit_2(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run("xbus", "dump", str(tmp_path / "nope.bin"))
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"magloc xbus: error: cannot read {tmp_path / 'nope.bin'}: No such file or directory"
    ]


def test_garbage_file_is_one_line_exit_2(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "garbage.bin"
    path.write_bytes(bytes(range(256)).replace(b"\xfa", b"") * 10)
    code, out, err = run("xbus", "dump", str(path))
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and "no Xbus frame in 2550 bytes" in err


def test_directory_is_one_line_exit_2(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run("xbus", "dump", str(tmp_path))
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith("magloc xbus: error: cannot read")
