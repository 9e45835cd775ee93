"""The dataset layout: the one data contract between the generator, the detector and the test data.

It follows the real 'water on road' data as its published loaders read it (the authors'
``utils/dataloader.py`` and ``utils/zedutils.py`` in ``loocy3/water_hazard_detection``, and the split
lists of ``Cow911/SingleImageWaterHazardDetectionWithRAU``)::

    video_<seq>/img_%09d.ppm               2560x720 side-by-side frames, left | right, 8-bit
    masks/<seq>/left_mask_%09d.png         0 / 255 water mask of the left view
    <seq>_train.txt, <seq>_test.txt        split lists, 7 columns: image, mask, 5 earlier frames
                                           (newest first, ``earlier_step`` frames apart)
    both_road_train.txt, both_road_test.txt  all sequences of the folder (the authors' default)
    SN<serial>.conf                        ZED calibration, every resolution section
    calibration.json                       rectified fx fy cx cy [px], baseline_m [m], width height
                                           [px], pose, polarizer angles [deg]
    dataset.json                           format version, layout, sequences and their settings

and, for synthetic data only::

    gt/<seq>/stokes_left_%09d.npz  ...     exact ground truth (see :data:`GT_FILES`; the Stokes
                                           images as S0, DoLP, AoLP quantized, float32 on request)
    gt/<seq>/dofp_raw_left_%09d.png ...    a DoFP rig's raw mosaics, angle images, Stokes from
                                           the raw and noise-free Stokes (:data:`DOFP_LAYERS`)
    meta/<seq>/img_%09d.json               per-frame metadata, written last
    meta/<seq>/scene.json                  the validated scene of the sequence

Two layouts exist. ``real`` (the default) is the one above: every listed frame has a full
history on disk, because the generator first renders ``history_frames`` (16, the authors'
loader's default, at least 5 x ``earlier_step``) frames that are not listed. ``compact`` writes
PNG frames, renders no history and writes 2-column lists (image, mask); the detector's
temporal filter then finds earlier frames on disk by number.

This module imports neither Mitsuba nor Dr.Jit: the detector reads datasets without the
``[sim]`` extra.
"""

from __future__ import annotations

import configparser
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from polarwater_detector.errors import CalibrationError, ConfigError, DataError
from polarwater_detector.intrinsics import ZED_HEIGHT, ZED_WIDTH, Intrinsics

