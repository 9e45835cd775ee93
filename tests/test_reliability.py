"""Reliability: nothing silently wrong, nothing lost, no traceback for what a user did.

Each section is one class of issue 11: atomic and checked writes (full disk, kill -9),
user errors as one line with exit 2 versus bugs with a traceback, messages that name the
file and key, physical ranges in the scene schema, the output-folder lock, and resume
that verifies hashes. Rendering tests are marked ``slow`` and use tiny frames.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from polarwater_detector import fileio
from polarwater_detector.errors import (
    ConfigError,
    DataError,
    FolderBusyError,
    MissingFileError,
    OutputError,
    PolarwaterError,
)
from polarwater_detector.layout import FORMAT_VERSION
from polarwater_experiments import cli

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def run_cli(argv: list[str]) -> int:
    try:
        return cli.main(argv)
    except SystemExit as exc:  # argparse exits by itself on bad arguments
        return int(exc.code or 0)


def error_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


# --- a small full file system ------------------------------------------------------------


@pytest.fixture
def full_disk(tmp_path, monkeypatch):
    """A folder on a 64 KiB tmpfs (as root), else one whose writes fail with ENOSPC."""
    mount = tmp_path / "tiny"
    mount.mkdir()
    if os.geteuid() == 0:
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True
        )
        if done.returncode == 0:
            yield mount
            subprocess.run(["umount", "-l", str(mount)], check=False)
            return
    real_open = open

    class FullHandle:
        def __init__(self, handle):
            self._handle = handle

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name):
            return getattr(self._handle, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._handle.close()

    def fake_open(path, mode="r", *args, **kwargs):
        handle = real_open(path, mode, *args, **kwargs)
        if ("w" in mode or "x" in mode) and str(path).startswith(str(mount)):
            return FullHandle(handle)
        return handle

    monkeypatch.setattr("builtins.open", fake_open)
    yield mount


def fill(folder: Path) -> None:
    """Fill the tiny file system (for the tmpfs variant)."""
    with contextlib.suppress(OSError), open(folder / "ballast", "wb") as handle:
        while True:
            handle.write(b"\0" * 4096)
            handle.flush()


# --- atomic, checked writes --------------------------------------------------------------


def test_write_atomic_returns_the_hash_of_what_reached_the_disk(tmp_path):
    path = tmp_path / "a" / "b.json"
    digest = fileio.write_json(path, {"x": 1})
    assert digest == fileio.sha256_file(path)
    assert json.loads(path.read_text()) == {"x": 1}
    assert [p.name for p in path.parent.iterdir()] == ["b.json"]  # no temp file left


def test_failed_write_keeps_the_old_file_and_leaves_no_temp_file(tmp_path):
    path = tmp_path / "model.npz"
    path.write_bytes(b"good model")

    def half_then_fail(handle):
        handle.write(b"frag")
        raise RuntimeError("writer bug")

    with pytest.raises(RuntimeError):
        fileio.write_atomic(path, half_then_fail)
    assert path.read_bytes() == b"good model"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz"]


def test_full_disk_is_an_output_error_and_keeps_the_old_file(full_disk):
    path = full_disk / "model.npz"
    fileio.write_bytes(path, b"good model")
    fill(full_disk)
    with pytest.raises(OutputError, match=r"model\.npz: cannot write \(No space left on device\)"):
        fileio.write_npz(path, {"a": np.zeros(100_000)})
    assert path.read_bytes() == b"good model"
    assert not [p for p in full_disk.iterdir() if fileio.is_temp_file(p)]


def test_unencodable_image_is_refused_not_ignored(tmp_path):
    with pytest.raises(ValueError, match="could not encode"):  # a bug: traceback, not exit 2
        fileio.write_image(tmp_path / "x.png", np.zeros((4, 4, 5), np.float64))
    assert not list(tmp_path.iterdir())


def test_json_writes_refuse_nan(tmp_path):
    with pytest.raises(ValueError):
        fileio.write_json(tmp_path / "c.json", {"cx": float("nan")})
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("make", ["file", "folder"])
def test_output_in_the_way(tmp_path, make):
    blocker = tmp_path / "out"
    if make == "file":
        blocker.write_text("I am a file")
        with pytest.raises(OutputError, match="not a folder"):
            fileio.ensure_folder(blocker)
        with pytest.raises(OutputError, match="out: exists and is not a folder"):
            fileio.write_text(blocker / "x.txt", "x")
        with pytest.raises(OutputError, match="a parent of this folder is a file"):
            fileio.write_text(blocker / "sub" / "x.txt", "x")
    else:
        blocker.mkdir()
        with pytest.raises(OutputError, match="is a folder"):
            fileio.write_text(blocker, "x")


def test_read_only_folder(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders; the tmpfs test covers a failing disk")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="Permission denied"):
            fileio.write_text(folder / "x.txt", "x")
    finally:
        folder.chmod(0o700)


KILL_WRITER = textwrap.dedent(
    """
    import sys, numpy as np
    from polarwater_detector import fileio
    def slow(handle):
        handle.write(b"fragment")
        handle.flush()
        print("writing", flush=True)
        sys.stdin.readline()          # the parent kills us here, mid-write
        np.save(handle, np.zeros(10))
    fileio.write_atomic(sys.argv[1], slow)
    """
)


def test_kill_9_during_a_model_write_leaves_the_old_model(tmp_path):
    path = tmp_path / "model.npz"
    path.write_bytes(b"good model")
    child = subprocess.Popen(
        [sys.executable, "-c", KILL_WRITER, str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None and child.stdout.readline().strip() == "writing"  # deterministic
    child.kill()
    child.wait()
    assert path.read_bytes() == b"good model"
    stale = [p for p in tmp_path.iterdir() if fileio.is_temp_file(p)]
    assert len(stale) == 1  # the dead writer's temp file, hidden, next to the model
    fileio.write_bytes(path, b"new model")  # the next write removes it
    assert path.read_bytes() == b"new model"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz"]


# --- reads that name the file ------------------------------------------------------------


@pytest.mark.parametrize(
    "content,expect,needle",
    [
        (b"\xff\xfe{}", dict, "not UTF-8"),
        (b'{"files": {', dict, "not valid JSON"),
        (b"[1, 2]", dict, "must be a JSON object, got list"),
        (b'"text"', dict, "must be a JSON object, got str"),
        (b"", dict, "not valid JSON"),
    ],
)
def test_read_json_names_the_file(tmp_path, content, expect, needle):
    path = tmp_path / "manifest.json"
    path.write_bytes(content)
    with pytest.raises(DataError, match=needle) as info:
        fileio.read_json(path, "manifest", expect)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_read_missing_and_folder(tmp_path):
    with pytest.raises(MissingFileError, match="scene file not found"):
        fileio.read_text(tmp_path / "nope.yaml", "scene file")
    with pytest.raises(DataError, match="is a folder"):
        fileio.read_text(tmp_path, "scene file")


# --- the output-folder lock --------------------------------------------------------------


def test_second_holder_is_told_who_holds_the_folder(tmp_path):
    with fileio.folder_lock(tmp_path):
        holder = subprocess.run(
            [
                sys.executable,
                "-c",
                "import sys; from polarwater_detector import fileio\n"
                "try:\n    with fileio.folder_lock(sys.argv[1]): pass\n"
                "except Exception as e: print(type(e).__name__, e)",
                str(tmp_path),
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        assert holder.startswith("FolderBusyError") and f"process {os.getpid()}" in holder
    with fileio.folder_lock(tmp_path, wait_s=0.5):  # released on exit
        pass
    assert not (tmp_path / fileio.LOCK_NAME).exists()  # and its file removed


def test_lock_is_released_by_kill_9(tmp_path):
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from polarwater_detector import fileio\n"
            "with fileio.folder_lock(sys.argv[1]):\n    print('locked', flush=True); sys.stdin.readline()",
            str(tmp_path),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None and child.stdout.readline().strip() == "locked"
    with pytest.raises(FolderBusyError):
        with fileio.folder_lock(tmp_path):
            pass
    child.kill()
    child.wait()
    with fileio.folder_lock(tmp_path, wait_s=2.0):
        pass


# --- the command line: user errors vs bugs -----------------------------------------------


def test_internal_bug_shows_a_traceback_and_exits_1(monkeypatch, capsys):
    def broken(args):
        return np.zeros(3) + np.zeros(4)  # a broadcasting bug, a ValueError

    monkeypatch.setattr(cli.cli_simulator, "cmd_verify", broken)
    assert run_cli(["verify", "anything"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "operands could not be broadcast" in err and "internal error" in err


def test_user_error_is_one_line_exit_2_and_debug_shows_the_traceback(tmp_path, capsys):
    missing = tmp_path / "missing"
    assert run_cli(["verify", str(missing)]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("polarwater: error: ") and str(missing) in lines[0]
    assert run_cli(["verify", str(missing), "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("polarwater: error: ")


def test_every_user_error_is_a_polarwater_error():
    for kind in (ConfigError, DataError, MissingFileError, OutputError, FolderBusyError):
        assert issubclass(kind, PolarwaterError)


def test_verbosity_flags(capsys):
    import logging

    parser = cli.build_parser()
    for argv, level in (([], "INFO"), (["-v"], "DEBUG"), (["-q"], "WARNING"), (["-qq"], "ERROR")):
        args = parser.parse_args([*argv, "verify", "x"])
        assert logging.getLevelName(cli.log_level(args.verbose, args.quiet)) == level
    args = parser.parse_args(["verify", "x", "-q", "--debug"])  # after the subcommand too
    assert args.quiet == 1 and args.debug


# --- the scene schema: finite, physical, the right types ---------------------------------


def write_scene(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scene.yaml"
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize(
    "body,needle",
    [
        ("camera: {cx: .nan}", "camera.cx: Input should be a finite number"),
        ("camera: {cx: 1.0e30}", "camera.cx"),
        ("camera: {cx: 2000}", "cx = 2000.0 must lie inside the image"),
        ("camera: {exposure: .inf}", "camera.exposure"),
        ("camera: {exposure: 1.0e9}", "camera.exposure"),
        ("camera: {focal_px: 1.0e-9}", "camera.focal_px"),
        ("camera: {focal_px: .inf}", "camera.focal_px"),
        ("camera: {focal_px: 5}", "field of view"),
        ("puddles: {diameter_m: {min: .nan, max: 2}}", "puddles.diameter_m.min"),
        ("puddles: {diameter_m: {min: -5, max: 2}}", "puddles.diameter_m"),
        ("puddles: {distance_m: {min: 3, max: .inf}}", "puddles.distance_m.max"),
        ("puddles: {lateral_m: {min: -1.0e9, max: 1}}", "puddles.lateral_m"),
        ("objects: {tree_offset_m: {min: 1, max: 1.0e6}}", "objects.tree_offset_m"),
        ("drive: {start_m: .nan}", "drive.start_m"),
        ("drive: {start_m: 1.0e12}", "drive.start_m"),
        ("drive: {frames: 1000, speed_mps: 60, fps: 1}", "beyond ground.length_m"),
        ("camera: {noise: {full_well_e: .inf}}", "camera.noise.full_well_e"),
        ("sky: {sun: {latitude_deg: 1, longitude_deg: 2, time_utc: noon}}", "ISO 8601"),
        ("camera: [1, 2]", "camera: Input should be a valid dictionary"),
    ],
)
def test_scene_values_that_would_render_garbage_are_refused(tmp_path, body, needle):
    from polarwater_simulator.scene_config import load_scene

    path = write_scene(tmp_path, f"name: t\n{body}\n")
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(str(path)) and needle in message and "\n" not in message


@pytest.mark.parametrize(
    "text,needle",
    [
        ("- [name, t]\n- [seed, 1]\n", "must be a YAML mapping of keys, got a list"),
        ("just a string\n", "got a string"),
        ("name: t\ncamera: [1, 2]\n", "camera: expected a mapping of keys, got a list"),
    ],
)
def test_wrong_yaml_shapes_are_refused(tmp_path, text, needle):
    from polarwater_simulator.scene_config import load_scene

    path = write_scene(tmp_path, text)
    with pytest.raises(ConfigError, match=needle):
        load_scene(path, {"camera": {"width": 64, "height": 32}})


def test_non_utf8_scene_names_the_file(tmp_path):
    from polarwater_simulator.scene_config import load_scene

    path = tmp_path / "scene.yaml"
    path.write_bytes(b"name: t\n# caf\xe9\n")
    with pytest.raises(DataError, match=r"scene\.yaml: scene file is not UTF-8"):
        load_scene(path)


def test_out_of_range_override_is_blamed_on_the_option(tmp_path, capsys):
    path = write_scene(tmp_path, "name: t\n")
    assert run_cli(["render", str(path), "--out", str(tmp_path / "o"), "--frames", "200000"]) == 2
    line = error_lines(capsys)[-1]
    assert "--frames (sets drive.frames of" in line


# --- resume checks hashes; nothing damaged or stray is blessed ---------------------------


@pytest.fixture(scope="session")
def tiny_config(tiny_scene):
    """Parse the tiny scene with top-level ``changes``."""
    from polarwater_simulator.scene_config import parse_scene

    return lambda **changes: parse_scene(tiny_scene(**changes))


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file's bytes, timings.json and the lock file aside."""
    from polarwater_simulator.manifest import dataset_files

    return {rel: (folder / rel).read_bytes() for rel in dataset_files(folder)}


