"""The Table-2-style benchmark and ``nmr-lite eval``, on small folders made here."""

import csv

import numpy as np
import pytest
import trimesh

from nmr_lite.evaluation import benchmark
from nmr_lite.evaluation.benchmark import (
    COLUMNS,
    FIGURES,
    Method,
    find_pairs,
    markdown_table,
    refine_timed,
    resolve_methods,
    run_benchmark,
    summarize,
)
from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.cli import main
from nmr_lite.mesh.io import save_mesh
from nmr_lite.mesh.checks import MeshError
from nmr_lite.evaluation.metrics import METRICS, RIM, SHARPNESS
from nmr_lite.baselines.subdivision import SCHEMES, subdivide
from tests.fixtures import grid

CLASSIC = ["midpoint", "loop", "butterfly", "modified-butterfly"]


@pytest.fixture
def data_dir(tmp_path):
    """Two pairs: a coarse icosphere / fine sphere, and the same stretched to an ellipsoid (OBJ and PLY)."""
    folder = tmp_path / "data"
    folder.mkdir()
    for name, stretch, suffix in (("sphere", [1, 1, 1], ".obj"), ("ellipsoid", [1.5, 1, 0.6], ".ply")):
        coarse, fine = trimesh.creation.icosphere(1), trimesh.creation.icosphere(4)
        save_mesh(folder / f"{name}_coarse{suffix}", coarse.vertices * stretch, coarse.faces)
        save_mesh(folder / f"{name}_gt.obj", fine.vertices * stretch, fine.faces)
    (folder / "notes.txt").write_text("not a mesh")
    return folder


def test_find_pairs(data_dir, tmp_path):
    pairs = find_pairs(data_dir)
    assert [(n, c.name, g.name) for n, c, g in pairs] == [
        ("ellipsoid", "ellipsoid_coarse.ply", "ellipsoid_gt.obj"), ("sphere", "sphere_coarse.obj", "sphere_gt.obj")]
    (data_dir / "sphere_gt.obj").unlink()
    with pytest.raises(MeshError, match=r"sphere_coarse\.obj: no ground truth"):
        find_pairs(data_dir)
    (tmp_path / "empty").mkdir()
    with pytest.raises(MeshError, match="no NAME_coarse"):
        find_pairs(tmp_path / "empty")
    with pytest.raises(MeshError, match="no such folder"):
        find_pairs(tmp_path / "missing")


def test_resolve_methods_labels_checkpoints_by_file_stem(official):
    methods = resolve_methods(["loop", str(official / "ckpt" / "bunny_netparams.dat")])
    assert [m.label for m in methods] == ["loop", "bunny_netparams"]
    assert methods[0].scheme == "loop" and methods[1].model is not None


def test_resolve_methods_errors():
    with pytest.raises(CheckpointError, match="no_such_model"):
        resolve_methods(["no_such_model"])
    with pytest.raises(ValueError, match="share a label"):
        resolve_methods(["loop", "loop"])


def _row(mesh, method, level, p2f, seconds=1.0, ne_feat=None):
    ne_feat = p2f if ne_feat is None else ne_feat
    return {"mesh": mesh, "method": method, "level": level, "HD": 10 * p2f, "CD": 2 * p2f, "P2P": p2f,
            "P2F": p2f, "P2P_PSNR": -p2f, "P2F_PSNR": -p2f, "NE_feat": ne_feat, "NE_smooth": p2f / 2,
            "RIM_mean": None, "RIM_max": None, "seconds": seconds}  # a closed mesh: no rim figures


CLOSED_COLUMNS = [c for c in COLUMNS if c[0] not in RIM]


def test_summary_means_and_bold_best():
    rows = [_row("a", "x", 1, 1.0), _row("b", "x", 1, 3.0), _row("a", "y", 1, 1.0), _row("b", "y", 1, 1.0, 3.0)]
    summary = summarize(rows)
    assert [(s["method"], s["meshes"], s["P2F"], s["seconds"]) for s in summary] == [("x", 2, 2.0, 1.0), ("y", 2, 1.0, 2.0)]
    table = markdown_table(summary, 1).splitlines()
    # closed meshes only: no rim columns
    assert table[0].split("|")[1:-1] == [" Method ", *(f" {c[1]} " for c in CLOSED_COLUMNS), " refine (s) "]
    x, y = table[2], table[3]
    # y has the lower distances and (here, by construction) the higher PSNRs: all bold; x none
    assert "**" not in x and y.count("**") == 2 * len(CLOSED_COLUMNS)
    assert f"{2.0 * 1e6:.3f}" in x  # P2F printed x1e6
    assert FIGURES == (*METRICS, *SHARPNESS, *RIM) and [c[0] for c in COLUMNS] == list(FIGURES)
    assert [c[0] for c in COLUMNS[-2:]] == list(RIM)