FORMAT_VERSION = 4
"""Version of the layout. 4: the Stokes layers ``stokes_*`` hold S0 (float16), DoLP and AoLP (uint16
steps) as byte planes (were float16 S0, S1, S2), and ``depth`` and ``angles`` are lossless compressed
``.npz`` (were ``.npy``); 3: the Stokes layers became ``.npz`` (were float32 ``.npy``, now
``stokes_float_*`` on request). A reader of another version finds other files or other arrays, so
each version reads its own only (:func:`read_dataset_record`)."""
Layout = Literal["real", "compact"]
ImageFormat = Literal["ppm", "png"]
LAYOUTS: tuple[Layout, ...] = ("real", "compact")
IMAGE_FORMATS: tuple[ImageFormat, ...] = ("ppm", "png")
DEFAULT_IMAGE_FORMAT: dict[str, ImageFormat] = {"real": "ppm", "compact": "png"}
EARLIER_FRAMES = 5  # published lists: image, mask and 5 earlier frames
LOADER_HISTORY = 16  # the authors' loader reads the 16 frames up to a listed one, and drops lower numbers
DRIVE_FPS = 30.0  # the ZED records at 30 fps in the real data
SPLITS = ("train", "test")
BOTH = "both_road"  # the authors' loader reads both_road_<split>.txt by default
FRAME_FOLDERS = "video_*"  # glob of the sequences' frame folders
CALIBRATION_FILE = "calibration.json"
DATASET_FILE = "dataset.json"
ZED_SERIAL = 0  # SN0.conf: no real ZED has serial 0
ZED_RESOLUTIONS = {"2K": (2208, 1242), "FHD": (1920, 1080), "HD": (ZED_WIDTH, ZED_HEIGHT), "VGA": (672, 376)}
ZED_SECTION_ZOOM = {"2K": 2.0, "FHD": 2.0, "HD": 1.0, "VGA": 0.5}
"""Each ``SN*.conf`` section's focal length over HD's, as in the real ZED files (their images centred)."""
GT_FILES = {
    "stokes_left": "npz",  # S0, DoLP, AoLP x RGB, quantized (STOKES_ARRAYS), compressed .npz
    "stokes_right": "npz",
    "stokes_float_left": "npy",  # float32 (H, W, 3, 3), on request (render.stokes_precision: float)
    "stokes_float_right": "npy",
    "guides_left": "npy",  # float16 (H, W, 6): OIDN's albedo and normal guides (render.guides: true)
    "guides_right": "npy",
    "depth": "npz",  # float32 [m], inf where nothing is hit; lossless (FLOAT_BYTES, FLOAT_DELTA)
    "disparity": "png",  # uint16, KITTI: d * 256, 0 = invalid
    "instance": "png",  # uint16 puddle ids, 0 = not water
    "angles": "npz",  # float32 (2, H, W): theta, psi [rad]; lossless, delta along rows
    # a DoFP rig only (camera.polarizer.rig: dofp); camera frame: x image-right, y image-down
    "dofp_raw_left": "png",  # uint16 (H, W): the raw mosaic in DN (0 .. 2^adc_bits - 1)
    "dofp_raw_right": "png",
    "dofp_angles_left": "npy",  # float32 (4, H, W[, 3]): demosaiced 0, 45, 90, 135 deg images [DN]
    "dofp_angles_right": "npy",
    "dofp_stokes_left": "npy",  # float32 (H, W, 3, C): S0, S1, S2 from the raw [full wells]
    "dofp_stokes_right": "npy",
    "dofp_polarization_left": "npy",  # float32 (2, H, W, C): DoLP [-], AoLP [rad, 0..pi) from the raw
    "dofp_polarization_right": "npy",
    "dofp_truth_left": "npy",  # float32 (H, W, 3, 3): noise-free S0, S1, S2 x RGB, sensor axes [full wells]
    "dofp_truth_right": "npy",
}
CALIBRATION_REQUIRED = ("fx", "fy", "cx", "cy", "baseline_m", "width", "height")
CALIBRATION_OPTIONAL = (
    "camera_height_m",
    "pitch_deg",
    "roll_deg",
    "left_polarizer_deg",
    "right_polarizer_deg",
)
CALIBRATION_DOFP = "dofp"
"""``calibration.json``'s record of a DoFP rig's readout, the pattern order included (absent for films):
:meth:`polarwater_detector.dofp.DofpReadout.to_record` writes it, ``from_record`` reads it."""
_NUMBER = re.compile(r"\d+")


def image_path(seq: str, frame: int, image_format: ImageFormat = "ppm") -> str:
    """Relative path of a side-by-side frame, ``video_<seq>/img_%09d.<format>``.

    >>> image_path("on_road", 12)
    'video_on_road/img_000000012.ppm'
    """
    if image_format not in IMAGE_FORMATS:
        raise ConfigError(f"image format must be one of {', '.join(IMAGE_FORMATS)}, got {image_format!r}")
    return f"video_{seq}/img_{frame:09d}.{image_format}"


def mask_path(seq: str, frame: int) -> str:
    """Relative path of a left-view water mask, ``masks/<seq>/left_mask_%09d.png``."""
    return f"masks/{seq}/left_mask_{frame:09d}.png"


def gt_path(seq: str, kind: str, frame: int) -> str:
    """Relative path of a ground-truth file ``gt/<seq>/<kind>_%09d.<ext>`` (kinds: :data:`GT_FILES`)."""
    if kind not in GT_FILES:
        raise ValueError(f"ground-truth kind must be one of {', '.join(GT_FILES)}, got {kind!r}")
    return f"gt/{seq}/{kind}_{frame:09d}.{GT_FILES[kind]}"


def scene_path(seq: str) -> str:
    """Relative path of a sequence's validated scene configuration, ``meta/<seq>/scene.json``."""
    return f"meta/{seq}/scene.json"


def meta_path(seq: str, frame: int) -> str:
    """Relative path of a frame's metadata JSON."""
    return f"meta/{seq}/img_{frame:09d}.json"


