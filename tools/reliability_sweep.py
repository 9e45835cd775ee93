"""Try polarwater with bad inputs, damaged datasets, blocked outputs and full disks, as a user would.

Every case runs the real command line (``polarwater_experiments.cli.main``) in a child
process and is judged by what a user sees: a user error must end in exactly one line
``polarwater: error: ...`` naming the file or key, with exit code 2 and no traceback; a
repair must exit 0 and leave a dataset that ``verify`` accepts, byte-identical to a clean
render. The result is a table of cases by class and a list of failures.

Issue 23's classes: ``link`` (no write through a link, nothing but a regular file replaced),
``names`` (predict's outputs unique), ``report link`` (only the folder's own files embedded),
``limits`` (values at Python's and the libraries' limits), ``seed`` and ``mask``; and of its
last round: ``variant`` (the scalar variant refused), ``memory`` (a frame larger than the
machine), ``stale`` (a dataset.json naming lists that are gone), ``lists`` (``--list-prefix``
kept by a rerun), ``inputs`` (a file ``video_*``, a folder named like a frame, a corrupt
video, a lone surrogate in a finding), ``calib`` (messages that say rectified and name
``--calib``) and ``ray`` (an address that accepts and never answers).

Usage (as root for the tmpfs cases; renders are 32x18 at 1 spp), or ``make reliability``::

    .venv/bin/python tools/reliability_sweep.py [--out /tmp/sweep] [--only CLASS[,CLASS...]]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import socket
import stat
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

TINY = {
    "name": "tiny",
    "seed": 3,
    "camera": {"width": 32, "height": 18, "focal_px": 18.0},
    "ground": {"length_m": 60.0},
    "puddles": {"count": 1, "spots": [{"distance_m": 4.0, "diameter_m": 2.0}]},
    "drive": {"frames": 2, "speed_mps": 1.0, "fps": 1.0, "earlier_step": 1},
    "render": {"spp": 1, "max_depth": 3, "denoise": False, "layout": "compact"},
}
_PROGRESS = re.compile(r"(frame|it|render)s?/s\]|\| *\d+/\d+ \[")
ENV = {**os.environ, "POLARWATER_VARIANT": os.environ.get("POLARWATER_VARIANT", "llvm_ad_spectral_polarized")}


@dataclass
class Case:
    """One try: its class, a name, the command, and what a user must see."""

    kind: str
    name: str
    argv: list[str]
    expect: str  # "user" (exit 2, one line), "ok" (exit 0), "repair" (exit 0, dataset verified)
    needle: str = ""
    check: Callable[[], str | None] | None = None  # extra check after the run: a failure text or None
    setup: Callable[[], None] | None = None
    warning: str = ""  # a text the log (stderr) must hold


def run(argv: list[str], timeout: float = 240) -> tuple[int, str, str, float]:
    """Run the CLI in a child process; returns code, stdout, stderr, seconds."""
    start = time.monotonic()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "polarwater_experiments", *argv],
            capture_output=True,
            text=True,
            env=ENV,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return -1, "", "HANG (timeout)", time.monotonic() - start
    return done.returncode, done.stdout, done.stderr, time.monotonic() - start


def judge(case: Case, code: int, out: str, err: str) -> str | None:
    """Return why a case failed, or None."""
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("polarwater: WARNING")]
    lines = [line for line in lines if not line.startswith("polarwater: INFO")]
    lines = [line for line in lines if not _PROGRESS.search(line)]  # tqdm bars are not messages
    if "Traceback" in err:
        return f"traceback (exit {code}): {err.strip().splitlines()[-1][:160]}"
    if code == -1:
        return "hang"
    if case.expect == "user":
        if code != 2:
            return f"exit {code}, expected 2; {(lines or ['(no message)'])[-1][:160]}"
        if len(lines) != 1 or not lines[0].startswith("polarwater: error: "):
            return f"{len(lines)} lines: {' | '.join(lines)[:200]}"
        if case.needle and case.needle not in lines[0]:
            return f"message lacks {case.needle!r}: {lines[0][:200]}"
    elif code != 0:
        return f"exit {code}, expected 0: {(lines or ['(no message)'])[-1][:200]}"
    if case.warning and case.warning not in err:
        return f"no warning {case.warning!r} in the log"
    if case.check is not None:
        return case.check()
    return None


def tmpfs(path: Path, size: str, read_only: bool = False) -> bool:
    """Mount a small tmpfs at ``path`` (root only); returns whether it worked."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        return False
    options = f"size={size}" + (",ro" if read_only else "")
    return subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)]).returncode == 0


def fill(folder: Path) -> None:
    """Fill a file system."""
    try:
        with open(folder / "ballast", "wb") as handle:
            while True:
                handle.write(b"\0" * 4096)
                handle.flush()
    except OSError:
        pass


