"""Storage per frame: the quantized Stokes and lossless float layers, their writers and readers, bytes."""

import io
import zipfile

import numpy as np
import pytest
from polarwater_detector import layout
from polarwater_detector.dataset import (
    encode_stokes,
    half_scale,
    load_gt_float,
    load_gt_stokes,
    write_gt_float,
    write_gt_stokes,
)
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


def _polarization(stokes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = stokes.astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.hypot(s[:, :, 1], s[:, :, 2]) / s[:, :, 0], 0.5 * np.arctan2(s[:, :, 2], s[:, :, 1])


def _adversarial(n: int = 64) -> np.ndarray:
    """Return (n, n, 3, 3) Stokes of every hard case.

    DoLP from 0 to 1 (some exactly 0 and 1), AoLP across the wrap at 0 / pi, S0 over 12 decades
    (dark pixels near 0), a few S0 = 0 and S0 < 0 (a spectrum's negative RGB).
    """
    rng = np.random.default_rng(3)
    edges = [0.0, 1.0, 1e-6, 1e-4, 2.0**-13, 0.5 - 2.0**-14, 1 - 1e-7]
    dolp = np.concatenate([edges, rng.random(n * n * 3 - len(edges))])
    dolp[rng.random(dolp.size) < 0.1] = rng.random(1)[0] * 1e-3  # faint polarization
    aolp = rng.choice([0.0, np.pi - 1e-6, 1e-6, np.pi / 2], dolp.size)
    aolp[dolp.size // 2 :] = rng.random(dolp.size - dolp.size // 2) * np.pi
    s0 = 10.0 ** rng.uniform(-12, 0, dolp.size)
    s0[:5] = 1.0
    s = np.stack([s0, s0 * dolp * np.cos(2 * aolp), s0 * dolp * np.sin(2 * aolp)], axis=-1)
    field = s.reshape(n, n, 3, 3).transpose(0, 1, 3, 2).astype(np.float32)  # (H, W, Stokes, RGB)
    field[0, 1, :, 0] = (0.0, 0.0, 0.0)  # unlit
    field[0, 2, :, 1] = (0.0, 1e-3, 0.0)  # S0 = 0 but polarized (RGB of a spectrum)
    field[0, 3, :, 2] = (-1e-4, 2e-5, -3e-5)  # S0 < 0
    return field


def test_quantized_and_float_layers_round_trip_through_the_one_reader(tmp_path):
    s = _stokes()
    quantized = tmp_path / layout.gt_path("s", "stokes_left", 0)
    exact = tmp_path / layout.gt_path("s", "stokes_float_left", 0)
    quantized.parent.mkdir(parents=True)
    write_gt_stokes(quantized, s)
    write_gt_stokes(exact, s)
    assert quantized.suffix == ".npz" and exact.suffix == ".npy"
    np.testing.assert_array_equal(load_gt_stokes(exact, (4, 5)), s[:, :, :3])  # S3 is not stored
    scale = half_scale(float(np.abs(s[:, :, 0]).max()))
    assert scale == 2.0**13  # the S0 peak, about 4.3, brought into 2**15 .. 2**16
    loaded = load_gt_stokes(quantized, (4, 5))
    rounded = (s[:, :, 0] * scale).astype(np.float16).astype(np.float32) / scale  # the scaling is exact
    np.testing.assert_array_equal(loaded[:, :, 0], rounded)
    assert loaded.dtype == np.float32
    with np.load(quantized) as stored:
        assert sorted(stored.files) == sorted(layout.STOKES_ARRAYS)
        assert stored[layout.STOKES_S0].shape == (2, 3, 4, 5) and stored[layout.STOKES_EXACT].shape == (0, 3)
    with pytest.raises(DataError, match="shape"):
        load_gt_stokes(quantized, (5, 4))


def test_dolp_and_aolp_of_the_quantized_layer_are_within_1e_3_of_float32_everywhere(tmp_path):
    field = _adversarial()
    path = tmp_path / "stokes_left_000000000.npz"
    write_gt_stokes(path, field)
    loaded = load_gt_stokes(path, field.shape[:2])
    (dolp, aolp), (dolp_q, aolp_q) = _polarization(field), _polarization(loaded)
    lit = field[:, :, 0] > 0
    assert lit.sum() == field[:, :, 0].size - 3
    error = np.abs(dolp_q[lit] - dolp[lit])
    assert error.max() <= layout.DOLP_STEP  # one step at most (the faint ones)
    assert error[dolp[lit] > layout.DOLP_STEP].max() <= layout.DOLP_STEP / 2 + 1e-6
    wrapped = np.abs((aolp_q - aolp + np.pi / 2) % np.pi - np.pi / 2)  # AoLP 0 and pi are one angle
    assert wrapped[lit & (dolp > 0)].max() <= np.pi / layout.AOLP_LEVELS / 2 + 1e-6 < 1e-3
    assert np.all(np.isfinite(loaded))
    unlit = ~lit  # S0 <= 0: stored exactly, as are the S0 values among float16's subnormals
    np.testing.assert_array_equal(np.moveaxis(loaded, 2, -1)[unlit], np.moveaxis(field, 2, -1)[unlit])
    assert unlit.sum() == 3
    s0 = field[:, :, 0].astype(np.float64)
    rel = np.abs(loaded[:, :, 0][lit] - s0[lit]) / s0[lit]
    assert rel.max() <= 2.0**-11  # float16's half ulp, or exact
    with np.load(path) as stored:
        assert stored[layout.STOKES_EXACT].shape[0] > 3  # the darkest pixels lie below float16's normals


def test_the_quantized_layer_refuses_bad_input_and_the_reader_another_archive(tmp_path):
    path = tmp_path / "stokes_left_000000000.npz"
    with pytest.raises(ValueError, match="shape"):
        write_gt_stokes(path, np.zeros((4, 5, 3)))
    bad = _stokes()
    bad[0, 0, 1, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        write_gt_stokes(path, bad)
    with pytest.raises(ValueError, match=r"\.npz \(quantized\) or \.npy"):
        write_gt_stokes(tmp_path / "stokes.exr", _stokes())
    assert not path.exists()
    path.write_bytes(npz_bytes({"stokes": np.zeros((4, 5, 3, 3), np.float16), "scale": np.float32(1)}))
    with pytest.raises(DataError, match="expected the arrays"):  # a version-3 layer
        load_gt_stokes(path)
    good = encode_stokes(_stokes()[:, :, :3])
    for name, value in (
        (layout.STOKES_SCALE, np.float32(0)),
        (layout.STOKES_DOLP, good[layout.STOKES_DOLP][:, :, :2]),
        (layout.STOKES_S0, good[layout.STOKES_S0].astype(np.uint16)),
        (layout.STOKES_EXACT_INDEX, np.array([60])),
    ):
        path.write_bytes(npz_bytes({**good, name: value}))
        with pytest.raises(DataError):
            load_gt_stokes(path)
    path.write_bytes(b"not a zip")
    with pytest.raises(DataError, match="unreadable"):
        load_gt_stokes(path)
    write_gt_stokes(path, _stokes(shape=(40, 50)))
    data = bytearray(path.read_bytes())
    for at in (100, len(data) // 2):  # a broken deflate stream; a payload that fails its CRC
        broken = data.copy()
        broken[at] ^= 0x40
        path.write_bytes(bytes(broken))
        with pytest.raises(DataError, match="unreadable"):
            load_gt_stokes(path)


def test_float_layers_are_lossless_and_compress(tmp_path):
    rows = np.linspace(0.1, 1.2, 64 * 80, dtype=np.float32).reshape(64, 80)
    angles = np.stack([rows, np.sin(rows)]).astype(np.float32)
    angles[0, 0, :3] = (np.nan, np.inf, -0.0)
    depth = 1.0 / rows
    depth[:10] = np.inf
    for kind, array in (("angles", angles), ("depth", depth)):
        path = tmp_path / layout.gt_path("s", kind, 0)
        write_gt_float(path, array)
        loaded = load_gt_float(path, array.shape)
        assert loaded.dtype == np.float32
        np.testing.assert_array_equal(loaded.view(np.uint32), array.view(np.uint32))  # bit for bit
        assert path.stat().st_size < array.nbytes / 2
        with np.load(path) as stored:
            assert bool(stored[layout.FLOAT_DELTA]) == (kind in layout.DELTA_LAYERS)
    with pytest.raises(DataError, match="shape"):
        load_gt_float(path, (3, 3))
    with pytest.raises(ValueError, match="npz"):
        write_gt_float(tmp_path / "depth.npy", depth)
    np.save(tmp_path / "old.npz", depth)  # one .npy array under the new name: a version-3 layer
    with pytest.raises(DataError):
        load_gt_float(tmp_path / "old.npz")


def test_render_options_pick_the_optional_layers():
    assert RenderConfig().optional_layers == layout.STOKES_LAYERS  # the default: quantized, no guides
    assert RenderConfig().denoise_quality == "high"
    with pytest.raises(ValueError):
        RenderConfig(denoise_quality="default")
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
    assert "at 1280x720 (png frames) (MB)" in storage_line(sizes, 1280, 720, "png")
    with pytest.raises(ValueError, match="layer_bytes"):
        storage_line({"image": 1.0}, 1280, 720)