STOKES_LAYERS = ("stokes_left", "stokes_right")
"""The default Stokes layers: a compressed ``.npz`` of :data:`STOKES_ARRAYS` (S0, DoLP, AoLP quantized)."""
FLOAT_STOKES_LAYERS = ("stokes_float_left", "stokes_float_right")
"""The float32 Stokes layers (``.npy``), written instead of :data:`STOKES_LAYERS` on request."""
STOKES_S0 = "s0"
"""The quantized Stokes ``.npz``'s uint8 (2, 3, H, W): byte planes of float16 S0 x RGB times the scale."""
STOKES_SCALE = "scale"
"""The quantized Stokes ``.npz``'s float32 scalar, a power of two: S0 = s0 / scale."""
STOKES_DOLP = "dolp"
"""The quantized Stokes ``.npz``'s uint8 (2, 3, H, W): byte planes of uint16 DoLP / :data:`DOLP_STEP`."""
STOKES_AOLP = "aolp"
"""The quantized Stokes ``.npz``'s uint8 (2, 3, H, W): byte planes of uint16 AoLP [rad] x AOLP_LEVELS / pi."""
STOKES_EXACT_INDEX = "exact_index"
"""The quantized Stokes ``.npz``'s int64 (N,): flat indices into (H, W, 3) of the pixels stored exactly."""
STOKES_EXACT = "exact"
"""The quantized Stokes ``.npz``'s float32 (N, 3): S0, S1, S2 of those pixels (S0 <= 0, DoLP out of range)."""
STOKES_ARRAYS = (STOKES_S0, STOKES_SCALE, STOKES_DOLP, STOKES_AOLP, STOKES_EXACT_INDEX, STOKES_EXACT)
DOLP_STEP = 2.0**-12
"""The DoLP step of the quantized Stokes layer [-]: within half a step (1.2e-4) of float32's, within one
step below half a step; fine enough for the luminance's AoLP to be within 1e-3 rad where its DoLP >= 0.05."""
AOLP_LEVELS = 8192
"""AoLP steps over [0, pi) of the quantized Stokes layer: within pi / 16384 = 1.9e-4 rad of float32's."""
FLOAT_BYTES = "bytes"
"""A float ground-truth ``.npz``'s uint8 (4, ...): byte planes of the float32 bits (after the delta)."""
FLOAT_DELTA = "delta"
"""A float ground-truth ``.npz``'s bool: the bits are differences along the last axis (modulo 2**32)."""
DELTA_LAYERS = ("angles",)
"""The float layers written as differences along rows: smooth angles compress 2.4x better so, depth worse."""
STOKES_PRECISIONS = {"half": STOKES_LAYERS, "float": FLOAT_STOKES_LAYERS}
"""The Stokes layers of each ``render.stokes_precision``."""
GUIDE_LAYERS = ("guides_left", "guides_right")
DOFP_LAYERS = tuple(kind for kind in GT_FILES if kind.startswith("dofp_"))
"""The layers of a DoFP rig's frame (``camera.polarizer.rig: dofp``), none for the films rig."""
OPTIONAL_LAYERS = STOKES_LAYERS + FLOAT_STOKES_LAYERS + GUIDE_LAYERS + DOFP_LAYERS


def frame_paths(
    seq: str, frame: int, image_format: ImageFormat = "ppm", optional: Iterable[str] | None = None
) -> dict[str, str]:
    """Relative paths of every file of one synthetic frame, keyed by layer.

    ``optional`` names the optional layers (:data:`STOKES_LAYERS` or :data:`FLOAT_STOKES_LAYERS`,
    :data:`GUIDE_LAYERS`, :data:`DOFP_LAYERS`) the frame has; ``None`` means all of them.

    >>> sorted(frame_paths("s", 3, "png", optional=()))
    ['angles', 'depth', 'disparity', 'image', 'instance', 'mask', 'meta']
    """
    kinds = [k for k in GT_FILES if optional is None or k in set(optional) or k not in OPTIONAL_LAYERS]
    return {
        "image": image_path(seq, frame, image_format),
        "mask": mask_path(seq, frame),
        **{kind: gt_path(seq, kind, frame) for kind in kinds},
        "meta": meta_path(seq, frame),
    }