def main() -> int:
    """Run every case and print the table; exit 1 if any case failed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("/tmp/polarwater-sweep"))
    parser.add_argument("--only", default=None, help="run these classes only (comma-separated)")
    args = parser.parse_args()
    root = args.out
    unmount_below(root)
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    scene = root / "tiny.yaml"
    scene.write_text(json.dumps(TINY))
    clean = root / "clean"
    code, _, err, seconds = run(["render", str(scene), "--out", str(clean), "-q"])
    if code:
        print(err)
        return 1
    print(f"clean render: {seconds:.1f} s")

    from polarwater_detector.testing import SyntheticCamera, write_dataset

    data = write_dataset(root / "synth", SyntheticCamera(), frames=4, seed=5)
    model = root / "model.npz"
    assert run(["train", str(data), "--seq", "synth", "--out", str(model), "-q"])[0] == 0
    cases: list[Case] = []
    cases += scene_cases(root, scene)
    cases += dataset_cases(root, scene, clean)
    cases += output_cases(root, scene, data, model)
    cases += detector_cases(root, data, model)
    cases += misc_cases(root)
    cases += policy_cases(root, scene, data, model)
    cases += limit_cases(root, data, model)
    cases += round3_cases(root, scene, clean, data, model)
    if args.only:
        cases = [c for c in cases if c.kind in args.only.split(",")]
    failures: dict[str, list[str]] = {}
    counts: dict[str, list[int]] = {}
    for case in cases:
        if case.setup is not None:
            case.setup()
        code, out, err, seconds = run(case.argv)
        why = judge(case, code, out, err)
        counts.setdefault(case.kind, [0, 0])[0] += 1
        if why:
            counts[case.kind][1] += 1
            failures.setdefault(case.kind, []).append(f"{case.name}: {why}")
        print(f"{'FAIL' if why else 'ok  '} {case.kind:12s} {case.name:50s} {seconds:5.1f} s {why or ''}")
    print("\n| class | cases | fail |\n| --- | ---: | ---: |")
    for kind, (n, bad) in counts.items():
        print(f"| {kind} | {n} | {bad} |")
    total = sum(n for n, _ in counts.values())
    print(f"| all | {total} | {sum(b for _, b in counts.values())} |")
    for kind, items in failures.items():
        print(f"\n{kind}:")
        for item in items:
            print(f"  - {item}")
    unmount_below(root)
    return 1 if failures else 0


def unmount_below(root: Path) -> None:
    """Unmount the sweep's tmpfs mounts under ``root`` (left by an earlier run, too)."""
    if os.geteuid() != 0 or not Path("/proc/mounts").is_file():
        return
    for line in Path("/proc/mounts").read_text().splitlines():
        target = line.split()[1]
        if target.startswith(str(root.resolve()) + "/"):
            subprocess.run(["umount", "-l", target], check=False)


def scene_cases(root: Path, base: Path) -> list[Case]:
    """Bad scene files and overrides: each must be one line naming the file and key."""
    cases = []

    def scene_file(name: str, text: str | bytes) -> str:
        path = root / "scenes" / f"{name}.yaml"
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        return str(path)

    out = str(root / "never")
    floats = {
        "camera.cx": "camera: {cx: %s}",
        "camera.focal_px": "camera: {focal_px: %s}",
        "camera.exposure": "camera: {exposure: %s}",
        "camera.baseline_m": "camera: {baseline_m: %s}",
        "camera.noise.full_well_e": "camera: {noise: {full_well_e: %s}}",
        "puddles.diameter_m": "puddles: {diameter_m: {min: 0.5, max: %s}}",
        "puddles.distance_m": "puddles: {distance_m: {min: %s, max: 20}}",
        "drive.start_m": "drive: {start_m: %s}",
        "drive.fps": "drive: {fps: %s}",
        "sky.tau_550": "sky: {tau_550: %s}",
        "sky.sun.zenith_deg": "sky: {sun: {zenith_deg: %s}}",
    }
    for key, template in floats.items():
        for value in (".nan", ".inf", "-.inf", "1.0e30"):
            path = scene_file(f"{key}_{value}", "name: t\n" + template % value + "\n")
            cases.append(Case("schema", f"{key}: {value}", ["render", path, "--out", out], "user", key))
    cases.append(
        Case(
            "schema",
            "focal_px 1e-9",
            ["render", scene_file("f", "name: t\ncamera: {focal_px: 1.0e-9}\n"), "--out", out],
            "user",
            "focal_px",
        )
    )
    shapes = {
        "list of pairs": ("- [name, t]\n- [seed, 1]\n", "mapping"),
        "top-level string": ("hello\n", "mapping"),
        "section list": ("name: t\ncamera: [1, 2]\n", "camera"),
        "section scalar": ("name: t\npuddles: 5\n", "puddles"),
        "range as list": ("name: t\npuddles: {diameter_m: [1, 2]}\n", "puddles.diameter_m"),
        "unknown key": ("name: t\ncamera: {zoom: 2}\n", "camera.zoom"),
        "bad name": ("name: 'a b'\n", "name"),
        "yaml syntax": ("name: [t\n", "not valid YAML"),
        "yaml tag": ("name: !!python/object:os.system t\n", "not valid YAML"),
        "empty file": ("", "name"),
        "frames 2.5": ("name: t\ndrive: {frames: 2.5}\n", "drive.frames"),
        "frames string": ("name: t\ndrive: {frames: many}\n", "drive.frames"),
        "sun mixed": ("name: t\nsky: {sun: {zenith_deg: 3, latitude_deg: 1}}\n", "sky.sun"),
        "sun time": (
            "name: t\nsky: {sun: {latitude_deg: 1, longitude_deg: 2, time_utc: noon}}\n",
            "ISO 8601",
        ),
        "drive off the road": ("name: t\ndrive: {frames: 9999, speed_mps: 30}\n", "ground.length_m"),
    }
    for name, (text, needle) in shapes.items():
        cases.append(
            Case(
                "wrong input",
                name,
                ["render", scene_file(name.replace(" ", "_"), text), "--out", out],
                "user",
                needle,
            )
        )
    cases.append(
        Case(
            "wrong input",
            "non-UTF-8 scene",
            ["render", scene_file("latin1", b"name: t\n# caf\xe9\n"), "--out", out],
            "user",
            "latin1.yaml",
        )
    )
    cases.append(
        Case("wrong input", "scene is a folder", ["render", str(root), "--out", out], "user", str(root))
    )
    cases.append(
        Case("wrong input", "missing scene", ["render", "nope.yaml", "--out", out], "user", "nope.yaml")
    )
    listed = scene_file("camlist", "name: t\ncamera: [1, 2]\n")
    overrides = {
        "section list + --resolution": ([listed, "--resolution", "64x36"], "camera"),
        "--frames 0": ([str(base), "--frames", "0"], "--frames"),
        "--frames 1e9": ([str(base), "--frames", "1000000000"], "--frames"),
        "--spp 1e9": ([str(base), "--spp", "100000000"], "--spp"),
        "--seed -1": ([str(base), "--seed", "-1"], "--seed"),
        "--resolution 8x8": ([str(base), "--resolution", "8x8"], "--resolution"),
        "--resolution axb": ([str(base), "--resolution", "axb"], "--resolution"),
        "--backend slurm": ([str(base), "--backend", "slurm"], "--backend"),
        "--address without ray": ([str(base), "--address", "1.2.3.4:6379"], "--backend ray"),
    }
    for name, (argv, needle) in overrides.items():
        cases.append(Case("override", name, ["render", *argv, "--out", out], "user", needle))
    return cases