@pytest.fixture(scope="module")
def pristine(tiny_config, mi, tmp_path_factory):
    from polarwater_simulator.generate import generate

    out = tmp_path_factory.mktemp("pristine")
    summary = generate(tiny_config(), out, mi.variant(), progress=False)
    assert summary.rendered == [0, 1, 2]
    return out


@pytest.fixture
def copy(pristine, tmp_path):
    import shutil

    target = tmp_path / "data"
    shutil.copytree(pristine, target)
    return target


def test_damaged_frames_are_rendered_again_and_strays_never_blessed(tiny_config, mi, pristine, copy, caplog):
    from polarwater_simulator.dataset import frame_paths
    from polarwater_simulator.generate import generate
    from polarwater_simulator.manifest import read_manifest, verify

    f0, f2 = frame_paths("tiny", 0, "png"), frame_paths("tiny", 2, "png")
    png = copy / f0["image"]
    png.write_bytes(png.read_bytes()[: len(png.read_bytes()) // 2])  # truncated PNG
    npz = copy / f0["stokes_left"]
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0x40  # one flipped bit in the compressed payload
    npz.write_bytes(bytes(data))
    (copy / f2["meta"]).write_bytes(b"")  # emptied metadata
    strays = [".hidden", "video_tiny/extra.png", "gt/tiny/manifest.json", "meta/tiny/timings.json"]
    for rel in strays:
        (copy / rel).write_text("{}")
    (copy / "timings.json").write_text('{"frames": {"tiny/0": ')  # truncated
    scene = copy / "meta" / "tiny" / "scene.json"
    scene.write_bytes(scene.read_bytes()[:40])  # truncated: the manifest vouches for the scene
    assert sorted(verify(copy)["corrupted"]) == sorted(
        [f0["image"], f0["stokes_left"], f2["meta"], "meta/tiny/scene.json"]
    )

    with caplog.at_level("WARNING"):
        summary = generate(tiny_config(), copy, mi.variant(), progress=False)
    assert summary.rendered == [0, 2] and summary.skipped == [1] and summary.damaged == [0, 2]
    assert "rendered 2 frame(s) (2 to replace damaged files), skipped 1 complete" in summary.line(copy)
    messages = " ".join(r.getMessage() for r in caplog.records)
    assert "4 file(s)" in messages and "not in manifest.json" in messages
    after = snapshot(copy)
    for rel in strays:
        assert after.pop(rel) == b"{}"
    assert after == snapshot(pristine)  # byte-identical repair
    assert read_manifest(copy) == read_manifest(pristine)
    assert verify(copy) == {"missing": [], "corrupted": [], "unlisted": sorted(strays)}
    assert set(json.loads((copy / "timings.json").read_text())["frames"]) == {"tiny/0", "tiny/2"}


CALIBRATION_640 = {
    "fx": 360.0,
    "fy": 360.0,
    "cx": 319.5,
    "cy": 179.5,
    "baseline_m": 0.12,
    "width": 640,
    "height": 360,
}
"""A valid calibration.json of a 640x360 rig, which the calibration tests damage one key at a time."""

MANIFEST_VERSION = b'{"format_version": ' + str(FORMAT_VERSION).encode()  # the manifest's current version


@pytest.mark.parametrize("content", [b"[]", MANIFEST_VERSION + b', "files": []}', b'{"files": {', b"\xff"])
def test_an_unusable_manifest_trusts_nothing(tiny_config, pristine, copy, content, caplog):
    from polarwater_simulator.generate import pending_frames
    from polarwater_simulator.manifest import Manifest

    (copy / "manifest.json").write_bytes(content)
    with caplog.at_level("WARNING"):
        manifest = Manifest.resume(copy)
    assert manifest.previous == {}
    assert "manifest.json" in caplog.text and "rendered again" in caplog.text
    todo, done, damaged = pending_frames(tiny_config(), manifest)
    assert todo == [0, 1, 2] and done == [] and damaged == []


@pytest.mark.parametrize(
    "content,needle",
    [
        (b"[]", "manifest must be a JSON object, got list"),
        (MANIFEST_VERSION + b', "files": {"../x": "' + b"0" * 64 + b'"}}', "not a path inside"),
        (MANIFEST_VERSION + b', "files": {"a": 5}}', "not a sha256 digest"),
        (MANIFEST_VERSION + b', "files": {', "not valid JSON"),
        (b"\xff\xfe", "not UTF-8"),
    ],
)
def test_verify_of_a_bad_manifest_is_one_line_exit_2(pristine, copy, content, needle, capsys):
    (copy / "manifest.json").write_bytes(content)
    assert run_cli(["verify", str(copy)]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and needle in lines[0] and "manifest.json" in lines[0]


def test_verify_sees_dot_files_and_nested_manifests(pristine, copy):
    from polarwater_simulator.manifest import verify

    (copy / ".sneaky").write_text("x")
    (copy / "gt" / "tiny" / "timings.json").write_text("x")
    assert verify(copy)["unlisted"] == [".sneaky", "gt/tiny/timings.json"]


def test_other_scene_is_refused_even_when_scene_json_is_damaged(tiny_config, pristine, copy):
    from polarwater_simulator.generate import generate

    (copy / "meta/tiny/scene.json").write_bytes(b"{")
    with pytest.raises(ConfigError, match="different scene configuration .per its manifest.json"):
        generate(tiny_config(seed=4), copy, "llvm_ad_spectral_polarized", progress=False)
    (copy / "meta/tiny/scene.json").unlink()
    with pytest.raises(ConfigError, match="different scene"):
        generate(tiny_config(seed=4), copy, "llvm_ad_spectral_polarized", progress=False)


def test_hand_edited_scene_json_does_not_make_old_frames_trusted(tiny_config, pristine, copy):
    from polarwater_simulator.generate import _check_same_scene
    from polarwater_simulator.manifest import read_manifest

    other = tiny_config(seed=4)
    fileio.write_json(copy / "meta/tiny/scene.json", other.model_dump(mode="json"))  # now "matches"
    assert not _check_same_scene(other, copy, read_manifest(copy))  # the manifest lists another
    with pytest.raises(ConfigError, match="different scene"):
        _check_same_scene(tiny_config(), copy, read_manifest(copy))


# --- the output folder: lock, a file in the way, read-only, full ---------------------------


def test_second_render_into_a_locked_folder_says_who_holds_it(tiny_config, tmp_path):
    from polarwater_simulator.generate import generate

    with fileio.folder_lock(tmp_path):
        with pytest.raises(FolderBusyError, match=f"in use by process {os.getpid()}"):
            generate(tiny_config(), tmp_path, "llvm_ad_spectral_polarized", progress=False)
    assert not (tmp_path / "meta").exists()  # nothing touched


def test_render_out_that_is_a_file_is_exit_2(tiny_scene, tmp_path, capsys):
    scene = tmp_path / "tiny.yaml"
    scene.write_text(json.dumps(tiny_scene()))
    target = tmp_path / "out"
    target.write_text("precious")
    assert run_cli(["render", str(scene), "--out", str(target)]) == 2
    assert error_lines(capsys)[-1] == f"polarwater: error: {target}: exists and is not a folder"
    assert target.read_text() == "precious"


@pytest.fixture
def read_only_folder(tmp_path):
    """A read-only file system (as root), else a folder without write permission."""
    folder = tmp_path / "ro"
    folder.mkdir()
    if os.geteuid() == 0:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(folder)])
        if done.returncode == 0:
            yield folder
            subprocess.run(["umount", "-l", str(folder)], check=False)
            return
        pytest.skip("cannot mount a read-only tmpfs")
    folder.chmod(0o500)
    yield folder
    folder.chmod(0o700)


def test_render_into_a_read_only_file_system_is_exit_2(tiny_scene, read_only_folder, tmp_path, capsys):
    scene = tmp_path / "tiny.yaml"
    scene.write_text(json.dumps(tiny_scene()))
    assert run_cli(["render", str(scene), "--out", str(read_only_folder / "data")]) == 2
    line = error_lines(capsys)[-1]
    assert str(read_only_folder / "data") in line and ("Read-only" in line or "Permission" in line)


def test_render_on_a_full_disk_is_exit_2_and_leaves_no_fragment(tiny_scene, mi, tmp_path, capsys):
    from polarwater_simulator.manifest import read_manifest

    if os.geteuid() != 0:
        pytest.skip("needs a small tmpfs (root)")
    mount = tmp_path / "tiny"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=40k", "tmpfs", str(mount)]).returncode:
        pytest.skip("cannot mount a tmpfs")
    try:
        scene = tmp_path / "tiny.yaml"
        scene.write_text(json.dumps(tiny_scene()))
        assert run_cli(["render", str(scene), "--out", str(mount)]) == 2
        line = error_lines(capsys)[-1]
        assert "No space left on device" in line and str(mount) in line
        assert not [p for p in mount.rglob(".*") if fileio.is_temp_file(p)]
        listed = read_manifest(mount)  # lists the sequence files, never the frame that did not fit
        assert "meta/tiny/scene.json" in listed and not any(rel.startswith("video_") for rel in listed)
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


# --- Ray: an unreachable --address fails fast and names it --------------------------------


def test_ray_address_that_refuses_is_named_within_seconds(tiny_config, tmp_path):
    import time

    pytest.importorskip("ray")
    from polarwater_detector.errors import ClusterError
    from polarwater_simulator.generate import generate

    start = time.monotonic()
    with pytest.raises(ClusterError, match=r"--address 127\.0\.0\.1:9: no Ray cluster answers there"):
        generate(tiny_config(), tmp_path, "llvm_ad_spectral_polarized", backend="ray", address="127.0.0.1:9")
    assert time.monotonic() - start < 15


def test_ray_address_that_accepts_but_never_answers_is_bounded():
    import socket
    import time

    pytest.importorskip("ray")
    from polarwater_detector.errors import ClusterError
    from polarwater_simulator.generate import probe_ray_cluster

    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"127.0.0.1:{server.getsockname()[1]}"
        start = time.monotonic()
        with pytest.raises(ClusterError, match=f"--address {address}: no Ray cluster answered within 4 s"):
            probe_ray_cluster(address, timeout_s=4)
        assert time.monotonic() - start < 10


@pytest.mark.parametrize("address", ["nonsense", "host:port", "ray://:1"])
def test_malformed_ray_address(address):
    from polarwater_simulator.generate import check_ray_address

    with pytest.raises(ConfigError, match="expected HOST:PORT"):
        check_ray_address(address)


# --- the detector's inputs and outputs ---------------------------------------------------


@pytest.fixture(scope="module")
def detector_data(tmp_path_factory):
    from polarwater_detector.testing import SyntheticCamera, write_dataset

    root = tmp_path_factory.mktemp("detector")
    data = write_dataset(root / "data", SyntheticCamera(), frames=2, seed=5)
    model = root / "model.npz"
    argv = [
        "train",
        str(data),
        "--seq",
        "synth",
        "--features",
        "sat_l,sat_r,val_l,theta",
        "--out",
        str(model),
    ]
    assert cli.main(argv) == 0
    return data, model


def _first_frame(data: Path) -> Path:
    return sorted((data / "video_synth").iterdir())[0]


def test_grey_frames_are_refused_naming_the_file(detector_data, tmp_path, capsys):
    import shutil

    import cv2

    data = tmp_path / "data"
    shutil.copytree(detector_data[0], data)
    frame = _first_frame(data)
    cv2.imwrite(str(frame), cv2.cvtColor(cv2.imread(str(frame)), cv2.COLOR_BGR2GRAY))
    assert run_cli(["train", str(data), "--seq", "synth", "--out", str(tmp_path / "m.npz")]) == 2
    line = error_lines(capsys)[-1]
    assert str(frame) in line and "grey (one-channel)" in line
    assert not (tmp_path / "m.npz").exists()


def test_grey_stored_as_colour_is_read_with_a_warning(detector_data, tmp_path, caplog):
    import cv2
    from polarwater_detector.images import read_image

    frame = tmp_path / "img_000000000.png"
    grey = cv2.cvtColor(cv2.imread(str(_first_frame(detector_data[0]))), cv2.COLOR_BGR2GRAY)
    cv2.imwrite(str(frame), cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    with caplog.at_level("WARNING"):
        assert read_image(frame).shape[2] == 3
    assert f"{frame}: B = G = R everywhere" in caplog.text


def test_sixteen_bit_frame_is_refused(tmp_path):
    import cv2
    from polarwater_detector.images import read_image

    frame = tmp_path / "img_000000000.png"
    cv2.imwrite(str(frame), np.full((18, 64, 3), 1000, np.uint16))
    with pytest.raises(DataError, match="uint16 image; frames must be 8-bit colour"):
        read_image(frame)


@pytest.mark.parametrize(
    "damage,needle",
    [
        ("truncate", "is not a water-detector model"),
        ("empty", "is not a water-detector model"),
        ("npy", "single .npy array"),
        ("flip", "model"),
    ],
)
def test_damaged_model_is_one_line_exit_2(detector_data, tmp_path, damage, needle, capsys):
    data, model = detector_data
    bad = tmp_path / "model.npz"
    raw = model.read_bytes()
    if damage == "truncate":
        bad.write_bytes(raw[: len(raw) // 2])
    elif damage == "empty":
        bad.write_bytes(b"")
    elif damage == "npy":
        np.save(bad.with_suffix(".npy"), np.zeros(3))
        bad = bad.with_suffix(".npy")
    else:
        flipped = bytearray(raw)
        flipped[len(raw) // 2] ^= 0xFF
        bad.write_bytes(bytes(flipped))
    assert run_cli(["evaluate", str(bad), str(data), "--seq", "synth"]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and str(bad) in lines[0] and needle in lines[0]


KILL_IN_MODEL_WRITE = textwrap.dedent(
    """
    import os, signal, sys
    from polarwater_detector.model import load_model
    model = load_model(sys.argv[1])
    _fsync = os.fsync
    def fsync(fd):  # the new model's bytes are in the temp file, not yet renamed: die here
        _fsync(fd)
        os.kill(os.getpid(), signal.SIGKILL)
    os.fsync = fsync
    model.save(sys.argv[2])  # what `polarwater train --out` ends with
    """
)


def test_kill_9_during_a_model_save_over_an_existing_model_keeps_it(detector_data, tmp_path):
    from polarwater_detector.model import load_model

    _, model = detector_data
    target = tmp_path / "model.npz"
    target.write_bytes(b"the good old model")
    killed = subprocess.run(
        [sys.executable, "-c", KILL_IN_MODEL_WRITE, str(model), str(target)], capture_output=True
    )
    assert killed.returncode == -9, killed.stderr.decode()[-800:]
    assert target.read_bytes() == b"the good old model"
    load_model(model).save(target)  # the next save replaces it and removes the dead one's temp file
    assert target.read_bytes() == model.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz"]


def test_train_on_a_full_disk_keeps_the_old_model(detector_data, full_disk, capsys):
    data, model = detector_data
    target = full_disk / "model.npz"
    target.write_bytes(model.read_bytes())
    fill(full_disk)
    assert run_cli(["train", str(data), "--seq", "synth", "--out", str(target)]) == 2
    line = error_lines(capsys)[-1]
    assert str(target) in line and "No space left on device" in line
    assert target.read_bytes() == model.read_bytes()
    assert not [p for p in full_disk.iterdir() if fileio.is_temp_file(p)]


def test_evaluate_json_on_a_full_disk_leaves_no_empty_file(detector_data, full_disk, capsys):
    data, model = detector_data
    fill(full_disk)
    report = full_disk / "report.json"
    assert run_cli(["evaluate", str(model), str(data), "--seq", "synth", "--json", str(report)]) == 2
    assert "No space left on device" in error_lines(capsys)[-1]
    assert not report.exists()


def test_predict_on_a_full_disk_does_not_claim_frames(detector_data, full_disk, capsys):
    data, model = detector_data
    fill(full_disk)
    code = run_cli(["predict", str(model), str(data / "video_synth"), "--out", str(full_disk / "pred")])
    captured = capsys.readouterr()
    assert code == 2 and "frames written" not in captured.out
    assert "No space left on device" in captured.err


def test_predict_into_a_read_only_file_system_or_onto_a_file(
    detector_data, read_only_folder, tmp_path, capsys
):
    data, model = detector_data
    frame = str(_first_frame(data))
    assert run_cli(["predict", str(model), frame, "--out", str(read_only_folder / "pred")]) == 2
    assert str(read_only_folder / "pred") in error_lines(capsys)[-1]
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert run_cli(["predict", str(model), frame, "--out", str(blocker)]) == 2
    assert error_lines(capsys)[-1].endswith("exists and is not a folder")
    assert run_cli(["train", str(data), "--seq", "synth", "--out", str(tmp_path)]) == 2
    assert error_lines(capsys)[-1].endswith("is a folder, expected a file")
    assert run_cli(["train", str(data), "--seq", "synth", "--out", str(blocker / "m.npz")]) == 2
    assert error_lines(capsys)[-1].endswith(f"{blocker} is a file, not a folder")


def test_non_utf8_split_list_names_the_file(detector_data, tmp_path, capsys):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(detector_data[0], data)
    listing = data / "synth_test.txt"
    listing.write_bytes(listing.read_bytes() + b"\xe9\n")
    assert run_cli(["evaluate", str(detector_data[1]), str(data), "--seq", "synth"]) == 2
    assert error_lines(capsys)[-1].endswith(
        f"{listing}: split list is not UTF-8 text (byte {listing.stat().st_size - 2})"
    )


@pytest.mark.parametrize(
    "content,needle",
    [
        (b"{}", "not a validation report as polarwater writes it (no key 'findings')"),
        (b'{"findings": 5}', "not a validation report as polarwater writes it (TypeError"),
        (b'{"checks": [', "validation report is not valid JSON"),
        (b"[1]", "validation report must be a JSON object"),
    ],
)
def test_report_of_a_malformed_validation_json_is_one_line_exit_2(tmp_path, content, needle, capsys):
    path = tmp_path / "validate" / "validation.json"
    path.parent.mkdir()
    path.write_bytes(content)
    assert run_cli(["report", str(tmp_path)]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and str(path) in lines[0] and needle in lines[0]
    assert not (tmp_path / "report.html").exists()


def test_sky_out_that_is_a_file_is_exit_2(tmp_path, capsys):
    blocker = tmp_path / "sky"
    blocker.write_text("x")
    assert run_cli(["sky", "--out", str(blocker)]) == 2
    assert error_lines(capsys)[-1] == f"polarwater: error: {blocker}: exists and is not a folder"


@pytest.mark.parametrize(
    "key,value,needle",
    [
        ("cx", float("nan"), "cx must lie inside"),
        ("cx", 1e30, "cx must lie inside"),
        ("cy", -5.0, "cy must lie inside"),
        ("fx", float("inf"), "fx must be a positive number"),
        ("pitch_deg", float("nan"), "pitch_deg must be finite"),
    ],
)
def test_calibration_values_that_would_give_garbage_are_refused(tmp_path, key, value, needle):
    from polarwater_detector.calibration import load_calibration
    from polarwater_detector.errors import CalibrationError

    record = dict(CALIBRATION_640)
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({**record, key: value}))  # json writes NaN and Infinity
    with pytest.raises(CalibrationError, match=needle) as info:
        load_calibration(tmp_path, (640, 360))
    assert str(path) in str(info.value)


def test_validate_with_unknown_parameters_is_exit_2(tmp_path, capsys):
    assert run_cli(["validate", "--quick", "--parameters", "magic", "--out", str(tmp_path)]) == 2
    assert "--parameters must be one of" in error_lines(capsys)[-1]


def test_truncated_frame_is_one_line_with_the_codec_message(tmp_path, capfd):
    import cv2
    from polarwater_detector.images import read_image

    frame = tmp_path / "img_000000000.png"
    cv2.imwrite(str(frame), np.random.default_rng(0).integers(0, 255, (100, 100, 3), dtype=np.uint8))
    frame.write_bytes(frame.read_bytes()[: frame.stat().st_size // 2])  # libpng prints "Read Error"
    with pytest.raises(DataError, match=r"unreadable or empty image: .*img_000000000\.png \(libpng error"):
        read_image(frame)
    assert "libpng" not in capfd.readouterr().err  # not printed around our message


def test_no_corrupted_byte_of_a_model_changes_it_silently(detector_data, tmp_path):
    """Flip bytes all over a model file: each flip is refused, or leaves every array as it was."""
    from polarwater_detector.errors import ModelFormatError
    from polarwater_detector.model import load_model

    _, model = detector_data
    raw = model.read_bytes()
    with np.load(model) as data:
        reference = {key: data[key] for key in data.files}
    bad = tmp_path / "model.npz"
    refused = 0
    for position in range(0, len(raw), 23):
        flipped = bytearray(raw)
        flipped[position] ^= 0xFF
        bad.write_bytes(bytes(flipped))
        try:
            load_model(bad)
        except ModelFormatError:
            refused += 1
            continue
        with np.load(bad) as data:
            assert set(data.files) == set(reference), position
            assert all(np.array_equal(data[key], reference[key]) for key in reference), position
    assert refused > 0.8 * (len(raw) // 23)


# --- issue 23: readers of user files at Python's and the libraries' limits ---------------

DEEP = "[" * 20_000 + "]" * 20_000
HUGE_INT = "9" * 5000


@pytest.mark.parametrize(
    "text,needle",
    [
        ("camera: {width: 64}\ndrive: {frames: 2}\ncamera: {width: 32}\n", "duplicate key 'camera' (line 3"),
        ("camera:\n  width: 64\n  width: 32\n", "duplicate key 'width' (line 3; first given on line 2)"),
        (DEEP, "nested deeper than Python's recursion limit"),
        (f"seed: {HUGE_INT}\n", "a value beyond Python's limits (Exceeds the limit"),
    ],
)
def test_scene_yaml_duplicates_and_limits_are_one_line(tmp_path, text, needle):
    from polarwater_simulator.scene_config import load_scene

    path = tmp_path / "scene.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(needle)) as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


def test_load_yaml_text_is_a_safe_loader_that_keeps_the_data():
    assert fileio.load_yaml_text("a: [1, {b: 2}]\nc: 3\n", "x.yaml") == {"a": [1, {"b": 2}], "c": 3}
    assert fileio.load_yaml_text("", "x.yaml") is None
    with pytest.raises(ConfigError, match="not valid YAML"):
        fileio.load_yaml_text("!!python/object:os.system {}", "x.yaml")
    with pytest.raises(ConfigError, match="duplicate key 'k'"):
        fileio.load_yaml_text("- {k: 1, k: 2}", "x.yaml")


@pytest.mark.parametrize(
    "content,needle",
    [
        (DEEP, "nested deeper than Python's recursion limit"),
        ('{"format_version": ' + HUGE_INT + "}", "a value beyond Python's limits"),
    ],
)
def test_json_at_python_limits_names_the_file(tmp_path, content, needle, capsys):
    path = tmp_path / "manifest.json"
    path.write_text(content)
    with pytest.raises(DataError, match=re.escape(needle)) as info:
        fileio.read_json(path, "manifest", None)
    assert str(info.value).startswith(f"{path}: manifest is ")
    assert run_cli(["verify", str(tmp_path)]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and str(path) in lines[0]


@pytest.mark.parametrize(
    "key,raw,needle",
    [
        ("width", "NaN", "width must be a whole number of pixels"),
        ("height", "Infinity", "height must be a whole number of pixels"),
        ("width", "1e400", "width must be a whole number of pixels"),
        ("width", "640.5", "width must be a whole number of pixels"),
        ("fx", "1" + "0" * 400, "fx is too large for a number"),
        ("cx", HUGE_INT, "beyond Python's limits"),
        ("fy", "[" * 20_000 + "]" * 20_000, "nested deeper"),
    ],
)
def test_calibration_json_non_finite_or_huge_is_refused(tmp_path, key, raw, needle):
    from polarwater_detector.calibration import load_calibration
    from polarwater_detector.errors import CalibrationError

    record = dict(CALIBRATION_640)
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({**record, key: "RAW"}).replace('"RAW"', raw))
    with pytest.raises(CalibrationError, match=re.escape(needle)) as info:
        load_calibration(tmp_path, (640, 360))
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "line,replace,needle",
    [
        ("RX_HD=0", "RX_HD=nan", "[STEREO] RX_HD must be a finite number, got 'nan'"),
        ("TY_HD=0", "TY_HD=nan", "[STEREO] TY_HD must be a finite number, got 'nan'"),
        ("TZ_HD=0", "TZ_HD=inf", "[STEREO] TZ_HD must be a finite number, got 'inf'"),
        ("RZ_HD=0", "RZ_HD=0%", "[STEREO] RZ_HD must be a finite number, got '0%'"),
        ("RZ_HD=0", "RZ_HD=%(BaseLine)s", "[STEREO] RZ_HD must be a finite number, got '%(BaseLine)s'"),
        ("BaseLine=120", "BaseLine=1e999", "[STEREO] BaseLine must be a finite number"),
        ("[STEREO]", "[STEREO_GONE]", "no section [STEREO]"),
        ("RZ_HD=0", "RZ_HD=0\nRZ_HD=1", "invalid ZED file (While reading from"),
    ],
)
def test_zed_conf_values_that_reach_opencv_are_checked(tmp_path, line, replace, needle):
    from polarwater_detector import layout
    from polarwater_detector.calibration import load_calibration
    from polarwater_detector.errors import CalibrationError
    from polarwater_detector.intrinsics import Intrinsics

    text = layout.zed_conf_text(Intrinsics.zed(), 0.12)
    assert line in text
    path = tmp_path / "SN1234.conf"
    path.write_text(text.replace(line, replace, 1))
    with pytest.raises(CalibrationError, match=re.escape(needle)) as info:
        load_calibration(path, (1280, 720))
    assert str(path) in str(info.value) and "\n" not in str(info.value)


# --- issue 23: seeds validated to their real width ----------------------------------------


def test_view_seeds_fit_the_sampler_and_stay_distinct():
    from polarwater_simulator.pipeline import view_seeds

    assert view_seeds(3, 5) == (3 * 100003 + 10, 3 * 100003 + 11)  # what earlier versions rendered
    for seed in (0, 42948, 42949, 10**6, 2**31, 2**32 - 1):
        seeds = [s for frame in range(300) for s in view_seeds(seed, frame)]
        assert len(set(seeds)) == len(seeds) and all(0 <= s < 2**32 for s in seeds), seed
    starts = {view_seeds(seed, 0)[0] for seed in range(0, 2**32, 2**32 // 5000 + 7)}
    assert len(starts) == len(range(0, 2**32, 2**32 // 5000 + 7))  # distinct scene seeds, distinct starts


def test_scene_seed_wider_than_the_sampler_is_refused(tiny_config):
    with pytest.raises(ConfigError, match="seed"):
        tiny_config(seed=2**32)
    assert tiny_config(seed=2**32 - 1).seed == 2**32 - 1


@pytest.mark.parametrize("seed", ["-1", str(2**32), "9" * 5000, "x"])
def test_train_seed_outside_32_bits_is_one_line(detector_data, tmp_path, seed, capsys):
    data, _ = detector_data
    model = tmp_path / "m.npz"
    assert run_cli(["train", str(data), "--seq", "synth", "--seed", seed, "--out", str(model)]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and "argument --seed: expected an integer from 0 to 4294967295" in lines[0]
    assert not model.exists()


def test_train_library_refuses_a_negative_seed(detector_data):
    from polarwater_detector.training import train

    with pytest.raises(ConfigError, match="seed must be an integer from 0 to 4294967295, got -1"):
        train(detector_data[0], "synth", seed=-1)


def test_render_with_a_seed_whose_sampler_seeds_pass_2_32(tiny_config, mi, tmp_path):
    from polarwater_simulator.generate import generate

    summary = generate(tiny_config(seed=2**32 - 1), tmp_path / "data", mi.variant(), progress=False)
    assert summary.rendered == [0, 1, 2]


# --- issue 23: masks stored as 0 / 1 -----------------------------------------------------


@pytest.mark.parametrize(
    "levels,warning",
    [
        ((0, 1), "mask stored as 0 / 1, not 0 / 255; 1 is read as water"),
        ((0, 200, 255), "mask has grey levels other than 0 and 255 (0, 200, 255)"),
        ((0, 255), ""),
    ],
)
def test_a_mask_not_stored_as_0_255_is_read_and_said(tmp_path, levels, warning, caplog):
    import cv2
    from polarwater_detector import images
    from polarwater_detector.images import read_mask

    truth = np.zeros((18, 32), bool)
    truth[10:, 5:20] = True
    stored = np.where(truth, levels[-1], levels[0]).astype(np.uint8)
    stored[0, 0] = levels[len(levels) // 2] if len(levels) == 3 else stored[0, 0]
    path = tmp_path / "masks" / "left_mask_000000000.png"
    path.parent.mkdir()
    cv2.imwrite(str(path), stored)
    images._WARNED_MASK_FOLDERS.clear()
    with caplog.at_level("WARNING"):
        read = read_mask(path, truth.shape)
        read_mask(path, truth.shape)  # warned once per folder
    expected = truth.copy()
    expected[0, 0] = len(levels) == 3  # 200 is water
    assert np.array_equal(read, expected)
    if warning:
        assert caplog.text.count(warning) == 1 and str(path) in caplog.text
    else:
        assert not caplog.text


def test_masks_stored_as_0_1_are_scored_as_water(detector_data, tmp_path, caplog):
    import shutil

    import cv2
    from polarwater_detector.evaluate import evaluate
    from polarwater_detector.model import load_model

    data, model = detector_data
    copy = tmp_path / "data"
    shutil.copytree(data, copy)
    for mask in (copy / "masks").rglob("*.png"):
        cv2.imwrite(str(mask), (cv2.imread(str(mask), cv2.IMREAD_GRAYSCALE) > 127).astype(np.uint8))
    with caplog.at_level("WARNING"):
        report = evaluate(load_model(model), copy, "synth", "test")
    reference = evaluate(load_model(model), data, "synth", "test")
    assert "mask stored as 0 / 1" in caplog.text
    assert reference["precision"] > 0 and reference["frames"] > 0
    for key in ("accuracy", "precision", "recall", "frames"):
        assert report[key] == reference[key], key


# --- issue 23: Ctrl-C, whatever library raised it ----------------------------------------


def _wrapped_by_a_library() -> None:
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as exc:
        raise RuntimeError("callback failed") from exc


@pytest.mark.parametrize(
    "raise_it",
    [
        lambda: (_ for _ in ()).throw(KeyboardInterrupt()),
        _wrapped_by_a_library,
        lambda: (_ for _ in ()).throw(RuntimeError("drjit.eval(): KeyboardInterrupt: ")),
    ],
    ids=["plain", "cause", "message"],
)
def test_ctrl_c_is_exit_130_with_one_line(monkeypatch, capsys, raise_it):
    monkeypatch.setattr(cli.cli_simulator, "cmd_verify", lambda args: raise_it())
    assert run_cli(["verify", "anything"]) == 130
    assert error_lines(capsys) == ["polarwater: interrupted"]


# --- issue 23, third round: the items left --------------------------------------------------


def test_a_folder_named_like_a_frame_is_said_to_be_a_folder(detector_data, tmp_path, capsys):
    from polarwater_detector.images import read_image

    data, model = detector_data
    folder = tmp_path / "img_000000005.png"
    folder.mkdir()
    with pytest.raises(DataError, match="a folder, not an image file"):
        read_image(folder)
    frames = tmp_path / "frames"
    frames.mkdir()
    (frames / "img_000000001.png").write_bytes(_first_frame(data).read_bytes())
    (frames / "img_000000002.png").mkdir()
    assert run_cli(["predict", str(model), str(frames), "--out", str(tmp_path / "p")]) == 2
    line = error_lines(capsys)[-1]
    assert "img_000000002.png: a folder named like a frame" in line and "not found" not in line
    assert not (tmp_path / "p").exists()


def test_a_file_named_video_beside_the_sequences_is_no_traceback(detector_data, tmp_path):
    import shutil

    from polarwater_detector.calibration import frame_view_size, load_calibration

    data = tmp_path / "data"
    shutil.copytree(detector_data[0], data)
    (data / "video_notes.txt").write_text("not a sequence")
    (data / "video_synth" / "img_999999999.ppm").mkdir()  # a folder named like a frame, too
    assert frame_view_size(data) == load_calibration(data).view_size


def test_a_lone_surrogate_in_a_finding_is_written_escaped(results_folder, caplog):
    from polarwater_experiments.report import write_report

    path = results_folder / "ablations" / "ablations.json"
    if not path.is_file():
        path = next(p for p in results_folder.rglob("*.json") if '"findings"' in p.read_text())
    text = path.read_text()
    at = text.index('"findings": [') + len('"findings": [')
    path.write_text(text[:at] + '"a lone \\ud800 surrogate", ' + text[at:])
    with caplog.at_level("WARNING"):
        html, md = write_report(results_folder)
    assert "a lone \\ud800 surrogate" in md.read_text(encoding="utf-8")
    assert "lone surrogate escape" in caplog.text


def test_a_corrupt_video_is_our_one_line_only(detector_data, tmp_path, capfd):
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42" + os.urandom(4096))
    code = subprocess.run(
        [
            sys.executable,
            "-m",
            "polarwater_experiments",
            "predict",
            str(detector_data[1]),
            str(video),
            "--out",
            str(tmp_path / "p"),
        ],
        capture_output=True,
        text=True,
    )
    lines = [line for line in code.stderr.splitlines() if line.strip()]
    assert code.returncode == 2
    assert lines == [f"polarwater: error: unreadable video: {video}"]


def test_predict_validates_before_its_progress_bar(detector_data, tmp_path, capfd):
    import cv2
    from polarwater_detector.model import load_model
    from polarwater_detector.predict import predict

    frame = tmp_path / "img_000000000.png"
    image = cv2.imread(str(_first_frame(detector_data[0])))
    cv2.imwrite(str(frame), cv2.resize(image, (image.shape[1] * 2, image.shape[0] * 2)))
    capfd.readouterr()
    with pytest.raises(DataError, match="give the frames' calibration with --calib"):
        predict(load_model(detector_data[1]), frame, tmp_path / "p", progress=True)
    err = capfd.readouterr().err
    assert "%" not in err and "frame/s" not in err and "0/1" not in err
    assert not (tmp_path / "p").exists()


def test_grey_stored_as_colour_is_said_once_per_folder(detector_data, tmp_path, caplog):
    import cv2
    from polarwater_detector.images import read_image

    grey = cv2.cvtColor(cv2.imread(str(_first_frame(detector_data[0]))), cv2.COLOR_BGR2GRAY)
    for index in range(3):
        cv2.imwrite(str(tmp_path / f"img_{index:09d}.png"), cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    with caplog.at_level("WARNING"):
        for index in range(3):
            read_image(tmp_path / f"img_{index:09d}.png")
    assert caplog.text.count("B = G = R everywhere") == 1
    assert "saturation features are 0" in caplog.text


def _shifted_calibration(data: Path, tmp_path: Path, scale: float) -> Path:
    record = json.loads((data / "calibration.json").read_text())
    record["fx"] = record["fy"] = record["fx"] * scale
    path = tmp_path / "other_calibration.json"
    path.write_text(json.dumps(record))
    return path


_NO_GROUND = "only 11% of disparities lie on the fitted plane"


def test_evaluate_that_scores_no_frame_names_the_calibration(
    detector_data, tmp_path, capsys, caplog, monkeypatch
):
    from polarwater_experiments import cli_detector

    data, model = detector_data
    other = _shifted_calibration(data, tmp_path, 3.0)
    flagged = [{"image": "img_000000016.png", "reason": _NO_GROUND}] * 2
    monkeypatch.setattr(  # as the authors' SN1994.conf on synthetic frames: every frame without ground
        cli_detector, "evaluate", lambda *a, **k: {"frames": 0, "skipped": 2, "flagged": flagged}
    )
    with caplog.at_level("WARNING"):
        code = run_cli(["evaluate", str(model), str(data), "--seq", "synth", "--calib", str(other)])
    assert code == 2
    line = error_lines(capsys)[-1]
    assert line.startswith("polarwater: error: ") and "no frame of synth_test scored (2 skipped)" in line
    assert "--calib differs from the model's calibration" in line
    assert f"--calib {other} (320x180, fx 540" in caplog.text
    assert "differs from the model's calibration" in caplog.text and "fx 180" in caplog.text
    assert run_cli(["evaluate", str(model), str(data), "--seq", "synth"]) == 2  # without --calib
    assert "likely cause: no frame has a usable ground plane (the first: only 11%" in error_lines(capsys)[-1]


def test_predict_that_writes_no_frame_is_exit_2(detector_data, tmp_path, capsys, monkeypatch):
    from polarwater_experiments import cli_detector

    data, model = detector_data
    other = _shifted_calibration(data, tmp_path, 3.0)
    summary = {"frames": 0, "flagged": [{"frame": "img_000000000", "reason": _NO_GROUND}], "calibration": "x"}
    monkeypatch.setattr(cli_detector, "predict", lambda *a, **k: summary)
    out = tmp_path / "p"
    argv = ["predict", str(model), str(_first_frame(data)), "--calib", str(other), "--out", str(out)]
    assert run_cli(argv) == 2
    line = error_lines(capsys)[-1]
    assert "no frame written (1 skipped)" in line and "--calib differs from the model's calibration" in line


def test_calibration_messages_say_rectified_and_name_calib(detector_data, tmp_path):
    import shutil

    from polarwater_detector import layout
    from polarwater_detector.calibration import load_calibration
    from polarwater_detector.intrinsics import Intrinsics

    data = tmp_path / "data"
    shutil.copytree(detector_data[0], data)
    record = json.loads((data / "calibration.json").read_text())
    view = Intrinsics.centred(int(record["width"]), int(record["height"]), float(record["fx"]) * 1.1)
    conf = layout.zed_conf_text(view, 0.12).replace("k1=0\n", "k1=-0.17\n")
    (data / "SN7.conf").write_text(conf)
    with pytest.raises(DataError, match=r"rectified fx .* \(the file's raw left fx .*\) disagree"):
        load_calibration(data)
    (data / "SN8.conf").write_text(conf)
    with pytest.raises(DataError, match=r"several ZED calibration files .*--calib"):
        load_calibration(data)


def test_ray_address_that_accepts_but_never_answers_fails_fast():
    import socket
    import time

    from polarwater_detector.errors import ClusterError
    from polarwater_simulator.generate import check_ray_address

    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"127.0.0.1:{server.getsockname()[1]}"
        start = time.monotonic()
        with pytest.raises(ClusterError, match=f"--address {address}: .*does not answer as a Ray cluster"):
            check_ray_address(address)
        assert time.monotonic() - start < 8


def test_ray_handshake_accepts_a_grpc_server():
    grpc = pytest.importorskip("grpc")
    from concurrent import futures

    from polarwater_simulator.generate import check_ray_address

    server = grpc.server(futures.ThreadPoolExecutor(max_workers=1))
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        check_ray_address(f"127.0.0.1:{port}")
    finally:
        server.stop(0)


def test_the_scalar_variant_is_refused_in_one_line(capsys, monkeypatch):
    from polarwater_simulator import backend

    with pytest.raises(ConfigError, match="vectorized variant only"):
        backend.validate_variant("scalar_spectral_polarized")
    monkeypatch.setattr(backend, "accelerated_variant", lambda: None)
    monkeypatch.delenv("POLARWATER_VARIANT", raising=False)
    with pytest.raises(ConfigError, match="no CUDA device and no libLLVM >= 16: .*libllvm19"):
        backend.choose_variant()
    assert run_cli(["--variant", "scalar_spectral_polarized", "sky", "--out", "/nonexistent/never"]) == 2
    line = error_lines(capsys)[-1]
    assert line.startswith("polarwater: error: variant 'scalar_spectral_polarized'")


def test_memory_estimate_refuses_a_frame_larger_than_the_limit(
    tiny_config, tiny_scene, tmp_path, capsys, monkeypatch
):
    from polarwater_simulator import memory

    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal: 8000000 kB\nMemAvailable: 4000000 kB\n")
    cgroup = tmp_path / "cgroup"
    cgroup.mkdir()
    (cgroup / "memory.max").write_text(f"{2 * 2**30}\n")  # a 2 GiB container, 0.5 GiB used
    (cgroup / "memory.current").write_text(f"{2**29}\n")
    assert memory.available_bytes(meminfo, cgroup) == int(1.5 * 2**30)
    (cgroup / "memory.max").write_text("max\n")
    assert memory.available_bytes(meminfo, cgroup) == 4000000 * 1024
    small, large = tiny_config(), tiny_config(camera={"width": 8192, "height": 4608, "focal_px": 4608.0})
    assert memory.frame_bytes(small) < memory.frame_bytes(large)
    memory.check_memory([small], available=2**30)
    with pytest.raises(
        ConfigError, match=r"tiny: a 8192x4608 frame needs about .* GiB, .* 1.0 GiB available"
    ):
        memory.check_memory([large], available=2**30)
    monkeypatch.setattr(memory, "MEMINFO", meminfo)
    monkeypatch.setattr(memory, "CGROUP", tmp_path / "no_cgroup")
    scene = tmp_path / "tiny.yaml"
    scene.write_text(json.dumps(tiny_scene()))
    out = tmp_path / "never"
    code = run_cli(["render", str(scene), "--resolution", "8192x4608", "--out", str(out)])
    assert code == 2
    assert "8192x4608 frame needs about" in error_lines(capsys)[-1]
    assert not out.exists()


def test_split_lists_appear_only_with_their_frames(tiny_config, mi, tmp_path, monkeypatch):
    from polarwater_simulator import generate as gen
    from polarwater_simulator.pipeline import SequenceRenderer

    seen = []
    real = SequenceRenderer.render_frame

    def spy(self, frame, out, variant):
        seen.append(sorted(p.name for p in Path(out).glob("*.txt")))
        return real(self, frame, out, variant)

    monkeypatch.setattr(SequenceRenderer, "render_frame", spy)
    gen.generate(tiny_config(), tmp_path, mi.variant(), progress=False)
    assert seen == [[], [], []]  # no list while its frames are rendered
    assert sorted(p.name for p in tmp_path.glob("*.txt")) == ["tiny_test.txt", "tiny_train.txt"]


def test_a_stale_dataset_json_is_named_and_the_rerun_works(tiny_config, pristine, copy, caplog):
    from polarwater_simulator.generate import generate
    from polarwater_simulator.manifest import verify

    record = json.loads((copy / "dataset.json").read_text())
    record["sequences"]["ghost"] = record["sequences"]["tiny"]
    (copy / "dataset.json").write_text(json.dumps(record))
    with caplog.at_level("WARNING"):
        generate(tiny_config(), copy, os.environ["POLARWATER_VARIANT"], progress=False)
    assert "dataset.json names sequences whose split lists are not on disk (ghost_train.txt" in caplog.text
    assert "render their scenes into" in caplog.text
    assert "ghost" not in (copy / "both_road_train.txt").read_text()
    assert verify(copy) == {"missing": [], "corrupted": [], "unlisted": []}


def test_list_prefix_is_kept_by_a_rerun_and_read_back(tiny_config, mi, tmp_path):
    from polarwater_detector.dataset import load_split
    from polarwater_simulator.generate import generate
    from polarwater_simulator.manifest import verify

    generate(tiny_config(), tmp_path, mi.variant(), progress=False, list_prefix="../Dataset/")
    second = tiny_config(name="tiny2")
    generate(second, tmp_path, mi.variant(), progress=False)  # no --list-prefix: the recorded one
    generate(tiny_config(), tmp_path, mi.variant(), progress=False)
    assert json.loads((tmp_path / "dataset.json").read_text())["list_prefix"] == "../Dataset/"
    for name in ("tiny_train.txt", "tiny2_test.txt", "both_road_train.txt", "both_road_test.txt"):
        fields = [f for line in (tmp_path / name).read_text().splitlines() for f in line.split()]
        assert fields and all(
            f.startswith("../Dataset/") and not f.startswith("../Dataset/../") for f in fields
        )
    both = (tmp_path / "both_road_test.txt").read_text()
    assert "video_tiny/" in both and "video_tiny2/" in both
    assert verify(tmp_path) == {"missing": [], "corrupted": [], "unlisted": []}
    records = load_split(tmp_path, "both_road", "train")
    assert all(r.image.is_file() and r.image.is_relative_to(tmp_path) for r in records)
    generate(second, tmp_path, mi.variant(), progress=False, list_prefix="")  # '' takes it off every list
    assert (tmp_path / "both_road_train.txt").read_text().startswith("video_tiny/")
    assert verify(tmp_path)["corrupted"] == []