def test_rim_columns_appear_when_some_mesh_is_open(tmp_path):
    # mesh b is open: its rim figures are the means; x's a has none (closed); y has none at all
    rows = [_row("a", "x", 1, 1.0), _row("b", "x", 1, 3.0), _row("a", "y", 1, 1.0), _row("b", "y", 1, 1.0)]
    rows[1] |= {"RIM_mean": 0.002, "RIM_max": 0.01}
    summary = summarize(rows)
    assert [(s["RIM_mean"], s["RIM_max"]) for s in summary] == [(0.002, 0.01), (None, None)]
    table = markdown_table(summary, 1).splitlines()
    assert table[0].split("|")[1:-1] == [" Method ", *(f" {c[1]} " for c in COLUMNS), " refine (s) "]
    x, y = table[2].split("|")[-4:-2], table[3].split("|")[-4:-2]
    assert [c.strip() for c in x] == ["**0.200**", "**1.000**"] and [c.strip() for c in y] == ["-", "-"]  # x1e-2
    benchmark.write_report(rows, tmp_path)
    per_mesh, scaled = _read_csv(tmp_path / "per_mesh.csv"), _read_csv(tmp_path / "table_L1.csv")
    assert [r["RIM_mean"] for r in per_mesh] == ["", "0.002", "", ""]
    assert [r["RIM mean (x1e-2) ↓"] for r in scaled] == ["0.2", ""]
    # closed meshes only: the per-mesh file keeps its empty rim cells, the table file has no rim columns
    benchmark.write_report([_row("a", "x", 1, 1.0)], tmp_path / "closed")
    assert list(_read_csv(tmp_path / "closed" / "per_mesh.csv")[0]) == ["mesh", "method", "level", *FIGURES, "seconds"]
    assert list(_read_csv(tmp_path / "closed" / "table_L1.csv")[0]) == ["method", "meshes", *(c[1] for c in CLOSED_COLUMNS),
                                                                         "refine (s)"]


def test_benchmark_of_an_open_patch(data_dir, tmp_path):
    """An open patch beside the closed spheres: midpoint keeps the rim where it was, Loop cuts its corners."""
    V, F = grid(6)
    save_mesh(data_dir / "patch_coarse.obj", V, F)
    save_mesh(data_dir / "patch_gt.obj", *subdivide(V, F, 3, "midpoint")[-1])  # the coarse rim, finer
    result = run_benchmark(data_dir, ["midpoint", "loop"], [1], tmp_path / "out", n_samples=2000, progress=False)
    rim = {(r["mesh"], r["method"]): (r["RIM_mean"], r["RIM_max"]) for r in result.rows}
    assert rim[("sphere", "loop")] == rim[("ellipsoid", "midpoint")] == (None, None)
    assert rim[("patch", "midpoint")][1] < 1e-12 and 0 < rim[("patch", "loop")][0] < rim[("patch", "loop")][1] < 0.1
    assert {s["method"]: s["RIM_mean"] for s in result.summary} == {m: rim[("patch", m)][0] for m in ("midpoint", "loop")}
    assert "RIM mean (x1e-2) ↓" in result.tables[1] and "RIM max (x1e-2) ↓" in result.tables[1]