def _corrupt(path: Path, how: str) -> None:
    raw = path.read_bytes()
    if how == "truncate":
        path.write_bytes(raw[: len(raw) // 2])
    elif how == "flip":
        data = bytearray(raw)
        data[-7] ^= 0x20
        path.write_bytes(bytes(data))
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "delete":
        path.unlink()


def dataset_cases(root: Path, scene: Path, clean: Path) -> list[Case]:
    """Damage a rendered dataset; a rerun must repair it byte for byte and bless nothing else."""
    from polarwater_simulator.dataset import frame_paths
    from polarwater_simulator.manifest import dataset_files, verify

    clean_bytes = {rel: (clean / rel).read_bytes() for rel in dataset_files(clean)}
    cases = []

    def damaged(name: str, damage: Callable[[Path], None], strays: tuple[str, ...] = ()) -> None:
        folder = root / "damaged" / name.replace(" ", "_").replace("/", "_")

        def setup() -> None:
            shutil.rmtree(folder, ignore_errors=True)
            shutil.copytree(clean, folder)
            damage(folder)

        def check() -> str | None:
            report = verify(folder)
            if report["missing"] or report["corrupted"] or sorted(report["unlisted"]) != sorted(strays):
                return f"verify after rerun: {report}"
            now = {rel: (folder / rel).read_bytes() for rel in dataset_files(folder) if rel not in strays}
            if now != clean_bytes:
                return "rerun is not byte-identical to a clean render"
            return None

        cases.append(
            Case(
                "resume",
                name,
                ["render", str(scene), "--out", str(folder), "-q"],
                "repair",
                check=check,
                setup=setup,
            )
        )

    f0 = frame_paths("tiny", 0, "png")
    for layer in ("image", "stokes_left", "mask", "depth", "meta"):
        for how in ("truncate", "flip", "empty", "delete"):
            damaged(f"{how} {layer}", lambda d, layer=layer, how=how: _corrupt(d / f0[layer], how))
    for name in (
        "calibration.json",
        "tiny_train.txt",
        "meta/tiny/scene.json",
        "timings.json",
        "dataset.json",
        "SN0.conf",
    ):
        damaged(f"truncate {name}", lambda d, name=name: _corrupt(d / name, "truncate"))
    for name, content in {
        "list": b"[]",
        "string": b'"x"',
        "files list": b'{"format_version": 2, "files": []}',
        "bad digest": b'{"format_version": 2, "files": {"meta/tiny/scene.json": "00"}}',
        "traversal": b'{"format_version": 2, "files": {"../etc": "' + b"0" * 64 + b'"}}',
        "truncated": b'{"format_version": 2, "fil',
        "non-UTF-8": b"\xff\xfe\x00",
    }.items():
        damaged(f"manifest {name}", lambda d, content=content: (d / "manifest.json").write_bytes(content))
    damaged("meta wrong JSON type", lambda d: (d / f0["meta"]).write_text("[1, 2]"))
    damaged("meta non-UTF-8", lambda d: (d / f0["meta"]).write_bytes(b"\xff{}"))
    damaged("timings wrong type", lambda d: (d / "timings.json").write_text('{"frames": []}'))
    for stray in (
        ".hidden",
        "video_tiny/.x.png",
        "gt/tiny/manifest.json",
        "meta/tiny/timings.json",
        "extra.txt",
    ):
        damaged(f"stray {stray}", lambda d, stray=stray: (d / stray).write_text("{}"), strays=(stray,))
    damaged(
        "stale temp file", lambda d: (d / "video_tiny" / ".img_000000000.png.tmp-host-1-ab").write_bytes(b"x")
    )

    other = root / "other_scene"

    def other_setup() -> None:
        shutil.rmtree(other, ignore_errors=True)
        shutil.copytree(clean, other)
        (other / "meta/tiny/scene.json").write_bytes(b"{")

    other_yaml = root / "other.yaml"
    other_yaml.write_text(json.dumps({**TINY, "seed": 9}))
    cases.append(
        Case(
            "resume",
            "other scene, scene.json damaged",
            ["render", str(other_yaml), "--out", str(other)],
            "user",
            "different scene",
            setup=other_setup,
        )
    )
    cases.append(
        Case(
            "resume",
            "other scene",
            ["render", str(other_yaml), "--out", str(clean)],
            "user",
            "different scene",
        )
    )
    for name, content in {
        "list": b"[]",
        "truncated": b'{"format',
        "bad digest": b'{"format_version": 2, "files": {"a": 1}}',
    }.items():
        folder = root / "verify" / name.replace(" ", "_")

        def setup(folder: Path = folder, content: bytes = content) -> None:
            shutil.rmtree(folder, ignore_errors=True)
            shutil.copytree(clean, folder)
            (folder / "manifest.json").write_bytes(content)

        cases.append(
            Case("verify", f"manifest {name}", ["verify", str(folder)], "user", "manifest.json", setup=setup)
        )
    cases.append(Case("verify", "no folder", ["verify", str(root / "nope")], "user", "nope"))
    cases.append(Case("verify", "no manifest", ["verify", str(root)], "user", "manifest.json"))
    return cases


def output_cases(root: Path, scene: Path, data: Path, model: Path) -> list[Case]:
    """Outputs in the way: files, read-only file systems, full disks, a held lock."""
    cases = []
    blocker = root / "blocker"
    blocker.write_text("x")
    for name, argv in {
        "render --out file": ["render", str(scene), "--out", str(blocker)],
        "render --out under file": ["render", str(scene), "--out", str(blocker / "d")],
        "sky --out file": ["sky", "--out", str(blocker), "--spp", "1"],
        "validate --out file": ["validate", "--quick", "--out", str(blocker)],
        "train --out folder": ["train", str(data), "--seq", "synth", "--out", str(root)],
        "predict --out file": ["predict", str(model), str(data / "video_synth"), "--out", str(blocker)],
        "evaluate --json folder": ["evaluate", str(model), str(data), "--seq", "synth", "--json", str(root)],
        "experiment --out file": ["experiment", "table1", "--quick", "--out", str(blocker)],
        "demo --out file": ["demo", "--out", str(blocker)],
    }.items():
        cases.append(Case("output", name, argv, "user", str(blocker) if "folder" not in name else str(root)))
    ro = root / "ro"
    if tmpfs(ro, "64k", read_only=True):
        for name, argv in {
            "render read-only": ["render", str(scene), "--out", str(ro / "d")],
            "train read-only": ["train", str(data), "--seq", "synth", "--out", str(ro / "m.npz")],
            "predict read-only": ["predict", str(model), str(data / "video_synth"), "--out", str(ro / "p")],
            "evaluate --json read-only": [
                "evaluate",
                str(model),
                str(data),
                "--seq",
                "synth",
                "--json",
                str(ro / "r.json"),
            ],
            "sky read-only": ["sky", "--out", str(ro / "s"), "--spp", "1"],
        }.items():
            cases.append(Case("output", name, argv, "user", str(ro)))
    full = root / "full"
    if tmpfs(full, "96k"):
        good = model.read_bytes()

        def filled() -> None:
            for p in full.iterdir():
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            (full / "model.npz").write_bytes(good)
            fill(full)

        def no_fragments() -> str | None:
            temps = [p for p in full.rglob(".*") if ".tmp-" in p.name]
            if temps:
                return f"temp files left: {temps}"
            if (full / "model.npz").read_bytes() != good:
                return "the old model was damaged"
            for p in full.rglob("*"):
                if p.is_file() and p.stat().st_size == 0:
                    return f"empty file left: {p}"
            return None

        for name, argv in {
            "render full disk": ["render", str(scene), "--out", str(full / "d")],
            "train full disk": ["train", str(data), "--seq", "synth", "--out", str(full / "model.npz")],
            "evaluate --json full disk": [
                "evaluate",
                str(model),
                str(data),
                "--seq",
                "synth",
                "--json",
                str(full / "r.json"),
            ],
            "predict full disk": ["predict", str(model), str(data / "video_synth"), "--out", str(full / "p")],
            "sky full disk": ["sky", "--out", str(full / "s"), "--spp", "1"],
        }.items():
            cases.append(
                Case(
                    "full disk",
                    name,
                    argv,
                    "user",
                    "No space left on device",
                    check=no_fragments,
                    setup=filled,
                )
            )
    locked = root / "locked"
    holder: list[subprocess.Popen] = []

    def hold() -> None:
        locked.mkdir(exist_ok=True)
        child = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "import sys; from polarwater_detector import fileio\n"
                "with fileio.folder_lock(sys.argv[1]):\n    print('x', flush=True); sys.stdin.readline()",
                str(locked),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert child.stdout is not None
        child.stdout.readline()
        holder.append(child)

    def release() -> str | None:
        for child in holder:
            child.kill()
            child.wait()
        return None

    cases.append(
        Case(
            "lock",
            "render into a held folder",
            ["render", str(scene), "--out", str(locked)],
            "user",
            "in use by process",
            setup=hold,
            check=release,
        )
    )
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        free_port = probe.getsockname()[1]
    cases.append(
        Case(
            "ray",
            "--address refused",
            [
                "render",
                str(scene),
                "--out",
                str(root / "r1"),
                "--backend",
                "ray",
                "--address",
                f"127.0.0.1:{free_port}",
            ],
            "user",
            f"127.0.0.1:{free_port}",
        )
    )
    cases.append(
        Case(
            "ray",
            "--address unroutable",
            [
                "render",
                str(scene),
                "--out",
                str(root / "r2"),
                "--backend",
                "ray",
                "--address",
                "192.0.2.1:6379",
            ],
            "user",
            "192.0.2.1:6379",
        )
    )
    cases.append(
        Case(
            "ray",
            "--address malformed",
            ["render", str(scene), "--out", str(root / "r3"), "--backend", "ray", "--address", "nohost"],
            "user",
            "nohost",
        )
    )
    return cases


def detector_cases(root: Path, data: Path, model: Path) -> list[Case]:
    """Models, frames, split lists and calibrations that are wrong."""
    import cv2

    cases = []
    bad = root / "badmodels"
    bad.mkdir()
    raw = model.read_bytes()
    (bad / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    (bad / "empty.npz").write_bytes(b"")
    (bad / "random.npz").write_bytes(os.urandom(2000))
    flipped = bytearray(raw)
    flipped[_array_byte(model)] ^= 0xFF  # inside the largest array's data
    (bad / "flipped.npz").write_bytes(bytes(flipped))
    np.save(bad / "array.npy", np.zeros(4))
    np.savez(bad / "other.npz", a=np.zeros(3))
    np.savez(bad / "pickled.npz", a=np.array([{"x": 1}], dtype=object))
    (bad / "folder.npz").mkdir()
    for path in sorted(bad.iterdir()):
        cases.append(
            Case("model", path.name, ["evaluate", str(path), str(data), "--seq", "synth"], "user", path.name)
        )
    cases.append(
        Case(
            "model",
            "missing",
            ["evaluate", str(bad / "nope.npz"), str(data), "--seq", "synth"],
            "user",
            "nope.npz",
        )
    )

    def variant(name: str, change: Callable[[Path], None]) -> Path:
        folder = root / "synth_variants" / name
        shutil.copytree(data, folder)
        change(folder)
        return folder

    def frame0(folder: Path) -> Path:
        return sorted((folder / "video_synth").iterdir())[0]

    def grey(folder: Path) -> None:
        path = frame0(folder)
        cv2.imwrite(str(path), cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2GRAY))

    def grey3(folder: Path) -> None:
        path = frame0(folder)
        g = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2GRAY)
        cv2.imwrite(str(path), cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))

    def deep(folder: Path) -> None:
        path = frame0(folder)
        cv2.imwrite(str(path), cv2.imread(str(path)).astype(np.uint16) * 256)

    def truncated_frame(folder: Path) -> None:
        _corrupt(frame0(folder), "truncate")

    grey3_folder = variant("grey_stored_as_colour", grey3)
    cases.append(
        Case(
            "detector",
            "train: grey stored as colour (read, with a warning)",
            ["train", str(grey3_folder), "--seq", "synth", "--out", str(root / "m3.npz")],
            "ok",
            warning="a grey image stored as colour",
        )
    )
    for name, change, needle in (
        ("grey frame", grey, "grey"),
        ("16-bit frame", deep, "8-bit"),
        ("truncated frame", truncated_frame, "img_"),
        ("non-UTF-8 split list", lambda f: (f / "synth_train.txt").write_bytes(b"\xe9\n"), "synth_train.txt"),
        (
            "split list one column",
            lambda f: (f / "synth_train.txt").write_text("video_synth/img_000000000.png\n"),
            "synth_train.txt:1",
        ),
        ("split list missing file", lambda f: (f / "synth_train.txt").write_text("a.png b.png\n"), "a.png"),
        ("calibration truncated", lambda f: _corrupt(f / "calibration.json", "truncate"), "calibration"),
        (
            "calibration NaN",
            lambda f: (f / "calibration.json").write_text(
                json.dumps({**json.loads((data / "calibration.json").read_text()), "fx": float("nan")})
            ),
            "fx",
        ),
        ("calibration list", lambda f: (f / "calibration.json").write_text("[1]"), "calibration"),
        ("calibration non-UTF-8", lambda f: (f / "calibration.json").write_bytes(b"\xff"), "calibration"),
        (
            "mask wrong size",
            lambda f: cv2.imwrite(str(sorted((f / "masks/synth").iterdir())[0]), np.zeros((5, 5), np.uint8)),
            "mask",
        ),
        (
            "no water anywhere",
            lambda f: [
                cv2.imwrite(str(m), np.zeros((180, 320), np.uint8)) for m in (f / "masks/synth").iterdir()
            ],
            "water",
        ),
    ):
        folder = variant(name.replace(" ", "_"), change)
        cases.append(
            Case(
                "detector",
                f"train: {name}",
                ["train", str(folder), "--seq", "synth", "--out", str(root / "m.npz")],
                "user",
                needle,
            )
        )
    for name, argv, needle in (
        (
            "unknown feature",
            ["train", str(data), "--seq", "synth", "--features", "hue", "--out", str(root / "m.npz")],
            "hue",
        ),
        (
            "no sequence",
            ["train", str(data), "--seq", "nope", "--out", str(root / "m.npz")],
            "nope_train.txt",
        ),
        ("bad remap", ["evaluate", str(model), str(data), "--seq", "synth", "--remap", "x"], "--remap"),
        (
            "predict missing input",
            ["predict", str(model), str(root / "none.png"), "--out", str(root / "p")],
            "none.png",
        ),
        (
            "predict empty folder",
            ["predict", str(model), str(bad / "folder.npz"), "--out", str(root / "p")],
            "no frames",
        ),
        (
            "predict bad --calib",
            [
                "predict",
                str(model),
                str(data / "video_synth"),
                "--calib",
                str(root / "tiny.yaml"),
                "--out",
                str(root / "p"),
            ],
            "tiny.yaml",
        ),
    ):
        cases.append(Case("detector", name, argv, "user", needle))
    return cases


