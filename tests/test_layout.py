"""The data contract (polarwater_detector.layout): lists, SN.conf, calibration files, histories.

No rendering: the sequence files are written by the generator's own writer, the frames by hand.
"""

import json
import logging
import subprocess
import sys

import cv2
import numpy as np
import pytest
from polarwater_detector import layout
from polarwater_detector.calibration import load_calibration, read_zed_conf
from polarwater_detector.dataset import load_split
from polarwater_detector.errors import ConfigError, DataError
from polarwater_detector.intrinsics import Intrinsics
from polarwater_simulator.dataset import write_sequence_files
from polarwater_simulator.scene_config import parse_scene

W, H, F = 320, 180, 180.0


def scene(name="on_road", **drive):
    return parse_scene(
        {
            "name": name,
            "camera": {"width": W, "height": H, "focal_px": F, "cx": 161.25, "cy": 88.0},
            "drive": {"frames": 6, "earlier_step": 2 if name == "on_road" else 1, **drive},
        }
    )


def test_real_lists_have_seven_columns_and_a_full_history():
    config = scene()
    seq = config.sequence
    assert (seq.layout, seq.image_format, seq.history_frames) == ("real", "ppm", 16)
    lists = seq.split_lists()
    assert sorted(int(line.split()[0][-13:-4]) for lines in lists.values() for line in lines) == list(
        range(16, 22)
    )
    for line in lists["train"] + lists["test"]:
        image, mask, *earlier = line.split()
        number = layout.mask_frame_number(mask)
        assert image == f"video_on_road/img_{number:09d}.ppm"
        assert earlier == [f"video_on_road/img_{number - 2 * k:09d}.ppm" for k in range(1, 6)]
        assert min(int(e[-13:-4]) for e in earlier) >= 0


def test_layout_settings_are_checked():
    with pytest.raises(
        ValueError, match="history_frames 8 is less than 5 earlier frames x drive.earlier_step 2"
    ):
        scene(history_frames=8)
    with pytest.raises(ValueError, match="train list of 1 line"):
        scene(frames=3, test_fraction=0.67)
    with pytest.raises(ConfigError, match="letters and '_' only"):
        layout.SequenceLayout("road2")
    compact = parse_scene({"name": "road2", "drive": {"frames": 3}, "render": {"layout": "compact"}})
    assert compact.sequence.history_frames == 0 and compact.sequence.image_format == "png"
    assert (
        compact.sequence.split_line(1) == "video_road2/img_000000001.png masks/road2/left_mask_000000001.png"
    )


@pytest.fixture()
def written(tmp_path):
    write_sequence_files(scene("on_road"), tmp_path)
    write_sequence_files(scene("off_road", test_fraction=0.34), tmp_path)
    return tmp_path


def test_every_list_reads_with_genfromtxt_as_the_published_loaders_do(written):
    lists = sorted(written.glob("*.txt"))
    assert [p.name for p in lists] == [
        "both_road_test.txt",
        "both_road_train.txt",
        "off_road_test.txt",
        "off_road_train.txt",
        "on_road_test.txt",
        "on_road_train.txt",
    ]
    for path in lists:
        table = np.genfromtxt(path, dtype="str")
        assert table.ndim == 2 and table.shape[1] == 7, path.name
    both = np.genfromtxt(written / "both_road_train.txt", dtype="str")
    on = np.genfromtxt(written / "on_road_train.txt", dtype="str")
    off = np.genfromtxt(written / "off_road_train.txt", dtype="str")
    assert both.tolist() == off.tolist() + on.tolist()
    steps = {row[1].split("/")[1]: int(row[0][-13:-4]) - int(row[2][-13:-4]) for row in both}
    assert steps == {"on_road": 2, "off_road": 1}
    record = json.loads((written / "dataset.json").read_text())
    assert record["format_version"] == layout.FORMAT_VERSION
    assert set(record["sequences"]) == {"on_road", "off_road"}


def test_a_second_camera_in_one_folder_is_refused(written):
    other = parse_scene({"name": "off_road", "camera": {"width": 640, "height": 360, "focal_px": 360.0}})
    with pytest.raises(ValueError, match="share one camera"):
        write_sequence_files(other, written)


def _parse_conf_by_the_rules(text):
    """Parse the format by the authors' parser's rules: '[SECTION]' lines, then 'key=value', no spaces."""
    sections, current = {}, None
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        if line[0] == "[" and line[-1] == "]":
            current = sections.setdefault(line[1:-1], {})
        else:
            key, value = line.split("=")
            assert key == key.strip() and value == value.strip()
            current[key] = float(value)
    return sections


