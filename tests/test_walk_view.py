"""``magloc walk --view SURVEY``: the viewer extends the recorder's walk command."""

from __future__ import annotations

import magloc_cli


def test_walk_has_a_view_option(capsys) -> None:
    try:
        magloc_cli.main(["walk", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "--view SURVEY" in capsys.readouterr().out


def test_walk_view_with_a_bad_survey_is_one_line_and_records_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "w.mcap"
    code = magloc_cli.main(
        [
            "walk",
            "--port",
            str(tmp_path / "no-port"),
            "--out",
            str(out),
            "--view",
            str(tmp_path / "missing.h5"),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "missing.h5" in err[0] and "no such file" in err[0]
    assert not out.exists()