def list_name(seq: str, split: str) -> str:
    """File name of a split list, ``<seq>_<split>.txt``."""
    return f"{seq}_{split}.txt"


def mask_frame_number(mask: str) -> int:
    """Return the frame number as the authors' loader reads it: the first number in the mask path.

    >>> mask_frame_number("masks/on_road/left_mask_000000301.png")
    301
    """
    found = _NUMBER.search(mask)
    if found is None:
        raise DataError(f"no frame number in mask path {mask!r}")
    return int(found.group())


def check_sequence_name(seq: str) -> str:
    """Refuse a sequence name with digits: the published loaders take the first number in a path."""
    if not re.fullmatch(r"[A-Za-z_]+", seq):
        raise ConfigError(
            f"sequence name {seq!r}: use letters and '_' only (loaders read the frame number as "
            "the first number in a path)"
        )
    return seq


@dataclass(frozen=True)
class SequenceLayout:
    """How one sequence is laid out on disk.

    Attributes
    ----------
    seq : str
        Sequence name (letters and ``_``).
    layout : {"real", "compact"}
        See the module docstring.
    image_format : {"ppm", "png"}
        Frame file format.
    earlier_step : int
        Frames between the earlier frames of a list line [frames].
    history_frames : int
        Frames rendered before the first listed frame (0 for ``compact``).
    frames : int
        Listed frames, numbered ``history_frames .. history_frames + frames - 1``.
    fps : float
        Frame rate of the drive [1/s].
    test_fraction : float
        Fraction of the listed frames in the test split [-].
    optional_layers : tuple of str
        The optional layers each frame has (of :data:`OPTIONAL_LAYERS`): the Stokes images, and
        with them, in a denoised dataset, the denoiser's guides; a DoFP rig's layers.
    split : {"interleaved", "stretch"}
        ``interleaved``: test frames spread evenly over the drive, between training frames.
        ``stretch``: the first ``1 - test_fraction`` of the listed frames train, and the test
        frames are the listed frames more than ``split_gap_m`` beyond the last training frame;
        the frames between are in neither list.
    spacing_m : float
        Distance between consecutive frames [m] (speed / fps), for the stretch split.
    split_gap_m : float
        Least distance between any training and any test frame of a stretch split [m].
    """

    seq: str
    layout: Layout = "real"
    image_format: ImageFormat = "ppm"
    earlier_step: int = 2
    history_frames: int = LOADER_HISTORY
    frames: int = 1
    fps: float = DRIVE_FPS
    test_fraction: float = 0.5
    optional_layers: tuple[str, ...] = STOKES_LAYERS
    split: Literal["interleaved", "stretch"] = "interleaved"
    spacing_m: float = 0.0
    split_gap_m: float = 100.0

    def __post_init__(self) -> None:
        if self.layout == "real":
            check_sequence_name(self.seq)
        if self.layout not in LAYOUTS:
            raise ConfigError(f"layout must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")
        if self.image_format not in IMAGE_FORMATS:
            raise ConfigError(f"image format must be one of {', '.join(IMAGE_FORMATS)}")
        if self.earlier_step < 1 or self.frames < 1 or self.history_frames < 0:
            raise ConfigError(f"{self.seq}: earlier_step and frames must be >= 1, history_frames >= 0")
        if self.layout == "real" and self.history_frames < self.earlier_step * EARLIER_FRAMES:
            raise ConfigError(
                f"{self.seq}: drive.history_frames {self.history_frames} is less than {EARLIER_FRAMES} "
                f"earlier frames x drive.earlier_step {self.earlier_step}; the real layout lists only "
                "frames with a full history"
            )
        if not 0.0 <= self.test_fraction <= 1.0:
            raise ConfigError(f"{self.seq}: test_fraction must lie in [0, 1], got {self.test_fraction}")
        if self.split == "stretch" and self.spacing_m <= 0.0:
            raise ConfigError(f"{self.seq}: a stretch split needs a moving drive (speed_mps > 0)")
        if self.layout == "real":
            sizes = (("train", len(self.train_frames())), ("test", len(self.test_frames())))
            for split, count in sizes:
                if count == 1:
                    raise ConfigError(
                        f"{self.seq}: drive.frames {self.frames} and drive.test_fraction "
                        f"{self.test_fraction:g} give a {split} list of 1 line, which numpy.genfromtxt "
                        "(the published loaders) reads as 1-D; the real layout needs 0 or at least 2 lines "
                        "(or use render.layout: compact)"
                    )

    @property
    def rendered_frames(self) -> Sequence[int]:
        """Every frame number written to disk.

        A stretch split renders neither the frames of its gap nor, in the compact layout, any
        frame no list names; the real layout keeps the history of every listed frame.

        >>> SequenceLayout("s", layout="compact", history_frames=0, frames=10, split="stretch",
        ...                spacing_m=40.0).rendered_frames
        [0, 1, 2, 3, 4, 7, 8, 9]
        """
        every = range(self.history_frames + self.frames)
        if self.split != "stretch":
            return every
        needed = set(range(self.history_frames)) | set(self.train_frames()) | set(self.test_frames())
        needed |= {e for f in self.test_frames() for e in self.earlier(f)}
        return sorted(needed)

    @property
    def listed_frames(self) -> range:
        """Frame numbers that appear in the split lists."""
        return range(self.history_frames, self.history_frames + self.frames)

    def paths(self, frame: int) -> dict[str, str]:
        """:func:`frame_paths` of ``frame`` in this sequence's image format."""
        return frame_paths(self.seq, frame, self.image_format, self.optional_layers)

    def earlier(self, frame: int) -> list[int]:
        """Earlier frames of a list line, newest first (none in the compact layout)."""
        if self.layout == "compact":
            return []
        return [frame - k * self.earlier_step for k in range(1, EARLIER_FRAMES + 1)]

    def split_line(self, frame: int) -> str:
        """One list line: image, mask, then the earlier frames newest first."""
        earlier = [image_path(self.seq, f, self.image_format) for f in self.earlier(frame)]
        return " ".join(
            [image_path(self.seq, frame, self.image_format), mask_path(self.seq, frame), *earlier]
        )

    def test_frames(self) -> list[int]:
        """Listed frames of the test split: ``test_fraction`` of them, spread evenly over the drive.

        A stretch split's are the frames beyond the gap after the training stretch.

        >>> SequenceLayout("s", frames=10, test_fraction=0.3).test_frames()
        [16, 20, 25]
        >>> SequenceLayout("s", frames=10, split="stretch", spacing_m=40.0).test_frames()
        [23, 24, 25]
        """
        if self.split == "stretch":
            last = self.train_frames()[-1] if self.train_frames() else self.history_frames - 1
            return [
                f for f in self.listed_frames if f > last and (f - last) * self.spacing_m > self.split_gap_m
            ]
        count = int(round(self.frames * self.test_fraction))
        if count == 0:
            return []
        picks = np.round(np.linspace(0, self.frames - 1, count))
        return sorted({self.history_frames + int(i) for i in picks})

    def train_frames(self) -> list[int]:
        """Listed frames of the training split (a stretch split's first ``1 - test_fraction``)."""
        if self.split == "stretch":
            count = self.frames - int(round(self.frames * self.test_fraction))
            return list(self.listed_frames)[:count]
        test = set(self.test_frames())
        return [f for f in self.listed_frames if f not in test]

    def split_lists(self) -> dict[str, list[str]]:
        """Lines of ``<seq>_train.txt`` and ``<seq>_test.txt``."""
        frames = {"train": self.train_frames(), "test": self.test_frames()}
        return {split: [self.split_line(f) for f in frames[split]] for split in SPLITS}

    def describe(self) -> dict[str, Any]:
        """Describe this sequence for ``dataset.json``."""
        return {
            "layout": self.layout,
            "image_format": self.image_format,
            "earlier_frames": EARLIER_FRAMES if self.layout == "real" else 0,
            "earlier_step": self.earlier_step,
            "history_frames": self.history_frames,
            "first_listed_frame": self.history_frames,
            "listed_frames": self.frames,
            "test_frames": self.test_frames(),
            "fps": self.fps,
        } | ({"split": "stretch", "split_gap_m": self.split_gap_m} if self.split == "stretch" else {})


