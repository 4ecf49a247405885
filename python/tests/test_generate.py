"""Datasets generated in Python equal `cargo xtask gen-data` byte for byte."""

import numpy as np

import im2path
from conftest import read_safetensors


def test_generate_equals_gen_data_byte_for_byte(xtask, tmp_path):
    for kind, extra_py, extra_cli in [
        ("smnist", {}, []),
        ("gray-bg", {"sizes": [60, 120]}, ["--sizes", "60,120"]),
    ]:
        out = tmp_path / kind
        xtask("gen-data", "--dataset", kind, "--per-digit", "3", "--digits", "0,8", "--seed", "7", "--out", str(out), *extra_cli)
        stored = read_safetensors(out / "data.safetensors")
        arrays = im2path.generate(kind, 3, [0, 8], 7, **extra_py)
        assert sorted(arrays) == sorted(stored), kind
        for name, (dtype, shape, raw) in stored.items():
            a = arrays[name]
            assert a.dtype == dtype and a.shape == shape, f"{kind}/{name}"
            assert a.astype(a.dtype.newbyteorder("<")).tobytes() == raw, f"{kind}/{name} differs"


def test_the_same_seed_gives_the_same_arrays_and_another_seed_others():
    a, b, c = im2path.generate("smnist", 2, seed=3), im2path.generate("smnist", 2, seed=3), im2path.generate("smnist", 2, seed=4)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["images"], c["images"])


def test_arrays_hold_what_the_dataset_format_says():
    d = im2path.generate("smnist", 4, [6, 9])
    assert d["images"].shape == (8, 40, 40) and d["images"].dtype == np.uint8
    assert set(np.unique(d["images"])) <= {0, 1}
    assert sorted(set(d["digit"].tolist())) == [6, 9]
    # Ragged paths: sample i's points are path_points[path_offsets[i]:path_offsets[i+1]].
    offsets = d["path_offsets"]
    assert offsets[0] == 0 and offsets[-1] == len(d["path_points"]) and np.all(np.diff(offsets) > 0)
    # Each sample's fitted AL-DMP reproduces its own resampled path.
    for i in range(8):
        p = im2path.AlDmp.from_vec(d["aldmp_optimal"][i])
        y, _, _ = p.integrate(np.linspace(0.0, 1.0, 200))
        assert im2path.dtw(y, d["paths_resampled"][i]).px < 0.05
    assert "smnist-ts" in im2path.dataset_kinds() and "handwriting" in im2path.dataset_kinds()


def test_fits_from_python_equal_the_generators_fits_of_the_same_paths():
    # The generator fits each path in f64 before storing its points as f32: the same fits of
    # the stored points agree to that rounding (measured: 1e-5 relative), not to O(1).
    d = im2path.generate("smnist", 3)
    o = d["path_offsets"]
    for i in range(len(d["digit"])):
        points = d["path_points"][o[i] : o[i + 1]].astype(np.float64)
        for optimal, stored in [(True, d["aldmp_optimal"][i]), (False, d["aldmp_fit"][i])]:
            v = im2path.AlDmp.fit(points, optimal=optimal).to_vec()
            assert np.abs(v - stored).max() < 3e-4 * np.abs(stored).max(), (i, optimal)