def _array_byte(model: Path) -> int:
    """Offset of a byte in the middle of the largest array stored in an ``.npz``."""
    import struct
    import zipfile

    with zipfile.ZipFile(model) as archive:
        info = max(archive.infolist(), key=lambda item: item.file_size)
    header = model.read_bytes()[info.header_offset : info.header_offset + 30]
    name_length, extra_length = struct.unpack("<HH", header[26:30])
    return info.header_offset + 30 + name_length + extra_length + info.compress_size // 2


def misc_cases(root: Path) -> list[Case]:
    """Report and sky inputs."""
    cases = []
    for name, content, needle in (
        ("validation {}", b"{}", "validation.json"),
        ("validation truncated", b'{"checks": [', "validation.json"),
        ("validation list", b"[]", "validation.json"),
        ("validation checks number", b'{"checks": 1}', "validation.json"),
        ("validation non-UTF-8", b"\xff", "validation.json"),
    ):
        folder = root / "reports" / name.replace(" ", "_")
        (folder / "validate").mkdir(parents=True)
        (folder / "validate" / "validation.json").write_bytes(content)
        cases.append(Case("report", name, ["report", str(folder)], "user", needle))
    cases.append(
        Case("report", "empty folder", ["report", str(root / "reports")], "user", "no experiment results")
    )
    cases.append(Case("report", "no folder", ["report", str(root / "nope")], "user", "nope"))
    for name, argv, needle in (
        ("sky nan zenith", ["sky", "--sun-zenith", "nan"], "--sun-zenith"),
        ("sky bad time", ["sky", "--site", "on_road", "--time", "noon"], "--time"),
        ("sky bad site", ["sky", "--site", "mars"], "--site"),
        ("sky eta inf", ["sky", "--eta-max", "inf"], "--eta-max"),
        ("validate n nan", ["validate", "--n", "nan"], "--n"),
        ("bad variant", ["--variant", "gpu", "sky"], "variant"),
    ):
        cases.append(Case("cli", name, argv, "user", needle))
    return cases


