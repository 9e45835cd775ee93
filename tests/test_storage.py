"""Storage per frame: the half-float Stokes layer, its one writer and reader, and bytes per layer."""

import io
import zipfile

import numpy as np
import pytest
from polarwater_detector import layout
from polarwater_detector.dataset import half_scale, load_gt_stokes, write_gt_stokes
from polarwater_detector.errors import DataError
from polarwater_detector.fileio import npz_bytes
from polarwater_simulator.manifest import layer_bytes
from polarwater_simulator.scene_config import RenderConfig


def _stokes(shape: tuple[int, int] = (4, 5), planes: int = 4) -> np.ndarray:
    rng = np.random.default_rng(0)
    s = rng.normal(size=(*shape, planes, 3)).astype(np.float32)
    s[:, :, 0] = np.abs(s[:, :, 0]) + 2.0
    return s


def test_npz_bytes_depend_on_the_arrays_only():
    a = {"stokes": np.arange(6, dtype=np.float16).reshape(2, 3)}
    data = npz_bytes(a)
    assert data == npz_bytes(a)
    path_info = zipfile.ZipFile(io.BytesIO(data)).infolist()
    assert [(i.filename, i.date_time) for i in path_info] == [("stokes.npy", (1980, 1, 1, 0, 0, 0))]
    with pytest.raises(ValueError, match="at least one"):
        npz_bytes({})


def test_half_and_float_layers_round_trip_through_the_one_reader(tmp_path):
    s = _stokes()
    half = tmp_path / layout.gt_path("s", "stokes_left", 0)
    exact = tmp_path / layout.gt_path("s", "stokes_float_left", 0)
    half.parent.mkdir(parents=True)
    write_gt_stokes(half, s)
    write_gt_stokes(exact, s)
    assert half.suffix == ".npz" and exact.suffix == ".npy"
    np.testing.assert_array_equal(load_gt_stokes(exact, (4, 5)), s[:, :, :3])  # S3 is not stored
    scale = half_scale(float(np.abs(s[:, :, :3]).max()))
    assert scale == 2.0**13  # the peak, about 4.6, brought into 2**15 .. 2**16
    rounded = (s[:, :, :3] * scale).astype(np.float16).astype(np.float32) / scale  # the scaling is exact
    np.testing.assert_array_equal(load_gt_stokes(half, (4, 5)), rounded)
    assert load_gt_stokes(half).dtype == np.float32
    with pytest.raises(DataError, match="shape"):
        load_gt_stokes(half, (5, 4))


def test_the_half_layer_holds_bright_and_faint_values_and_refuses_bad_input(tmp_path):
    path = tmp_path / "stokes_left_000000000.npz"
    with pytest.raises(ValueError, match="shape"):
        write_gt_stokes(path, np.zeros((4, 5, 3)))
    bright = _stokes()
    bright[0, 0, 0, 0] = 1e5  # beyond float16's 65504: scaled down by a power of two
    write_gt_stokes(path, bright)
    np.testing.assert_allclose(load_gt_stokes(path), bright[:, :, :3], rtol=2.0**-11, atol=0)
    faint = _stokes() * 1e-5  # below float16's subnormals' floor (6.1e-5): scaled up, every bit kept
    write_gt_stokes(path, faint)
    np.testing.assert_allclose(load_gt_stokes(path), faint[:, :, :3], rtol=2.0**-11, atol=0)
    path.unlink()
    bright[0, 0, 1, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        write_gt_stokes(path, bright)
    with pytest.raises(ValueError, match=r"\.npz \(half\) or \.npy"):
        write_gt_stokes(tmp_path / "stokes.exr", _stokes())
    assert not path.exists()


def test_the_reader_refuses_another_archive(tmp_path):
    path = tmp_path / "stokes_left_000000000.npz"
    path.write_bytes(npz_bytes({"stokes": np.zeros((4, 5, 3, 3), np.float16)}))
    with pytest.raises(DataError, match=r"expected the arrays \['scale', 'stokes'\]"):
        load_gt_stokes(path)
    path.write_bytes(npz_bytes({"stokes": np.zeros((4, 5, 3, 3), np.float32), "scale": np.float32(1)}))
    with pytest.raises(DataError, match="float32"):
        load_gt_stokes(path)
    path.write_bytes(npz_bytes({"stokes": np.zeros((4, 5, 3, 3), np.float16), "scale": np.float32(0)}))
    with pytest.raises(DataError, match="scale"):
        load_gt_stokes(path)
    path.write_bytes(b"not a zip")
    with pytest.raises(DataError, match="unreadable"):
        load_gt_stokes(path)


def test_render_options_pick_the_optional_layers():
    assert RenderConfig().optional_layers == layout.STOKES_LAYERS  # the default: half, no guides
    exact = RenderConfig(stokes_precision="float", guides=True)
    assert exact.optional_layers == layout.FLOAT_STOKES_LAYERS + layout.GUIDE_LAYERS
    assert RenderConfig(denoise=False, guides=True).optional_layers == layout.STOKES_LAYERS
    assert RenderConfig(stokes_layers=False, guides=True).optional_layers == ()


def test_layer_bytes_are_per_frame_and_per_layer(tmp_path):
    for frame in range(2):
        for name, size in (("image", 100), ("stokes_left", 30), ("depth", 10), ("meta", 4)):
            rel = layout.frame_paths("s", frame, "png")[name]
            (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / rel).write_bytes(b"x" * size * (frame + 1))
    (tmp_path / "dataset.json").write_text("{}")  # a sequence file: no frame's
    assert layer_bytes(tmp_path) == {
        "depth": 15.0,
        "image": 150.0,
        "meta": 6.0,
        "stokes_left": 45.0,
        "total": 216.0,
    }
    with pytest.raises(DataError, match="no frame"):
        layer_bytes(tmp_path / "gt")


def test_the_bench_line_scales_to_1280x720_and_judges_the_target():
    from polarwater_experiments.bench_dataset import storage_line

    sizes = {"image": 1e6, "stokes_left": 3e6, "total": 4e6}
    line = storage_line(sizes, 320, 180)
    assert "stokes_left 3.00, image 1.00" in line and "64.0 MB scaled to 1280x720" in line
    assert line.endswith("MISSED") and storage_line(sizes, 1280, 720).endswith("OK")
    with pytest.raises(ValueError, match="layer_bytes"):
        storage_line({"image": 1.0}, 1280, 720)
