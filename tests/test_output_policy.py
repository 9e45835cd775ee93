"""The output policy (issue 23): no write through a link, no output that replaces what is not a file.

Every file polarwater writes goes through :func:`polarwater_detector.fileio.write_atomic`,
which writes only to a new path or over a regular file; the folder lock is never a link.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from polarwater_detector import fileio
from polarwater_detector.errors import OutputError
from polarwater_experiments import cli


def run_cli(argv: list[str]) -> int:
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def error_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


@pytest.fixture
def elsewhere(tmp_path: Path) -> Path:
    """A file outside the output folder that a link points at."""
    victim = tmp_path / "elsewhere" / "precious.txt"
    victim.parent.mkdir()
    victim.write_text("precious")
    return victim


# --- write_atomic ------------------------------------------------------------------------


def test_a_link_to_a_file_elsewhere_is_not_written_through_or_replaced(tmp_path, elsewhere):
    link = tmp_path / "out" / "model.npz"
    link.parent.mkdir()
    link.symlink_to(elsewhere)
    with pytest.raises(OutputError, match=r"model\.npz: is a symbolic link, not a regular file") as info:
        fileio.write_bytes(link, b"new")
    assert "\n" not in str(info.value)
    assert link.is_symlink() and elsewhere.read_text() == "precious"
    assert sorted(p.name for p in link.parent.iterdir()) == ["model.npz"]  # no temp file left


def test_a_dangling_link_is_refused_and_creates_nothing(tmp_path):
    target = tmp_path / "nowhere" / "created.txt"
    link = tmp_path / "report.json"
    link.symlink_to(target)
    with pytest.raises(OutputError, match="is a symbolic link"):
        fileio.write_text(link, "x")
    assert not target.exists() and not target.parent.exists()


def test_a_named_pipe_is_not_replaced_by_a_file(tmp_path):
    pipe = tmp_path / "stream"
    os.mkfifo(pipe)
    with pytest.raises(OutputError, match="stream: is a named pipe, not a regular file"):
        fileio.write_json(pipe, {"a": 1})
    assert fileio.file_kind(os.lstat(pipe).st_mode) == "a named pipe"


def test_a_character_device_is_refused_up_front():
    with pytest.raises(OutputError, match="/dev/null: is a character device, not a regular file"):
        fileio.check_output_file("/dev/null")
    with pytest.raises(OutputError, match="/dev/null: is a character device"):
        fileio.check_target("/dev/null")


def test_a_link_put_in_place_during_the_write_is_not_renamed_over(tmp_path, elsewhere):
    """The target is looked at again (``lstat``) just before the rename."""
    target = tmp_path / "model.npz"

    def write_while_swapped(handle):
        handle.write(b"new")
        target.symlink_to(elsewhere)  # an attacker's link appears while we write

    with pytest.raises(OutputError, match="is a symbolic link"):
        fileio.write_atomic(target, write_while_swapped)
    assert target.is_symlink() and elsewhere.read_text() == "precious"
    assert not [p for p in tmp_path.iterdir() if fileio.is_temp_file(p)]


def test_a_regular_file_and_a_new_path_are_written(tmp_path):
    old = tmp_path / "old.txt"
    old.write_text("old")
    fileio.write_text(old, "new")
    fileio.write_text(tmp_path / "sub" / "new.txt", "new")
    assert old.read_text() == "new" and (tmp_path / "sub" / "new.txt").read_text() == "new"


def test_an_empty_output_path_is_refused():
    with pytest.raises(OutputError, match="the output path is empty"):
        fileio.check_output_file("")
    with pytest.raises(OutputError, match="the output folder is empty"):
        fileio.ensure_folder("")


# --- the folder lock ---------------------------------------------------------------------


def test_a_lock_that_links_to_a_file_elsewhere_is_refused(tmp_path, elsewhere):
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / fileio.LOCK_NAME).symlink_to(elsewhere)
    with pytest.raises(OutputError, match=r"\.polarwater\.lock: lock file is a symbolic link"):
        with fileio.folder_lock(folder):
            pass
    assert elsewhere.read_text() == "precious"
    assert (folder / fileio.LOCK_NAME).is_symlink()


def test_a_dangling_lock_link_creates_nothing_outside_the_folder(tmp_path):
    folder = tmp_path / "data"
    folder.mkdir()
    outside = tmp_path / "outside.txt"
    (folder / fileio.LOCK_NAME).symlink_to(outside)
    with pytest.raises(OutputError, match="lock file is a symbolic link"):
        with fileio.folder_lock(folder):
            pass
    assert not outside.exists()


def test_a_lock_that_is_a_hard_link_or_a_pipe_is_refused(tmp_path, elsewhere):
    hard = tmp_path / "hard"
    hard.mkdir()
    os.link(elsewhere, hard / fileio.LOCK_NAME)
    with pytest.raises(OutputError, match="lock file is a hard link"):
        with fileio.folder_lock(hard):
            pass
    assert elsewhere.read_text() == "precious"
    pipe = tmp_path / "pipe"
    pipe.mkdir()
    os.mkfifo(pipe / fileio.LOCK_NAME)
    with pytest.raises(OutputError, match="lock file is a named pipe"):
        with fileio.folder_lock(pipe):
            pass


# --- the command line --------------------------------------------------------------------


def test_render_into_a_folder_whose_lock_is_a_link_is_exit_2(tiny_scene, tmp_path, elsewhere, capsys):
    scene = tmp_path / "tiny.yaml"
    scene.write_text(json.dumps(tiny_scene(drive={"frames": 2})))
    out = tmp_path / "data"
    out.mkdir()
    (out / fileio.LOCK_NAME).symlink_to(elsewhere)
    assert run_cli(["render", str(scene), "--out", str(out), "-q"]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and str(out / fileio.LOCK_NAME) in lines[0] and "symbolic link" in lines[0]
    assert elsewhere.read_text() == "precious"


@pytest.fixture(scope="module")
def detector_data(tmp_path_factory):
    from polarwater_detector.testing import SyntheticCamera, write_dataset

    root = tmp_path_factory.mktemp("policy")
    data = write_dataset(root / "data", SyntheticCamera(), frames=2, seed=5)
    model = root / "model.npz"
    assert cli.main(["train", str(data), "--seq", "synth", "--out", str(model), "-q"]) == 0
    return data, model


def test_train_and_evaluate_outputs_that_are_links_are_exit_2(detector_data, tmp_path, elsewhere, capsys):
    data, model = detector_data
    link = tmp_path / "model.npz"
    link.symlink_to(elsewhere)
    assert run_cli(["train", str(data), "--seq", "synth", "--out", str(link), "-q"]) == 2
    expected = (
        f"{link}: is a symbolic link, not a regular file; polarwater writes only regular files or new paths"
    )
    assert error_lines(capsys)[-1].endswith(expected)
    null_link = tmp_path / "null.json"
    null_link.symlink_to(os.devnull)
    assert run_cli(["evaluate", str(model), str(data), "--seq", "synth", "--json", str(null_link)]) == 2
    assert "is a symbolic link" in error_lines(capsys)[-1]
    assert null_link.is_symlink() and elsewhere.read_text() == "precious"


@pytest.mark.parametrize("command", ["predict", "train", "evaluate", "render"])
def test_an_empty_out_is_one_line_exit_2(tiny_scene, detector_data, tmp_path, command, capsys, monkeypatch):
    data, model = detector_data
    scene = tmp_path.parent / f"{tmp_path.name}-tiny.yaml"
    scene.write_text(json.dumps(tiny_scene(drive={"frames": 2})))
    monkeypatch.chdir(tmp_path)  # where an empty path would write
    argv = {
        "predict": ["predict", str(model), str(data / "video_synth"), "--out", ""],
        "train": ["train", str(data), "--seq", "synth", "--out", ""],
        "evaluate": ["evaluate", str(model), str(data), "--seq", "synth", "--json", ""],
        "render": ["render", str(scene), "--out", ""],
    }[command]
    assert run_cli(argv) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and "''" in lines[0] and lines[0].startswith("polarwater: error: ")
    assert not list(tmp_path.iterdir())


# --- predict: one output per input -------------------------------------------------------


@pytest.mark.parametrize(
    "names",
    [
        ("left_cam_000000001.png", "right_cam_000000001.png"),
        ("frame.png", "img_000000000.png"),
        ("img_000000003.png", "img_000000003.ppm"),
    ],
)
def test_predict_inputs_that_map_to_one_output_are_refused_before_writing(
    detector_data, tmp_path, names, capsys
):
    import shutil

    data, model = detector_data
    frames = tmp_path / "frames"
    frames.mkdir()
    first = sorted((data / "video_synth").iterdir())[0]
    for name in names:
        shutil.copy(first, frames / name)
    out = tmp_path / "pred"
    assert run_cli(["predict", str(model), str(frames), "--out", str(out), "-q"]) == 2
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and "would both be written as frame" in lines[0]
    assert all(name in lines[0] for name in names) and str(frames) in lines[0]
    assert "frames written" not in captured.out and not out.exists()


def test_predict_names_distinct_frames_distinctly(detector_data, tmp_path):
    from polarwater_detector.images import folder_frames

    frames = tmp_path / "frames"
    frames.mkdir()
    for name in ("frame.png", "img_000000005.png", "other.png"):
        (frames / name).write_bytes(b"")
    assert [name for name, _ in folder_frames(frames)] == ["img_000000000", "img_000000005", "img_000000002"]


# --- the report embeds only its own regular files ----------------------------------------


def test_the_report_never_embeds_a_linked_figure(tmp_path, caplog):
    import base64

    from polarwater_experiments.report import write_report

    secret = tmp_path / "elsewhere" / "id_rsa"
    secret.parent.mkdir()
    secret.write_bytes(b"-----BEGIN PRIVATE KEY----- do not share")
    (tmp_path / "elsewhere" / "sky_polarization.png").write_bytes(b"sky from elsewhere")
    out = tmp_path / "results"
    out.mkdir()
    (out / "examples.png").symlink_to(secret)
    (out / "sky").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    with caplog.at_level("WARNING"):
        page, markdown = write_report(out)
    text = page.read_text() + markdown.read_text()
    for leaked in (secret.read_bytes(), b"sky from elsewhere"):
        assert base64.b64encode(leaked).decode() not in text
    assert f"{out / 'examples.png'}: not embedded in the report, it is a symbolic link" in caplog.text
    assert (
        "sky_polarization.png: not embedded in the report, it lies outside the results folder" in caplog.text
    )


def test_the_report_embeds_its_own_figure(tmp_path):
    import base64

    from polarwater_experiments.report import write_report

    out = tmp_path / "results"
    out.mkdir()
    (out / "examples.png").write_bytes(b"our own figure")
    page, _ = write_report(out)
    assert base64.b64encode(b"our own figure").decode() in page.read_text()
