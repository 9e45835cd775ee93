"""The installable package: the wheel, its import names, its shipped scenes and a light detector import.

The wheel test builds ``polarwater`` from a copy of the sources (offline, without build
isolation), installs it with ``--no-deps`` into a fresh venv that borrows this environment's
third-party packages through a ``.pth`` line, and renders a shipped scene by name from there.
A path line in a ``.pth`` file runs no further ``.pth`` files, so this environment's editable
install of the checkout stays inactive: the assertions check that the wheel is what is imported.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest
from polarwater_experiments.cli import main

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PACKAGE_DIRS: dict[str, str] = PYPROJECT["tool"]["setuptools"]["package-dir"]
HEAVY = ("sklearn", "mitsuba", "drjit", "pyoidn", "pvlib", "colour", "ray")


def _build_wheel(tmp: Path) -> Path:
    source = tmp / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, source / name)
    for folder in PACKAGE_DIRS.values():
        shutil.copytree(ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__"))
    wheels = tmp / "wheels"
    build = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index"]
    result = subprocess.run([*build, "-w", str(wheels), str(source)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    (wheel,) = wheels.glob("polarwater-*.whl")
    return wheel


def _fresh_venv(tmp: Path, wheel: Path) -> Path:
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    install = [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps"]
    result = subprocess.run([*install, "--no-index", str(wheel)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    here = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site) / "_polarwater_test_deps.pth").write_text("\n".join(sorted(here)) + "\n")
    return venv


@pytest.mark.slow
def test_wheel_installs_into_a_fresh_venv_and_renders_a_shipped_scene_by_name(variant, tmp_path):
    wheel = _build_wheel(tmp_path)
    with zipfile.ZipFile(wheel) as archive:
        tops = {name.split("/")[0] for name in archive.namelist()}
        names = set(archive.namelist())
    assert tops - {f"polarwater-{PYPROJECT['project']['version']}.dist-info"} == set(PACKAGE_DIRS)
    assert {f"polarwater_scenes/{s}.yaml" for s in ("on_road", "off_road", "range")} <= names
    scenarios = ("on_road", "off_road", "on_road_rich", "off_road_rich", "on_road_cloudy", "off_road_cloudy")
    scenarios += ("on_road_range", "off_road_range", "on_road_range_temporal", "off_road_range_temporal")
    assert {f"polarwater_scenes/scenarios/{s}.yaml" for s in scenarios} <= names

    venv = _fresh_venv(tmp_path, wheel)
    probe = (
        "import json, polarwater_detector, polarwater_experiments, polarwater_scenes, polarwater_simulator;"
        "from polarwater_experiments import runs;"
        "print(json.dumps({m.__name__: m.__file__ for m in (polarwater_detector, polarwater_experiments,"
        " polarwater_scenes, polarwater_simulator)} | {'scenes': polarwater_scenes.names()}"
        " | {'scenarios': polarwater_scenes.scenario_names()}"
        " | {'experiment_scene': runs.scene('off_road').name}))"
    )
    found = json.loads(
        subprocess.run(
            [str(venv / "bin" / "python"), "-c", probe],
            capture_output=True,
            text=True,
            check=True,
            cwd=tmp_path,
        ).stdout
    )
    assert found.pop("scenes") == ["off_road", "off_road_dofp", "on_road", "on_road_dofp", "range"]
    shipped = ["off_road", "off_road_cloudy", "off_road_range", "off_road_range_temporal", "off_road_rich"]
    shipped += ["on_road", "on_road_cloudy", "on_road_range", "on_road_range_temporal", "on_road_rich"]
    assert found.pop("scenarios") == shipped  # in the wheel
    assert found.pop("experiment_scene") == "off_road"  # the experiments find the shipped scenes too
    for module, file in found.items():
        assert Path(file).is_relative_to(venv), f"{module} imported from {file}, not from the wheel"
        assert not Path(file).is_relative_to(ROOT), f"{module} imported from the checkout"

    out = tmp_path / "rendered"
    # range: a shipped scene in the compact layout (no history frames), so one frame is a valid dataset
    render = [str(venv / "bin" / "polarwater"), "--variant", variant, "render", "range"]
    result = subprocess.run(
        [*render, "--out", str(out), "--frames", "1", "--resolution", "32x18", "--spp", "1"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "rendered 1 frame(s)" in result.stdout
    assert (out / "video_range").is_dir()
    verify = subprocess.run(
        [str(venv / "bin" / "polarwater"), "verify", str(out)], capture_output=True, text=True
    )
    assert verify.returncode == 0 and verify.stdout.strip().endswith("OK"), verify.stdout + verify.stderr


def _heavy_modules_after(statement: str) -> list[str]:
    code = f"import sys; {statement}; print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return [m for m in result.stdout.strip().split(",") if m]


def test_detector_import_loads_no_renderer_and_no_scikit_learn():
    assert _heavy_modules_after("import polarwater_detector") == []
    # the probe does see a heavy import: training's scikit-learn import, done by hand
    assert _heavy_modules_after("import polarwater_detector, sklearn.mixture") == ["sklearn"]


def test_shipped_scenes_resolve_by_name_and_an_existing_path_wins(tmp_path, monkeypatch):
    import polarwater_scenes

    assert polarwater_scenes.resolve("on_road") == polarwater_scenes.SCENES_DIR / "on_road.yaml"
    own = tmp_path / "on_road"
    own.write_text("name: mine\n")
    monkeypatch.chdir(tmp_path)
    assert polarwater_scenes.resolve("on_road") == Path("on_road")
    with pytest.raises(FileNotFoundError, match="off_road, off_road_dofp, on_road, on_road_dofp, range"):
        polarwater_scenes.resolve("no_such_scene")
    with pytest.raises(FileNotFoundError, match="scene file not found"):
        polarwater_scenes.resolve("missing.yaml")


def test_render_of_an_unknown_scene_name_is_a_one_line_user_error(tmp_path, capsys):
    assert main(["render", "no_such_scene", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no shipped scene named 'no_such_scene'" in err