def list_text(lines: Sequence[str]) -> str:
    """Return a split list file's text (one line per frame, newline-terminated; empty when no line)."""
    return "".join(f"{line}\n" for line in lines)


def dataset_record(
    sequences: dict[str, dict[str, Any]], scenarios: dict[str, Any] | None = None, list_prefix: str = ""
) -> dict[str, Any]:
    """Content of ``dataset.json`` for the given per-sequence records.

    ``scenarios`` (by name) record the scenarios the sequences were drawn from, each with its
    distributions and every world's role and drawn values (the dataset card's source).
    ``list_prefix`` (``render --list-prefix``), when not empty, is put before every path of
    every split list (:func:`prefixed_line`), and recorded so that a rerun keeps it.
    """
    record: dict[str, Any] = {"format_version": FORMAT_VERSION, "sequences": dict(sorted(sequences.items()))}
    if scenarios:
        record["scenarios"] = dict(sorted(scenarios.items()))
    if list_prefix:
        record["list_prefix"] = check_list_prefix(list_prefix)
    return record


def check_list_prefix(prefix: str, name: str = "--list-prefix") -> str:
    """A split lists' path prefix: text without whitespace (a list's columns are split on it).

    >>> check_list_prefix("../Dataset/")
    '../Dataset/'
    """
    if not isinstance(prefix, str) or any(c.isspace() for c in prefix) or "\0" in prefix:
        raise ConfigError(f"{name}: a path prefix without spaces, got {prefix!r}")
    return prefix