def test_missing_sharpness_is_left_out_of_means_and_printed_as_a_dash(tmp_path):
    # mesh a has no feature edges (NE_feat None): x's mean is b's alone; y has none at all
    rows = [_row("a", "x", 1, 1.0), _row("b", "x", 1, 3.0, ne_feat=7.0), _row("a", "y", 1, 1.0), _row("b", "y", 1, 1.0)]
    rows[0]["NE_feat"] = rows[2]["NE_feat"] = rows[3]["NE_feat"] = None
    summary = summarize(rows)
    assert [s["NE_feat"] for s in summary] == [7.0, None] and summary[0]["NE_smooth"] == 1.0
    x, y = markdown_table(summary, 1).splitlines()[2:4]
    feat = 1 + [c[0] for c in COLUMNS].index("NE_feat") + 1
    assert x.split("|")[feat].strip() == "**7.000**" and y.split("|")[feat].strip() == "-"
    benchmark.write_report(rows, tmp_path)
    per_mesh, scaled = _read_csv(tmp_path / "per_mesh.csv"), _read_csv(tmp_path / "table_L1.csv")
    assert [r["NE_feat"] for r in per_mesh] == ["", "7.0", "", ""]
    assert [r["NE feat (°) ↓"] for r in scaled] == ["7.0", ""]
    assert "nan" not in (tmp_path / "per_mesh.csv").read_text().lower()


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_eval_end_to_end(data_dir, tmp_path, capsys, monkeypatch):
    calls = []
    original = benchmark.refine_timed
    monkeypatch.setattr(benchmark, "refine_timed", lambda *a, **k: calls.append(a[3]) or original(*a, **k))
    out = tmp_path / "out"
    assert main(["eval", str(data_dir), "--methods", *CLASSIC, "--levels", "1", "2", "-o", str(out), "--samples", "3000"]) == 0
    printed = capsys.readouterr().out
    # every mesh refined once per method, straight to the highest level
    assert calls == [2] * (2 * len(CLASSIC))
    for name in ("per_mesh.csv", "table_L1.md", "table_L1.csv", "p2f_psnr_L1.png", "table_L2.md", "table_L2.csv",
                 "p2f_psnr_L2.png", "p2f_psnr_vs_level.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    per_mesh = _read_csv(out / "per_mesh.csv")
    assert len(per_mesh) == 2 * len(CLASSIC) * 2
    assert list(per_mesh[0]) == ["mesh", "method", "level", *METRICS, *SHARPNESS, *RIM, "seconds"]
    # spheres and ellipsoids have no feature edges: NE_feat is empty and printed "-"; NE_smooth is there
    assert all(r["NE_feat"] == "" and float(r["NE_smooth"]) >= 0 for r in per_mesh)
    assert "NE feat (°) ↓" in printed and "NE smooth (°) ↓" in printed
    # and no boundary: empty rim cells, no rim columns
    assert all(r[k] == "" for r in per_mesh for k in RIM) and "RIM" not in printed
    table = (out / "table_L2.md").read_text()
    assert table in printed
    lines = [ln for ln in table.splitlines() if ln.startswith("| ")][1:]
    assert [ln.split("|")[1].strip() for ln in lines] == CLASSIC
    # the bold cell of each column is the best mean of the per-mesh rows
    level2 = [r for r in per_mesh if r["level"] == "2"]
    for c, (key, _, _, higher) in enumerate(CLOSED_COLUMNS, start=2):
        if key == "NE_feat":
            assert all(ln.split("|")[c].strip() == "-" for ln in lines)
            continue
        means = {m: np.mean([float(r[key]) for r in level2 if r["method"] == m]) for m in CLASSIC}
        best = (max if higher else min)(means, key=means.get)
        bold = [ln.split("|")[1].strip() for ln in lines if ln.split("|")[c].strip().startswith("**")]
        assert best in bold, key
    # on spheres and ellipsoids: Loop shrinks more than midpoint, butterfly beats both (paper, Sec. 5.2)
    p2f = {m: np.mean([float(r["P2F"]) for r in level2 if r["method"] == m]) for m in CLASSIC}
    assert p2f["butterfly"] < p2f["midpoint"] < p2f["loop"]
    scaled = _read_csv(out / "table_L2.csv")
    assert [r["method"] for r in scaled] == CLASSIC
    assert float(scaled[0]["P2F (x1e-6) ↓"]) == pytest.approx(1e6 * p2f["midpoint"])
    assert all(float(r["seconds"]) >= 0 for r in per_mesh)  # what the time measures: the test below


def test_refine_timed_times_each_level_from_the_coarse_mesh(monkeypatch):
    """A fake clock that only the levels' work advances, level l by 4**l seconds: the times are cumulative sums."""
    now = [0.0]
    real_iter_subdivide = benchmark.iter_subdivide

    def levels(*args):
        for l, level in enumerate(real_iter_subdivide(*args), 1):
            now[0] += 4.0**l
            yield level

    monkeypatch.setattr(benchmark, "clock", lambda: now[0])
    monkeypatch.setattr(benchmark, "iter_subdivide", levels)
    tet = trimesh.creation.icosphere(0)
    timed = refine_timed(tet.vertices, tet.faces, Method("loop", scheme="loop"), 3)
    assert [len(Fl) for _, Fl, _ in timed] == [80, 320, 1280]
    assert [seconds for _, _, seconds in timed] == [4.0, 4.0 + 16.0, 4.0 + 16.0 + 64.0]


def test_run_benchmark_with_a_checkpoint(data_dir, tmp_path, official):
    ckpt = official / "ckpt" / "thingi10k_netparams.dat"
    result = run_benchmark(data_dir, ["midpoint", ckpt], 1, tmp_path / "out", n_samples=2000, progress=False)
    assert [(r["mesh"], r["method"]) for r in result.rows] == [
        ("ellipsoid", "midpoint"), ("ellipsoid", "thingi10k_netparams"), ("sphere", "midpoint"), ("sphere", "thingi10k_netparams")]
    assert set(result.tables) == {1} and "thingi10k_netparams" in result.tables[1]
    assert not (tmp_path / "out" / "p2f_psnr_vs_level.png").exists()  # one level: no level plot
    assert all(np.isfinite(r["P2F_PSNR"]) for r in result.rows)


def test_eval_errors_name_the_problem(data_dir, tmp_path, capsys, monkeypatch):
    assert main(["eval", str(tmp_path), "--methods", "loop", "-o", str(tmp_path / "o")]) == 1
    assert "no NAME_coarse" in capsys.readouterr().err
    assert main(["eval", str(data_dir), "--methods", "loop", "nosuch.dat", "-o", str(tmp_path / "o")]) == 1
    assert "nosuch.dat: no such checkpoint file" in capsys.readouterr().err
    # a method that produces NaN is reported with the mesh, method and level
    monkeypatch.setitem(SCHEMES, "broken", lambda V, F: (np.full((len(V) + 3 * len(F) // 2, 3), np.nan), SCHEMES["midpoint"](V, F)[1]))
    with pytest.raises(ValueError, match=r"ellipsoid \(broken, level 1.*NaN"):
        run_benchmark(data_dir, ["broken"], 1, tmp_path / "o", n_samples=100, progress=False)
