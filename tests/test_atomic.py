"""Whole files or none: the temporary-name-and-rename writer."""

import json

import pytest

from cybhand_drake.atomic import is_partial, replacing, write_json, write_text


def test_a_finished_write_replaces_the_file_and_leaves_nothing_else(tmp_path):
    path = tmp_path / "metrics.json"
    path.write_text("old")
    write_json(path, {"status": "ok"})
    assert json.loads(path.read_text()) == {"status": "ok"}
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_a_write_that_fails_halfway_leaves_the_old_file_and_no_partial(tmp_path):
    path = tmp_path / "logs.csv"
    path.write_text("old, whole\n")
    with pytest.raises(KeyboardInterrupt):
        with replacing(path) as tmp:
            tmp.write_text("half of a")
            raise KeyboardInterrupt
    assert path.read_text() == "old, whole\n"
    assert [p.name for p in tmp_path.iterdir()] == ["logs.csv"]


def test_the_temporary_name_keeps_the_extension_and_is_recognised(tmp_path):
    with replacing(tmp_path / "fig4a.png") as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and is_partial(tmp)
        tmp.write_bytes(b"x")
    assert not is_partial(tmp_path / "fig4a.png") and not is_partial(tmp_path / ".hidden.png")


def test_json_is_strict(tmp_path):
    with pytest.raises(ValueError):
        write_json(tmp_path / "m.json", {"rms": float("nan")})
    assert not any(tmp_path.iterdir())
    write_text(tmp_path / "a.txt", "ü")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "ü"