def _unchanged(
    victim: Path, text: str, links: tuple[Path, ...] = (), absent: tuple[Path, ...] = ()
) -> Callable[[], str | None]:
    """A check: ``victim`` still holds ``text``, each of ``links`` is still a link, ``absent`` not created."""

    def check() -> str | None:
        if victim.read_text() != text:
            return f"{victim} was written through a link"
        if any(not link.is_symlink() for link in links):
            return "a link was replaced"
        created = [path for path in absent if path.exists()]
        return f"created outside the folder: {created}" if created else None

    return check


def policy_cases(root: Path, scene: Path, data: Path, model: Path) -> list[Case]:
    """Outputs that are links, devices or pipes; predict names that collide; a report's linked figure."""
    cases = []
    base = root / "policy"
    base.mkdir()
    victim = base / "precious.txt"
    victim.write_text("precious")
    dangling = base / "created_outside.txt"

    def linked_lock(folder: Path, target: Path) -> Callable[[], None]:
        def setup() -> None:
            folder.mkdir(exist_ok=True)
            lock = folder / ".polarwater.lock"
            lock.unlink(missing_ok=True)
            lock.symlink_to(target)

        return setup

    for name, target in (("to a file elsewhere", victim), ("dangling", dangling)):
        folder = base / f"lock_{name.split()[0]}"
        cases.append(
            Case(
                "link",
                f"render: lock file is a link {name}",
                ["render", str(scene), "--out", str(folder), "-q"],
                "user",
                "lock file is a symbolic link",
                setup=linked_lock(folder, target),
                check=_unchanged(victim, "precious", absent=(dangling,)),
            )
        )
    model_link, json_link, null_link = base / "model.npz", base / "report.json", base / "null.json"
    model_link.symlink_to(victim)
    json_link.symlink_to(dangling)
    null_link.symlink_to(os.devnull)
    pipe = base / "pipe.json"
    os.mkfifo(pipe)
    evaluate = ["evaluate", str(model), str(data), "--seq", "synth", "--json"]
    for name, argv, needle in (
        (
            "train --out link to a file",
            ["train", str(data), "--seq", "synth", "--out", str(model_link)],
            "symbolic link",
        ),
        ("evaluate --json dangling link", [*evaluate, str(json_link)], "symbolic link"),
        ("evaluate --json link to /dev/null", [*evaluate, str(null_link)], "symbolic link"),
        ("evaluate --json named pipe", [*evaluate, str(pipe)], "named pipe"),
    ):
        check = _unchanged(victim, "precious", (model_link, json_link, null_link), (dangling,))
        cases.append(Case("link", name, argv, "user", needle, check=check))
    device = base / "null_device"  # a character device of our own, never /dev/null itself
    with contextlib.suppress(OSError):  # root (CAP_MKNOD) only
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    if device.exists():
        cases.append(
            Case(
                "link",
                "evaluate --json a character device",
                [*evaluate, str(device)],
                "user",
                "character device",
                check=lambda: None if stat.S_ISCHR(device.lstat().st_mode) else "the device was replaced",
            )
        )
    first = sorted((data / "video_synth").iterdir())[0]
    for name, files in (
        ("left_ and right_ of one number", ("left_cam_000000001.png", "right_cam_000000001.png")),
        ("frame.png beside img_000000000.png", ("frame.png", "img_000000000.png")),
    ):
        folder = base / name.split()[0].replace(".", "_")
        folder.mkdir()
        for file in files:
            shutil.copy(first, folder / file)
        out = base / f"pred_{folder.name}"
        cases.append(
            Case(
                "names",
                f"predict: {name}",
                ["predict", str(model), str(folder), "--out", str(out)],
                "user",
                "would both be written as frame",
                check=lambda out=out: f"{out} was created" if out.exists() else None,
            )
        )
    for command, argv in (
        ("predict", ["predict", str(model), str(first), "--out", ""]),
        ("train", ["train", str(data), "--seq", "synth", "--out", ""]),
        ("render", ["render", str(scene), "--out", ""]),
    ):
        cases.append(Case("names", f"{command} --out ''", argv, "user", "''"))
    results = base / "results"
    results.mkdir()
    secret = base / "id_rsa"
    secret.write_text("PRIVATE KEY")
    (results / "examples.png").symlink_to(secret)

    def not_embedded() -> str | None:
        page = (results / "report.html").read_text()
        return "the linked file was embedded" if "UFJJVkFURSBLRVk" in page else None  # base64 of it

    cases.append(
        Case(
            "report link",
            "figure is a link to a file elsewhere",
            ["report", str(results)],
            "ok",
            warning="not embedded in the report, it is a symbolic link",
            check=not_embedded,
        )
    )
    return cases