def prefixed_line(line: str, prefix: str) -> str:
    """A split list's line with ``prefix`` before each of its paths.

    >>> prefixed_line("video_a/img_000000016.ppm masks/a/left_mask_000000016.png", "../Dataset/")
    '../Dataset/video_a/img_000000016.ppm ../Dataset/masks/a/left_mask_000000016.png'
    """
    return " ".join(prefix + field for field in line.split()) if prefix else line


def unprefixed_line(line: str, prefix: str) -> str:
    """A split list's line with ``prefix`` taken off each path that starts with it (:func:`prefixed_line`)."""
    if not prefix:
        return line
    return " ".join(field.removeprefix(prefix) for field in line.split())


def read_dataset_record(data: Any, source: str) -> dict[str, Any]:
    """Check a parsed ``dataset.json``; refuse another format version (one line naming ``source``)."""
    if not isinstance(data, dict) or not isinstance(data.get("sequences"), dict):
        raise DataError(f"{source}: not a polarwater dataset record")
    if data.get("format_version") != FORMAT_VERSION:
        raise DataError(
            f"{source}: dataset format version {data.get('format_version')!r}, this polarwater reads "
            f"{FORMAT_VERSION}; render it again"
        )
    prefix = data.get("list_prefix", "")
    if not isinstance(prefix, str) or any(c.isspace() for c in prefix):
        raise DataError(f"{source}: list_prefix must be a path prefix without spaces, got {prefix!r}")
    return data


