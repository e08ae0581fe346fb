"""make-data's data sets: which families each set draws on, what it writes, and what data_small holds."""

from pathlib import Path

import igl
import numpy as np
import pytest

from nmr_lite.arguments import ArgumentError
from nmr_lite.data import datasets, families
from nmr_lite.data.pairs import load_pair
from nmr_lite.data.datasets import OPEN_SETS, STYLE_SETS
from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.mesh.io import load_mesh
from nmr_lite.mesh.files import WriteError
from nmr_lite.data.open_shapes import OPEN_TEST_SHAPES
from nmr_lite.data.shapes import TEST_SHAPES
from tests.fixtures import OPEN_SHAPE_LOOPS


def test_style_sets_use_only_training_families():
    used = {family for entries in STYLE_SETS.values() for family, _, _ in entries}
    assert used <= set(families.FAMILIES) and not used & set(TEST_SHAPES)
    train = {(f, s) for folder in ("part_train", "mix_train") for f, s, _ in STYLE_SETS[folder]}
    assert ("part", 4) not in train and ("worm", 2) not in train  # the mix validation shapes are held out


def test_make_data_makes_only_the_sets_asked_for(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "STYLE_SETS", {"part_train": [("part", 0, 1)], "mix_val": [("vase", 0, 1)]})
    (tmp_path / "fish_fine.ply").write_bytes(b"an earlier fish: not in the styles set, so not in the way")
    kwargs = dict(levels=1, style_faces=150, style_fine_faces=1500, style_spacing=0.06, sets=["styles"], workers=1)
    counts = datasets.make_data_small(tmp_path, **kwargs)
    assert counts == {"part_train": 1, "mix_val": 1}
    pair = load_pair(tmp_path / "part_train" / "part0_000.npz")
    assert pair.levels == 1 and len(pair.F) <= 180 and not (tmp_path / "test").exists()
    assert (tmp_path / "mix_val" / "vase0_100.npz").is_file()  # validation pairs take seeds from 100
    with pytest.raises(WriteError, match="already holds 2 file"):
        datasets.make_data_small(tmp_path, **kwargs)
    again = datasets.make_data_small(tmp_path, **{**kwargs, "workers": 2}, overwrite=True)
    assert again == counts and np.array_equal(load_pair(tmp_path / "part_train" / "part0_000.npz").gt, pair.gt)
    assert (tmp_path / "fish_fine.ply").read_bytes().startswith(b"an earlier fish")
    with pytest.raises(ArgumentError, match="unknown dataset part"):
        datasets.make_data_small(tmp_path, sets=["fishes"])


def test_make_data_writes_the_closed_test_shapes_as_binary_ply(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "TEST_SHAPES", ["blob"])
    kwargs = dict(n_faces=150, fine_faces=1500, sets=["test"], workers=1)
    assert datasets.make_data_small(tmp_path, **kwargs) == {"test": 1}
    assert sorted(p.name for p in (tmp_path / "test").iterdir()) == ["blob_coarse.ply", "blob_gt.ply"]
    for part in ("coarse", "gt"):
        assert (tmp_path / "test" / f"blob_{part}.ply").read_bytes().startswith(b"ply\nformat binary_little_endian")
    _, F = load_mesh(tmp_path / "test" / "blob_coarse.ply")  # closed, so it passes validation
    assert len(F) == 150 and 1000 < len(load_mesh(tmp_path / "test" / "blob_gt.ply", validate=False)[1]) < 2000
    with pytest.raises(WriteError, match=r"already holds 2 file\(s\)"):  # SETS["test"] names the PLY pair
        datasets.make_data_small(tmp_path, **kwargs)


def test_make_data_makes_the_open_set(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "OPEN_SETS", {"open_train": [("tube", 0, 1)], "open_val": [("heightfield", 0, 1)]})
    monkeypatch.setattr(datasets, "OPEN_TEST_SHAPES", {"mask": OPEN_TEST_SHAPES["mask"]})
    kwargs = dict(n_faces=150, levels=1, fine_faces=1500, style_faces=150, open_fine_faces=1500, sets=["open"],
                  workers=1)
    counts = datasets.make_data_small(tmp_path, **kwargs)
    assert counts == {"open_train": 1, "open_val": 1, "test_open": 1}
    pair = load_pair(tmp_path / "open_train" / "tube0_000.npz")
    assert pair.levels == 1 and len(pair.F) <= 180 and len(boundary_loops(pair.F)) == 2
    assert len(boundary_loops(load_pair(tmp_path / "open_val" / "heightfield0_100.npz").F)) == 1
    for part in ("coarse", "gt"):
        V, F = load_mesh(tmp_path / "test_open" / f"mask_{part}.ply", validate=False)
        validate_mesh(V, F, part, allow_boundary=True)
        assert len(boundary_loops(F)) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["open_train", "open_val", "test_open"]
    with pytest.raises(WriteError, match="already holds 4 file"):
        datasets.make_data_small(tmp_path, **kwargs)


DATA = Path(__file__).resolve().parents[1] / "data_small"


def test_data_small_holds_the_open_sets():
    """What make-data wrote into data_small: every open test shape's pair, and open pairs with their loops."""
    for name in OPEN_TEST_SHAPES:
        (Vc, Fc), (Vg, Fg) = (load_mesh(DATA / "test_open" / f"{name}_{part}.ply", validate=False)
                              for part in ("coarse", "gt"))
        for V, F, part in ((Vc, Fc, "coarse"), (Vg, Fg, "gt")):
            validate_mesh(V, F, f"{name} {part}", allow_boundary=True)
            assert len(boundary_loops(F)) == OPEN_SHAPE_LOOPS[name], (name, part)
        assert 480 <= len(Fc) <= 500 and len(Fg) > 15 * len(Fc)
        assert Vg.min() == 0 and Vg.max() == 1  # the gt's unit cube
        assert np.sqrt(igl.point_mesh_squared_distance(Vc, Vg, Fg)[0].max()) < 1e-6  # coarse vertices on the fine surface
    for folder, entries in OPEN_SETS.items():
        paths = sorted((DATA / folder).glob("*.npz"))
        assert len(paths) == sum(count for _, _, count in entries), folder
        for path in paths:
            pair = load_pair(path)
            family = path.stem.rstrip("_0123456789")  # open_fish0_000 -> open_fish
            assert pair.levels == 3 and len(boundary_loops(pair.F)) == OPEN_SHAPE_LOOPS[family], path.name