def test_sn_conf_agrees_with_calibration_json(written):
    calib_json = json.loads((written / "calibration.json").read_text())
    text = (written / "SN0.conf").read_text()
    sections = _parse_conf_by_the_rules(text)
    sizes = {"2K": (2208, 1242), "FHD": (1920, 1080), "HD": (1280, 720), "VGA": (672, 376)}
    zoom = {"2K": 2.0, "FHD": 2.0, "HD": 1.0, "VGA": 0.5}  # the real ZED file: focal 2x, 2x, 1x, 0.5x HD's
    hd = 720 / H  # HD is the rendered (16:9) view scaled by the height ratio
    for res, (width, height) in sizes.items():
        s = hd * zoom[res]  # each other section is HD zoomed, its image centred
        for side in ("LEFT", "RIGHT"):
            sec = sections[f"{side}_CAM_{res}"]
            assert sec["fx"] == pytest.approx(F * s, rel=1e-9) and sec["fy"] == sec["fx"]
            assert sec["cx"] == pytest.approx((161.25 + 0.5) * s - 0.5 + (width - W * s) / 2, abs=1e-6)
            assert sec["cy"] == pytest.approx((88.0 + 0.5) * s - 0.5 + (height - H * s) / 2, abs=1e-6)
            assert sec["k1"] == 0 and sec["k2"] == 0
        for key in ("RX", "CV", "RZ", "TY", "TZ"):
            assert sections["STEREO"][f"{key}_{res}"] == 0
    assert sections["STEREO"]["BaseLine"] == pytest.approx(calib_json["baseline_m"] * 1000)
    # the detector reads both files to the same intrinsics, at the rendered size and at HD
    from_json = load_calibration(written / "calibration.json")
    from_conf = read_zed_conf(written / "SN0.conf", (W, H))
    for key in ("fx", "fy", "cx", "cy", "baseline_m", "width", "height"):
        assert getattr(from_conf, key) == pytest.approx(getattr(from_json, key), abs=1e-6), key
    assert from_conf.raw is None and "HD section scaled to 320x180" in from_conf.source
    hd = read_zed_conf(written / "SN0.conf", (1280, 720))
    assert (hd.fx, hd.cx, hd.source.endswith("[HD]")) == (720.0, pytest.approx(646.5), True)
    both = load_calibration(written)
    assert both.fx == from_json.fx and "agrees with" in both.source and "SN0.conf" in both.source


def test_disagreeing_files_are_an_error_naming_both(written):
    data = json.loads((written / "calibration.json").read_text())
    (written / "calibration.json").write_text(json.dumps({**data, "fx": 200.0}))
    with pytest.raises(
        DataError, match=r"calibration.json .* and .*SN0.conf .* disagree; choose one with --calib"
    ):
        load_calibration(written)
    assert load_calibration(written / "SN0.conf", (W, H)).fx == F  # --calib settles it


def test_polarizer_angles_are_read_and_a_swapped_rig_refused(written):
    data = json.loads((written / "calibration.json").read_text())
    assert (data["left_polarizer_deg"], data["right_polarizer_deg"]) == (0.0, 90.0)
    assert load_calibration(written / "calibration.json").left_polarizer_deg == 0.0
    (written / "calibration.json").write_text(
        json.dumps({**data, "left_polarizer_deg": 90.0, "right_polarizer_deg": 0.0})
    )
    with pytest.raises(DataError, match="left horizontal .0. and right vertical .90."):
        load_calibration(written / "calibration.json")
    (written / "calibration.json").write_text(json.dumps({**data, "left_polarizer_deg": 180.0}))
    assert load_calibration(written / "calibration.json").left_polarizer_deg == 180.0  # same axis


def test_sections_by_frame_size_and_ty_hd_first(tmp_path):
    text = layout.zed_conf_text(Intrinsics.zed(), 0.12)
    text = text.replace("TY_HD=0", "TY_HD=2").replace("RX_2K=0", "RX_2K=0.01").replace("TY_2K=0\n", "")
    (tmp_path / "SN5.conf").write_text(text + "TY=7\n")
    hd = read_zed_conf(tmp_path / "SN5.conf", (1280, 720))
    assert hd.raw is not None and hd.raw.translation_m == pytest.approx((-0.12, 0.002, 0.0))
    two_k = read_zed_conf(tmp_path / "SN5.conf", (2208, 1242))
    assert two_k.raw is not None and two_k.raw.rotation == (0.01, 0.0, 0.0)
    assert two_k.raw.translation_m == pytest.approx((-0.12, 0.007, 0.0))  # TY without suffix as fallback
    vga = read_zed_conf(tmp_path / "SN5.conf", (672, 376))
    assert vga.raw is None and vga.source.endswith("[VGA]")
    with pytest.raises(DataError, match="no resolution section for 640x480"):
        read_zed_conf(tmp_path / "SN5.conf", (640, 480))