def limit_cases(root: Path, data: Path, model: Path) -> list[Case]:
    """Values at Python's and the libraries' limits, seeds wider than their use, masks stored 0 / 1."""
    import cv2
    from polarwater_detector import layout
    from polarwater_detector.intrinsics import Intrinsics

    cases = []
    base = root / "limits"
    base.mkdir()
    deep, huge = "[" * 20_000 + "]" * 20_000, "9" * 5000
    out = str(root / "never")
    for name, text, needle in (
        (
            "duplicate section",
            "name: t\ncamera: {width: 64}\ncamera: {width: 32}\n",
            "duplicate key 'camera'",
        ),
        ("duplicate key", "name: t\ncamera:\n  width: 64\n  width: 32\n", "duplicate key 'width'"),
        ("deep nesting", deep, "recursion limit"),
        ("5000-digit integer", f"name: t\nseed: {huge}\n", "Python's limits"),
        ("seed 2**32", f"name: t\nseed: {2**32}\n", "seed"),
    ):
        path = base / f"{name.replace(' ', '_')}.yaml"
        path.write_text(text)
        cases.append(Case("limits", f"scene: {name}", ["render", str(path), "--out", out], "user", needle))

    def folder_with(name: str, change: Callable[[Path], None]) -> Path:
        folder = base / name
        shutil.copytree(data, folder)
        change(folder)
        return folder

    def manifest(content: str) -> Callable[[Path], None]:
        return lambda folder: (folder / "manifest.json").write_text(content)

    for name, content in (("deep", deep), ("5000-digit integer", '{"format_version": ' + huge + "}")):
        folder = folder_with(f"manifest_{name.split()[0]}", manifest(content))
        cases.append(
            Case("limits", f"verify: manifest {name}", ["verify", str(folder)], "user", "manifest.json")
        )
    record = json.loads((data / "calibration.json").read_text())
    view = Intrinsics.centred(int(record["width"]), int(record["height"]), float(record["fx"]))

    def calibration(text: str) -> Callable[[Path], None]:
        return lambda folder: (folder / "calibration.json").write_text(text)

    def zed(old: str, new: str) -> Callable[[Path], None]:
        def change(folder: Path) -> None:
            (folder / "calibration.json").unlink()
            (folder / "SN1.conf").write_text(layout.zed_conf_text(view, 0.12).replace(old, new, 1))

        return change

    for name, change, needle in (
        ("calibration width NaN", calibration(json.dumps({**record, "width": float("nan")})), "width"),
        (
            "calibration height Infinity",
            calibration(json.dumps({**record, "height": float("inf")})),
            "height",
        ),
        (
            "calibration fx of 401 digits",
            calibration(json.dumps({**record, "fx": "RAW"}).replace('"RAW"', "1" + "0" * 400)),
            "fx",
        ),
        ("calibration deep", calibration(deep), "calibration.json"),
        ("SN1.conf RX_HD=nan", zed("RX_HD=0", "RX_HD=nan"), "RX_HD"),
        ("SN1.conf TY_HD=nan", zed("TY_HD=0", "TY_HD=nan"), "TY_HD"),
        ("SN1.conf % in a value", zed("RZ_HD=0", "RZ_HD=5%"), "RZ_HD"),
    ):
        folder = folder_with(name.replace(" ", "_").replace("%", "pct"), change)
        argv = ["train", str(folder), "--seq", "synth", "--out", str(base / "m.npz")]
        cases.append(Case("limits", f"train: {name}", argv, "user", needle))
    for seed in ("-1", str(2**32)):
        argv = ["train", str(data), "--seq", "synth", "--seed", seed, "--out", str(base / "m.npz")]
        cases.append(Case("seed", f"train --seed {seed}", argv, "user", "--seed"))
    scene = base / "tiny_seed.yaml"
    scene.write_text(json.dumps({**TINY, "seed": 2**32 - 1}))
    cases.append(
        Case("seed", "render seed 2**32-1", ["render", str(scene), "--out", str(base / "seeded"), "-q"], "ok")
    )

    def zero_one(folder: Path) -> None:
        for path in (folder / "masks").rglob("*.png"):
            cv2.imwrite(str(path), (cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127).astype(np.uint8))

    folder = folder_with("masks_0_1", zero_one)
    cases.append(
        Case(
            "mask",
            "evaluate: masks stored as 0 / 1",
            ["evaluate", str(model), str(folder), "--seq", "synth"],
            "ok",
            warning="mask stored as 0 / 1",
        )
    )
    return cases