def calibration_record(
    intrinsics: Intrinsics,
    baseline_m: float,
    camera_height_m: float | None = None,
    pitch_deg: float | None = None,
    roll_deg: float | None = None,
    left_polarizer_deg: float = 0.0,
    right_polarizer_deg: float = 90.0,
    dofp: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Content of ``calibration.json``: the rectified view, baseline, pose and polarizer angles.

    Polarizer angles count from the image's horizontal towards image-up [deg]. ``dofp``, a DoFP
    rig's readout record (:data:`CALIBRATION_DOFP`: its 2x2 pattern order, colour filter, ADC and
    analyzer), is written when given.
    """
    extra = {} if dofp is None else {CALIBRATION_DOFP: dofp}
    return {
        "fx": intrinsics.fx,
        "fy": intrinsics.fy,
        "cx": intrinsics.cx,
        "cy": intrinsics.cy,
        "baseline_m": baseline_m,
        "width": intrinsics.width,
        "height": intrinsics.height,
        "camera_height_m": camera_height_m,
        "pitch_deg": pitch_deg,
        "roll_deg": roll_deg,
        "left_polarizer_deg": left_polarizer_deg,
        "right_polarizer_deg": right_polarizer_deg,
        **extra,
    }


def zed_conf_name(serial: int = ZED_SERIAL) -> str:
    """File name of a ZED calibration, ``SN<serial>.conf``."""
    return f"SN{serial}.conf"


def zed_resolution(size: tuple[int, int]) -> str | None:
    """Return the ZED resolution name (``2K``, ``FHD``, ``HD``, ``VGA``) of a view size, or None."""
    for name, section_size in ZED_RESOLUTIONS.items():
        if tuple(size) == section_size:
            return name
    return None


def zed_sections(intrinsics: Intrinsics) -> dict[str, Intrinsics]:
    """The camera of each ``SN*.conf`` resolution section, for views rendered with ``intrinsics``.

    The real ZED pattern: 2K and FHD are HD at twice its focal length, VGA at half
    (:data:`ZED_SECTION_ZOOM`, images centred: :meth:`Intrinsics.resampled`). HD is the
    rendered camera brought to 1280x720: from a ZED resolution by that pattern (so that the
    rendered resolution's section is the rendered camera itself), from any other size scaled
    by the height ratio, as the detector scales HD to such a size (:meth:`Intrinsics.scaled`).

    >>> sections = zed_sections(Intrinsics.zed())
    >>> [sections[name].fx for name in ("2K", "FHD", "HD", "VGA")]
    [1440.0, 1440.0, 720.0, 360.0]
    """
    hd_size = ZED_RESOLUTIONS["HD"]
    rendered = zed_resolution(intrinsics.size)
    if rendered is None:
        hd = intrinsics.scaled(*hd_size)
    else:
        hd = intrinsics.resampled(1.0 / ZED_SECTION_ZOOM[rendered], *hd_size)
    return {name: hd.resampled(ZED_SECTION_ZOOM[name], *size) for name, size in ZED_RESOLUTIONS.items()}


def zed_conf_text(intrinsics: Intrinsics, baseline_m: float) -> str:
    r"""Write a ZED ``SN*.conf`` of an ideal rectified rig, in the real file's format.

    Both cameras share ``intrinsics`` (distortion 0), the rotations are 0 and ``BaseLine`` is in
    mm. The resolution sections follow the real file's pattern (:func:`zed_sections`: 2K and FHD
    at twice HD's focal length, VGA at half). Lines are ``key=value`` without spaces, as the
    authors' parser needs.

    >>> text = zed_conf_text(Intrinsics.zed(), 0.12)
    >>> "[LEFT_CAM_HD]\ncx=639.5\ncy=359.5\nfx=720\nfy=720\nk1=0\nk2=0" in text
    True
    >>> "[LEFT_CAM_VGA]\ncx=335.5\ncy=187.5\nfx=360\nfy=360" in text
    True
    """
    sections = zed_sections(intrinsics)
    lines: list[str] = []
    for side in ("LEFT", "RIGHT"):
        for name, cam in sections.items():
            lines.append(f"[{side}_CAM_{name}]")
            lines += [f"{key}={_g(getattr(cam, key))}" for key in ("cx", "cy", "fx", "fy", "k1", "k2")]
            lines.append("")
    lines.append("[STEREO]")
    lines.append(f"BaseLine={_g(baseline_m * 1000.0)}")
    for key in ("TY", "TZ", "CV", "RX", "RZ"):
        lines += [f"{key}_{name}=0" for name in ZED_RESOLUTIONS]
    return "\n".join(lines) + "\n"


def parse_zed_conf(text: str, source: str) -> configparser.RawConfigParser:
    """Parse a ZED ``SN*.conf`` (INI) with its keys' case kept; one-line error naming ``source``.

    Values are taken as written: no ``%`` interpolation (``RawConfigParser``), so a ``%`` in a
    value is that character, never a lookup that raises. A section or key given twice is an
    error.
    """
    parser = configparser.RawConfigParser(strict=True)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    try:
        parser.read_string(text, source=source)
    except configparser.Error as exc:
        raise CalibrationError(
            f"calibration {source}: invalid ZED file ({str(exc).splitlines()[0]})"
        ) from None
    return parser


def _g(value: float) -> str:
    return format(float(value), ".10g")
