"""Dataset layout, split lists with prefix remap, frame and mask checks, video and folder input."""

import cv2
import numpy as np
import pytest
from polarwater_detector import layout
from polarwater_detector.dataset import (
    FrameRecord,
    load_gt_angles,
    load_gt_depth,
    load_split,
    parse_remap,
    write_gt_float,
)
from polarwater_detector.errors import DataError, MissingFileError
from polarwater_detector.images import (
    frame_index,
    iter_frames,
    read_mask,
    read_stereo_frame,
    shifted_frame_path,
    split_side_by_side,
)

W, H = 64, 36  # one view: the ZED HD 1280x720 layout scaled by 1/20


def _frame(value=0):
    left = np.full((H, W, 3), value, np.uint8)
    right = np.full((H, W, 3), 255 - value, np.uint8)
    return np.concatenate([left, right], axis=1)


def _layout(root, seq="on_road", frames=3, suffix=".ppm"):
    (root / f"video_{seq}").mkdir(parents=True)
    (root / "masks" / seq).mkdir(parents=True)
    for i in range(frames):
        cv2.imwrite(str(root / f"video_{seq}/img_{i:09d}{suffix}"), _frame(10 * i))
        mask = np.zeros((H, W), np.uint8)
        mask[20:, 10:30] = 255
        cv2.imwrite(str(root / f"masks/{seq}/left_mask_{i:09d}.png"), mask)
    return root


def test_load_split_with_remap_and_earlier(tmp_path):
    _layout(tmp_path)
    old = "/home/someone/water_on_road/"
    (tmp_path / "on_road_test.txt").write_text(
        f"{old}video_on_road/img_000000002.ppm {old}masks/on_road/left_mask_000000002.png "
        f"{old}video_on_road/img_000000000.ppm {old}video_on_road/img_000000001.ppm\n\n"
    )
    records = load_split(tmp_path, "on_road", "test", remap=parse_remap(f"{old}="))
    assert len(records) == 1
    rec = records[0]
    assert rec.image == tmp_path / "video_on_road/img_000000002.ppm" and rec.index == 2
    assert rec.earlier == (
        tmp_path / "video_on_road/img_000000000.ppm",
        tmp_path / "video_on_road/img_000000001.ppm",
    )
    left, right = read_stereo_frame(rec.image)
    assert left.shape == (H, W, 3) and left[0, 0, 0] == 20 and right[0, 0, 0] == 235
    mask = read_mask(rec.mask, left.shape[:2])
    assert mask.dtype == bool and mask.sum() == 16 * 20 and mask[25, 15] and not mask[5, 5]


def test_split_errors(tmp_path):
    _layout(tmp_path)
    with pytest.raises(MissingFileError, match="split list not found"):
        load_split(tmp_path, "on_road", "train")
    (tmp_path / "on_road_train.txt").write_text(
        "video_on_road/img_000000000.ppm masks/on_road/left_mask_000000009.png\n"
    )
    with pytest.raises(MissingFileError, match="left_mask_000000009.png"):
        load_split(tmp_path, "on_road", "train")
    (tmp_path / "on_road_train.txt").write_text("video_on_road/img_000000000.ppm\n")
    with pytest.raises(DataError, match="on_road_train.txt:1"):
        load_split(tmp_path, "on_road", "train")
    (tmp_path / "on_road_train.txt").write_text("\n")
    with pytest.raises(DataError, match="empty"):
        load_split(tmp_path, "on_road", "train")
    with pytest.raises(ValueError, match="OLD=NEW"):
        parse_remap("no-equals")


def test_frame_checks(tmp_path):
    _layout(tmp_path, suffix=".png")
    good = tmp_path / "video_on_road/img_000000000.png"
    assert split_side_by_side(_frame(), (W, H))[0].shape == (H, W, 3)
    square = tmp_path / "square.png"
    cv2.imwrite(str(square), np.zeros((H, H, 3), np.uint8))
    with pytest.raises(DataError, match="square.png.*not a side-by-side"):
        read_stereo_frame(square)
    with pytest.raises(DataError, match="expected 2560x720"):
        read_stereo_frame(good, (1280, 720))
    empty = tmp_path / "empty.ppm"
    empty.write_bytes(b"")
    with pytest.raises(DataError, match="empty.ppm"):
        read_stereo_frame(empty)
    with pytest.raises(MissingFileError, match="nothing.png"):
        read_stereo_frame(tmp_path / "nothing.png")
    with pytest.raises(DataError, match="left view is 32x18"):
        read_mask(tmp_path / "masks/on_road/left_mask_000000000.png", (18, 32))
    with pytest.raises(MissingFileError):
        read_mask(tmp_path / "masks/none.png", (H, W))


