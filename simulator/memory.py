"""A frame's memory need, estimated before rendering, against what the machine has.

A render that needs more memory than the machine (or its cgroup) has does not fail with a
message: the kernel's OOM killer or a failed allocation inside Dr.Jit ends it (SIGSEGV, no
line at all). :func:`check_memory` refuses such a render up front, in one line.

The estimate is a measured model of the peak resident memory of one frame, two views::

    BASE_BYTES + pixels * (BYTES_PER_PIXEL + layers)

measured with ``/usr/bin/time -f %M`` on the llvm variant at spp 1 without denoising:
607 MB at 160x90, 628 MB at 320x180, 715 MB at 640x360 (about 505 B per view pixel above a
fixed ~600 MB). The samples per pixel do not enter: Dr.Jit fuses the sampling loop and
accumulates into the film, and spp 64 at 320x180 peaked at 621 MB against 628 MB at spp 1.
Denoising adds OIDN's colour, albedo, normal and output buffers (float32 RGB, each view), the
guides layer the guides kept as float32 arrays, and float32 Stokes its full-precision
copies; each is counted per pixel (:func:`frame_bytes`).
"""

from __future__ import annotations

from pathlib import Path

from polarwater_detector.errors import ConfigError
from polarwater_simulator.scene_config import SceneConfig

BASE_BYTES = 640 * 2**20
"""Mitsuba, Dr.Jit's compiled kernels and the scene (measured ~600 MB peak at 160x90)."""
BYTES_PER_PIXEL = 512
"""Per view pixel, film, Stokes and sensor stages (measured ~505 B between 320x180 and 640x360)."""
DENOISE_BYTES_PER_PIXEL = 2 * 4 * 3 * 4
"""OIDN: colour, albedo, normal and output, float32 RGB, for both views."""
GUIDES_BYTES_PER_PIXEL = 2 * 6 * 4
"""The kept guides: albedo and normal, float32 RGB, both views."""
FLOAT_STOKES_BYTES_PER_PIXEL = 2 * 9 * 4
"""Float32 Stokes S0, S1, S2 x RGB, both views (half precision is counted in the base)."""
MEMINFO = Path("/proc/meminfo")
CGROUP = Path("/sys/fs/cgroup")


def frame_bytes(config: SceneConfig) -> int:
    """Estimated peak bytes to render one frame of ``config`` (see the module's model)."""
    render = config.render
    per_pixel = BYTES_PER_PIXEL
    if render.denoise:
        per_pixel += DENOISE_BYTES_PER_PIXEL
        if render.guides:
            per_pixel += GUIDES_BYTES_PER_PIXEL
    if render.stokes_precision == "float":
        per_pixel += FLOAT_STOKES_BYTES_PER_PIXEL
    return BASE_BYTES + config.camera.width * config.camera.height * per_pixel


def available_bytes(meminfo: Path = MEMINFO, cgroup: Path = CGROUP) -> int | None:
    """Bytes this process may still use: ``MemAvailable``, or less under a cgroup v2 limit.

    None when neither can be read (the check is then skipped).
    """
    found: list[int] = []
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = (cgroup / "memory.max").read_text().strip()
        if limit != "max":
            used = (
                int((cgroup / "memory.current").read_text().strip())
                if (cgroup / "memory.current").is_file()
                else 0
            )
            found.append(max(int(limit) - used, 0))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def check_memory(configs: list[SceneConfig], available: int | None = None) -> None:
    """Refuse, in one line, a render whose frame needs more memory than is available.

    Raises
    ------
    ConfigError
        The estimate of one frame (:func:`frame_bytes`) exceeds ``available`` (default:
        :func:`available_bytes`); the message names the resolution and both figures.
    """
    available = available_bytes() if available is None else available
    if available is None:
        return
    for config in configs:
        need = frame_bytes(config)
        if need > available:
            camera = config.camera
            raise ConfigError(
                f"{config.name}: a {camera.width}x{camera.height} frame needs about {need / 2**30:.1f} GiB, "
                f"this machine has {available / 2**30:.1f} GiB available (MemAvailable or the cgroup's "
                "memory.max); choose a smaller --resolution"
            )