@pytest.mark.parametrize("res,zoom", [("2K", 2.0), ("FHD", 2.0), ("HD", 1.0), ("VGA", 0.5)])
def test_each_section_is_picked_for_its_size_with_the_real_zed_pattern(tmp_path, res, zoom):
    """The real ZED file: 2K and FHD at twice HD's focal length, VGA at half, images centred."""
    path = tmp_path / "SN0.conf"
    path.write_text(layout.zed_conf_text(Intrinsics.zed(), 0.12))
    size = layout.ZED_RESOLUTIONS[res]
    calib = read_zed_conf(path, size)
    assert calib.source.endswith(f"SN0.conf [{res}]") and calib.view_size == size
    assert calib.fx == pytest.approx(720.0 * zoom) and calib.fy == calib.fx
    assert calib.cx == pytest.approx((639.5 + 0.5) * zoom - 0.5 + (size[0] - 1280 * zoom) / 2)
    assert calib.cy == pytest.approx((359.5 + 0.5) * zoom - 0.5 + (size[1] - 720 * zoom) / 2)


@pytest.mark.parametrize("res", ["2K", "FHD", "HD", "VGA"])
def test_a_render_at_a_zed_resolution_agrees_with_its_own_section(res):
    """calibration.json (the rendered camera) and SN0.conf's section of that size agree."""
    size = layout.ZED_RESOLUTIONS[res]
    rendered = Intrinsics.centred(*size, focal_px=0.6 * size[0], cx=size[0] / 2 - 3.0, cy=size[1] / 2 + 2.0)
    assert layout.zed_sections(rendered)[res].close_to(rendered, px=1e-9)


def test_missing_earlier_frames_fall_back_to_frames_on_disk(tmp_path, caplog):
    """The published off-road test list names '../Dataset/Dataset/images/...', which does not exist."""
    images, masks = tmp_path / "Dataset/images/off_road", tmp_path / "Dataset/masks/off_road"
    images.mkdir(parents=True)
    masks.mkdir(parents=True)
    for n in range(95, 101):
        cv2.imwrite(str(images / f"img_{n:09d}.png"), np.full((18, 64, 3), n, np.uint8))
        cv2.imwrite(str(masks / f"left_mask_{n:09d}.png"), np.zeros((18, 32), np.uint8))
    lines = []
    for n in (100, 99, 98):
        earlier = " ".join(f"../Dataset/Dataset/images/off_road/img_{n - k:09d}.png" for k in range(1, 6))
        lines.append(
            f"../Dataset/images/off_road/img_{n:09d}.png ../Dataset/masks/off_road/left_mask_{n:09d}.png "
            + earlier
        )
    lists = tmp_path / "lists"
    lists.mkdir()
    (lists / "off_road_test.txt").write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING, logger="polarwater_detector.dataset"):
        records = load_split(lists, "off_road", "test")
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1
    assert "3 of 3 lines name earlier frames that are not on disk" in warnings[0]
    assert "2 lines still lack some" in warnings[0]
    assert [p.name for p in records[0].earlier] == [f"img_{n:09d}.png" for n in range(99, 94, -1)]
    assert all(p.resolve().parent == images.resolve() for p in records[0].earlier)
    assert [r.full_history for r in records] == [True, False, False]
    assert [len(r.earlier) for r in records] == [5, 4, 3]


def test_remap_can_be_given_more_than_once():
    from polarwater_experiments.cli import build_parser

    args = build_parser().parse_args(
        ["evaluate", "m.npz", "data", "--seq", "on_road", "--remap", "/a/=x/", "--remap", "/b/=y/"]
    )
    assert args.remap == ["/a/=x/", "/b/=y/"]


def test_another_format_version_is_refused(written):
    record = json.loads((written / "dataset.json").read_text())
    (written / "dataset.json").write_text(json.dumps({**record, "format_version": 2}))
    with pytest.raises(DataError, match="dataset format version 2, this polarwater reads 3"):
        load_split(written, "on_road", "train")


def test_the_data_contract_needs_no_renderer(written):
    """The detector reads a dataset with mitsuba and drjit unimportable (no [sim] extra)."""
    code = (
        "import sys; sys.modules['mitsuba'] = None; sys.modules['drjit'] = None\n"
        "from polarwater_detector import layout, calibration, dataset\n"
        f"calib = calibration.load_calibration({str(written)!r})\n"
        "assert calib.fx == 180.0 and 'SN0.conf' in calib.source\n"
        "print(layout.FORMAT_VERSION)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == str(layout.FORMAT_VERSION)