def test_colour_pngs_decode_to_opencvs_pixels_and_others_keep_opencvs_messages(tmp_path, caplog):
    """8-bit RGB(A) PNGs take imagecodecs' decoder (the same pixels as OpenCV's); the rest OpenCV's."""
    from polarwater_detector.images import _decode_colour_png, read_image

    pytest.importorskip("imagecodecs")
    rng = np.random.default_rng(5)
    smooth = cv2.GaussianBlur(rng.integers(0, 256, (37, 61, 3), dtype=np.uint8), (5, 5), 2)
    bgra = np.dstack([smooth, rng.integers(0, 256, (37, 61), dtype=np.uint8)])
    for name, image in (("bgr.png", smooth), ("bgra.png", bgra)):
        path = tmp_path / name
        cv2.imwrite(str(path), image)
        expected = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., :3]
        assert _decode_colour_png(path) is not None
        np.testing.assert_array_equal(read_image(path), expected)
    deep = tmp_path / "deep.png"
    cv2.imwrite(str(deep), smooth.astype(np.uint16) * 257)
    assert _decode_colour_png(deep) is None and _decode_colour_png(tmp_path / "nothing.png") is None
    with pytest.raises(DataError, match="deep.png: a uint16 image"):
        read_image(deep)
    cut = tmp_path / "cut.png"
    cut.write_bytes((tmp_path / "bgr.png").read_bytes()[:300])
    with caplog.at_level("DEBUG", logger="polarwater_detector.images"):
        assert _decode_colour_png(cut) is None
        with pytest.raises(DataError, match="cut.png"):
            read_image(cut)
    assert "cut.png: imagecodecs cannot decode it" in caplog.text
    damaged = bytearray((tmp_path / "bgr.png").read_bytes())
    idat = damaged.index(b"IDAT") + 4  # the first image-data chunk's data: a flipped bit breaks its CRC
    damaged[idat + 10] ^= 0x10
    (tmp_path / "crc.png").write_bytes(bytes(damaged))
    assert _decode_colour_png(tmp_path / "crc.png") is None
    with pytest.raises(DataError, match="unreadable or empty image: .*crc.png"):
        read_image(tmp_path / "crc.png")


def test_a_ppm_frame_is_read_once_by_opencv(tmp_path, monkeypatch):
    """A PPM (the real layout's frames) is told from a PNG by its first bytes, then read by OpenCV alone."""
    import builtins

    from polarwater_detector import images

    rng = np.random.default_rng(6)
    frame = rng.integers(0, 256, (9, 32, 3), dtype=np.uint8)
    path = tmp_path / "img_000000001.ppm"
    cv2.imwrite(str(path), frame)
    reads: list[int] = []
    opened = builtins.open

    class Counting:
        def __init__(self, file):
            self.file = file

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()

        def read(self, size=-1):
            data = self.file.read(size)
            reads.append(len(data))
            return data

    monkeypatch.setattr(builtins, "open", lambda p, mode="r", *a, **k: Counting(opened(p, mode, *a, **k)))
    assert images._decode_colour_png(path) is None
    monkeypatch.setattr(builtins, "open", opened)
    assert reads == [33]  # the signature's bytes only, not the frame's
    np.testing.assert_array_equal(images.read_image(path), frame)


def test_frame_names():
    assert frame_index("video/img_000000123.ppm") == 123 and frame_index("frame.png") is None
    assert shifted_frame_path("v/img_000000010.ppm", -2).name == "img_000000008.ppm"
    assert shifted_frame_path("v/img_000000001.ppm", -2) is None


def test_a_grey_picture_stored_as_colour_is_told_from_colour_beyond_the_row_checked_first():
    from polarwater_detector.images import check_colour

    rng = np.random.default_rng(0)
    grey = np.repeat(rng.integers(0, 256, (9, 16, 1), dtype=np.uint8), 3, axis=2)
    assert check_colour(grey, "grey/img.png", key=None)
    colour_elsewhere = grey.copy()
    colour_elsewhere[0, 3, 2] ^= 1  # the middle row (checked first) stays grey
    assert not check_colour(colour_elsewhere, "a/img.png")
    assert not check_colour(rng.integers(0, 256, (9, 16, 3), dtype=np.uint8), "b/img.png")
    assert not check_colour(np.full((9, 16, 3), 7, dtype=np.uint8), "c/img.png")  # uniform: not a picture


def test_iter_frames_folder_and_video(tmp_path):
    _layout(tmp_path, frames=3, suffix=".png")
    names = [name for name, _, _ in iter_frames(tmp_path / "video_on_road")]
    assert names == ["img_000000000", "img_000000001", "img_000000002"]
    video = tmp_path / "drive.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (2 * W, H))
    for i in range(4):
        writer.write(_frame(60 * i))
    writer.release()
    frames = list(iter_frames(video))
    assert [n for n, _, _ in frames] == [f"img_{i:09d}" for i in range(4)]
    assert frames[2][1].endswith("drive.avi frame 2")
    assert abs(int(frames[2][2][5, 5, 0]) - 120) < 8 and frames[0][2].shape == (H, 2 * W, 3)
    with pytest.raises(MissingFileError):
        list(iter_frames(tmp_path / "missing.mp4"))
    (tmp_path / "blank").mkdir()
    with pytest.raises(DataError, match="no frames"):
        list(iter_frames(tmp_path / "blank"))


def test_ground_truth_files(tmp_path):
    (tmp_path / "gt/s").mkdir(parents=True)
    depth = np.full((H, W), 7.5, np.float32)
    depth[:10] = np.inf
    depth[10, 0] = 0
    write_gt_float(tmp_path / layout.gt_path("s", "depth", 4), depth)
    write_gt_float(tmp_path / layout.gt_path("s", "angles", 4), np.ones((2, H, W), np.float32))
    rec = FrameRecord(tmp_path / "video_s/img_000000004.png", tmp_path / "m.png", (), "s", tmp_path)
    loaded = load_gt_depth(rec.gt_path("depth"), (H, W))
    assert np.isnan(loaded[:10]).all() and np.isnan(loaded[10, 0]) and loaded[20, 20] == 7.5
    theta, psi = load_gt_angles(rec.gt_path("angles"), (H, W))
    assert theta.shape == psi.shape == (H, W)
    with pytest.raises(DataError, match="shape"):
        load_gt_depth(rec.gt_path("depth"), (H, W + 1))
    other = FrameRecord(tmp_path / "video_s/img_000000005.png", tmp_path / "m.png", (), "s", tmp_path)
    assert other.gt_path("depth") is None
    with pytest.raises(ValueError):
        rec.gt_path("normals")