_SILENT_SERVERS: list[socket.socket] = []  # kept open for the run: they accept and never answer


def round3_cases(root: Path, scene: Path, clean: Path, data: Path, model: Path) -> list[Case]:
    """Issue 23's last items: scalar variant, memory, stale dataset.json, list prefix, inputs, calib, Ray."""
    from polarwater_detector import layout
    from polarwater_detector.intrinsics import Intrinsics
    from polarwater_simulator.manifest import verify
    from polarwater_simulator.memory import available_bytes, frame_bytes
    from polarwater_simulator.scene_config import parse_scene

    cases = []
    base = root / "round3"
    base.mkdir()
    never = str(base / "never")
    cases.append(
        Case(
            "variant",
            "render --variant scalar_spectral_polarized",
            ["--variant", "scalar_spectral_polarized", "render", str(scene), "--out", never],
            "user",
            "vectorized variant only",
            check=lambda: "the folder was created" if Path(never).exists() else None,
        )
    )
    huge = parse_scene({**TINY, "camera": {"width": 8192, "height": 4608, "focal_px": 4608.0}})
    available = available_bytes()
    if available is not None and frame_bytes(huge) > available:  # never render 8192x4608 for real
        cases.append(
            Case(
                "memory",
                "render --resolution 8192x4608",
                ["render", str(scene), "--resolution", "8192x4608", "--out", never],
                "user",
                "8192x4608 frame needs about",
                check=lambda: "the folder was created" if Path(never).exists() else None,
            )
        )

    def verified(folder: Path) -> str | None:
        report = verify(folder)
        return None if not any(report.values()) else f"verify after rerun: {report}"

    stale = base / "stale"

    def ghost() -> None:
        shutil.copytree(clean, stale)
        record = json.loads((stale / "dataset.json").read_text())
        record["sequences"]["ghost"] = record["sequences"]["tiny"]
        (stale / "dataset.json").write_text(json.dumps(record))

    cases.append(
        Case(
            "stale",
            "rerun with dataset.json naming a sequence whose lists are gone",
            ["render", str(scene), "--out", str(stale), "-q"],
            "ok",
            setup=ghost,
            warning="dataset.json names sequences whose split lists are not on disk",
            check=lambda: verified(stale),
        )
    )
    prefixed = base / "prefixed"

    def prefix_kept() -> str | None:
        for name in ("tiny_train.txt", "tiny_test.txt"):
            fields = (prefixed / name).read_text().split()
            if not fields or not all(
                f.startswith("../Dataset/") and "../Dataset/../" not in f for f in fields
            ):
                return f"{name} lost or doubled the prefix: {fields[:2]}"
        return verified(prefixed)

    for name, extra, setup in (
        ("render --list-prefix ../Dataset/", ["--list-prefix", "../Dataset/"], lambda: None),
        ("rerun without --list-prefix keeps it", [], None),
        ("rerun with the same --list-prefix (no second prefix)", ["--list-prefix", "../Dataset/"], None),
    ):
        cases.append(
            Case(
                "lists",
                name,
                ["render", str(scene), "--out", str(prefixed), "-q", *extra],
                "ok",
                setup=setup,
                check=prefix_kept,
            )
        )
    with_file = base / "video_file"
    shutil.copytree(data, with_file)
    (with_file / "video_notes").write_text("not a sequence")
    cases.append(
        Case(
            "inputs",
            "train: a file named video_* beside the sequences",
            ["train", str(with_file), "--seq", "synth", "--out", str(base / "m.npz")],
            "ok",
        )
    )
    frames = base / "frames"
    frames.mkdir()
    first = sorted((data / "video_synth").iterdir())[0]
    shutil.copy(first, frames / "img_000000001.png")
    (frames / "img_000000002.png").mkdir()
    cases.append(
        Case(
            "inputs",
            "predict: a folder named like a frame",
            ["predict", str(model), str(frames), "--out", str(base / "p1")],
            "user",
            "a folder named like a frame",
        )
    )
    video = base / "clip.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 16)
    cases.append(
        Case(
            "inputs",
            "predict: a corrupt .mp4 (no ffmpeg lines)",
            ["predict", str(model), str(video), "--out", str(base / "p2")],
            "user",
            "unreadable video",
        )
    )
    from polarwater_experiments.report import results_folder_from_docs

    results = results_folder_from_docs(
        Path(__file__).resolve().parents[1] / "docs" / "results", base / "results"
    )
    target = next((p for p in sorted(results.rglob("*.json")) if '"findings": [' in p.read_text()), None)
    if target is not None:
        text = target.read_text()
        at = text.index('"findings": [') + len('"findings": [')
        target.write_text(text[:at] + '"a lone \\ud800 surrogate", ' + text[at:])
        cases.append(
            Case(
                "inputs",
                "report: a lone surrogate escape in a finding",
                ["report", str(results)],
                "ok",
                warning="lone surrogate escape",
            )
        )
    record = json.loads((data / "calibration.json").read_text())
    view = Intrinsics.centred(int(record["width"]), int(record["height"]), float(record["fx"]) * 1.1)
    conf = layout.zed_conf_text(view, 0.12).replace("k1=0\n", "k1=-0.17\n")
    for name, confs, needle in (
        ("calibration.json and SN7.conf disagree", ("SN7.conf",), "rectified fx"),
        ("several ZED files", ("SN7.conf", "SN8.conf"), "choose one with --calib"),
    ):
        folder = base / f"{name.split()[0].replace('.', '_')}_{len(confs)}"
        shutil.copytree(data, folder)
        for conf_name in confs:
            (folder / conf_name).write_text(conf)
        argv = ["train", str(folder), "--seq", "synth", "--out", str(base / "m.npz")]
        cases.append(Case("calib", f"train: {name}", argv, "user", needle))
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    _SILENT_SERVERS.append(server)
    address = f"127.0.0.1:{server.getsockname()[1]}"
    cases.append(
        Case(
            "ray",
            "render --address that accepts and never answers",
            ["render", str(scene), "--backend", "ray", "--address", address, "--out", str(base / "ray")],
            "user",
            "does not answer as a Ray cluster",
        )
    )
    return cases


if __name__ == "__main__":
    sys.exit(main())
