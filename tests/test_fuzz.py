"""The file formats under fuzzing: every damaged file is read as a valid object or refused with a named error.

Hypothesis (derandomized: the same cases on every run) feeds ``load_mesh``
(OBJ, PLY, OFF, STL), ``load_pair``, ``read_checkpoint`` / ``load_checkpoint``
and the resume path (``read_resume`` and ``train(..., resume=True)``) with
valid files that are truncated, bit-flipped, or have one field, token or
array swapped for one of another type, dtype or shape. Every result must be
what the reader promises (a validated mesh, a checked pair, a network), and
every refusal the package's error naming the file (``MeshError``,
``CheckpointError``, or the ``ArgumentError`` of a resume that does not match):
never another exception. Each field of a PLY, OFF and binary STL header is
also truncated, extended and corrupted in turn: the file reads as the same
mesh where the change is harmless (a comment, an unused edge count, STL's
free header text) and is refused otherwise. About a minute in all.
"""

import io
import re
from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nmr_lite.arguments import ArgumentError
from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint
from nmr_lite.checkpoints.format import load_checkpoint, save_checkpoint
from nmr_lite.checkpoints.resume import read_resume
from nmr_lite.data.pairs import PAIR_FIELDS, TrainingPair, load_pair, save_pair
from nmr_lite.mesh.checks import MeshError, validate_mesh
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.nmr.model import NMR
from nmr_lite.training.train import train
from nmr_lite.training.config import TrainConfig
from tests.fixtures import ellipsoid_pair

FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large])

ICO = trimesh.creation.icosphere(1)  # 80 faces
V_ICO, F_ICO = np.asarray(ICO.vertices), np.asarray(ICO.faces)

TOKENS = ["x", "1.5", "-1", "-99", "0", "nan", "inf", "1e400", "1e200", "99999999999999999999", "", "3 4", "#",
          "\ufeff", "f", "v"]
"""What a token of a text file is swapped for: another type, a value out of range, a record's start."""

VALUES = [None, "x", 3, -1, 2.5, True, [], {}, [1, 2], (1,), torch.zeros(2), torch.zeros((2, 2), dtype=torch.int64),
          {"a": 1}, float("nan")]
"""What a field of a checkpoint or a resume file is swapped for."""


def _arrays():
    """What a field of a pair file is swapped for: other dtypes, shapes, ranges, Python objects."""
    V, F = V_ICO.astype(np.float32), F_ICO.astype(np.int64)
    return [np.array(["a", "b"]), np.zeros(3), np.zeros((4, 4)), np.float64(2.0), np.int64(7), F.astype(float),
            V.astype(np.int64), np.array([1, 2]), np.array([object(), 1], dtype=object), V.astype(np.complex64),
            np.zeros((0, 3)), np.full((5, 3), 1e300), -F, F + 1000, np.full_like(V, np.nan), np.bool_(True),
            np.int64(-2), np.int64(40)]


def _flip(data, bits):
    out = bytearray(data)
    for bit in bits:
        out[bit // 8 % len(out)] ^= 1 << (bit % 8)
    return bytes(out)


def damaged(data, swaps):
    """A strategy of damaged versions of ``data``: truncated, bit-flipped, or one of ``swaps`` (bytes)."""
    return st.one_of(
        st.integers(0, len(data) - 1).map(lambda n: data[:n]),
        st.lists(st.integers(0, 8 * len(data) - 1), min_size=1, max_size=6).map(lambda bits: _flip(data, bits)),
        st.sampled_from(swaps),
    )


def token_swaps(text):
    """``text`` with one whitespace-separated token swapped for each of :data:`TOKENS`, at spread positions."""
    tokens = re.split(r"(\s+)", text)
    words = [i for i, t in enumerate(tokens) if t.strip()]
    out = []
    for k, i in enumerate(words[:: max(1, len(words) // 40)]):
        swapped = list(tokens)
        swapped[i] = TOKENS[k % len(TOKENS)]
        out.append("".join(swapped).encode())
    return out


def _mesh_file(tmp_path_factory, suffix):
    path = tmp_path_factory.mktemp("fuzz") / f"m{suffix}"
    save_mesh(path, V_ICO, F_ICO)
    return path.read_bytes()


def read_damaged(read, path, data, error, never=()):
    """``read(path)`` with ``data`` in ``path``: its result, or None for a refusal of type ``error`` naming the file.

    ``never``: what a refusal must not say (another library's advice to load the file unsafely).
    """
    path.write_bytes(data)
    try:
        return read(path)
    except error as exc:
        assert str(path) in str(exc) and not any(text in str(exc) for text in never), exc
        return None


def _check_mesh(path, data, validate):
    """The promise of load_mesh: a mesh of the right shapes (validated if asked), or a MeshError naming the file."""
    read = read_damaged(lambda p: load_mesh(p, validate=validate), path, data, MeshError)
    if read is None:
        return
    V, F = read
    assert V.dtype == np.float64 and V.ndim == 2 and V.shape[1] == 3
    assert F.dtype == np.int64 and F.ndim == 2 and F.shape[1] == 3
    if validate:
        validate_mesh(V, F, str(path), allow_boundary=True)  # what it returned is a mesh


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply", ".stl", "ascii.ply"])
def test_damaged_mesh_files_are_read_or_named(tmp_path_factory, suffix):
    if suffix == "ascii.ply":
        path = tmp_path_factory.mktemp("fuzz") / "m.ply"
        trimesh.Trimesh(V_ICO, F_ICO, process=False).export(path, encoding="ascii")
        valid, suffix = path.read_bytes(), ".ply"
    else:
        valid = _mesh_file(tmp_path_factory, suffix)
    if suffix in (".obj", ".off") or valid.startswith(b"ply\nformat ascii"):
        swaps = token_swaps(valid.decode())
    else:  # binary: the text header's tokens, or another format's opening
        header, _, body = valid.partition(b"end_header\n")
        swaps = [s + b"end_header\n" + body for s in token_swaps(header.decode())] if body else []
        swaps += [b"solid" + valid[5:], b"\xef\xbb\xbf" + valid, valid + valid[:100]]
    folder = tmp_path_factory.mktemp("damaged")

    @settings(FUZZ, max_examples=40)
    @given(data=damaged(valid, swaps), validate=st.booleans())
    def check(data, validate):
        _check_mesh(folder / f"d{suffix}", data, validate)

    check()


@pytest.fixture(scope="module")
def pair_bytes(tmp_path_factory):
    path = tmp_path_factory.mktemp("pair") / "p.npz"
    save_pair(path, ellipsoid_pair("p", 1, levels=1))
    return path.read_bytes()


def _npz(fields):
    buffer = io.BytesIO()
    np.savez(buffer, **fields)
    return buffer.getvalue()


def test_damaged_pair_files_are_read_or_named(pair_bytes, tmp_path):
    with np.load(io.BytesIO(pair_bytes)) as z:
        fields = {key: z[key] for key in z.files}
    swaps = [_npz({**fields, key: value}) for key in PAIR_FIELDS for value in _arrays()]
    swaps += [_npz({k: v for k, v in fields.items() if k != key}) for key in PAIR_FIELDS]  # a field missing
    npy = io.BytesIO()
    np.save(npy, fields["V"])
    swaps += [npy.getvalue(), b"", b"PK\x03\x04"]  # one array, not an archive; nothing; a zip's opening only

    @settings(FUZZ, max_examples=120)
    @given(data=damaged(pair_bytes, swaps))
    def check(data):
        path = tmp_path / "d.npz"
        pair = read_damaged(load_pair, path, data, MeshError, never=["allow_pickle"])
        if pair is None:
            return
        assert isinstance(pair, TrainingPair) and isinstance(pair.levels, int)
        validate_mesh(pair.V, pair.F, str(path), allow_boundary=True)
        assert pair.gt.shape == (len(pair.gt_level(pair.levels)), 3) and np.isfinite(pair.gt).all()

    check()


def _torch_bytes(obj):
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "m.pt"
    save_checkpoint(path, NMR(channels=8), note="fuzz")
    return path.read_bytes()


def test_damaged_checkpoints_are_read_or_named(checkpoint_bytes, tmp_path):
    ckpt = torch.load(io.BytesIO(checkpoint_bytes), weights_only=True)
    swaps = [_torch_bytes({**ckpt, key: value}) for key in ckpt for value in VALUES]
    swaps += [_torch_bytes({**ckpt, "config": {**ckpt["config"], key: value}}) for key in ckpt["config"]
              for value in VALUES[:6]]
    first = next(iter(ckpt["state_dict"]))
    swaps += [_torch_bytes({**ckpt, "state_dict": {**ckpt["state_dict"], first: value}}) for value in VALUES]
    swaps += [_torch_bytes(value) for value in VALUES]  # no dict at all
    swaps += [_torch_bytes({f"edge_feature_embedding.layerIn.{k}": v for k, v in ckpt["state_dict"].items()})]

    @settings(FUZZ, max_examples=80)
    @given(data=damaged(checkpoint_bytes, swaps))
    def check(data):
        read_damaged(read_checkpoint, tmp_path / "d.pt", data, CheckpointError, never=["weights_only"])
        model = read_damaged(load_checkpoint, tmp_path / "d.pt", data, CheckpointError, never=["weights_only"])
        assert model is None or isinstance(model, torch.nn.Module) and not model.training

    check()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A finished one-epoch run on one small pair, to resume from."""
    folder = tmp_path_factory.mktemp("run")
    save_pair(folder / "data" / "p.npz", ellipsoid_pair("p", 0, levels=1))
    config = TrainConfig(epochs=1, levels=1, step=1, model_kwargs={"channels": 8})
    train(config, folder / "data", out_dir=folder / "run", progress=False)
    return folder, config, (folder / "run" / "resume.pt").read_bytes()


def _resume_swaps(state):
    swaps = [{**state, key: value} for key in state for value in VALUES]
    swaps += [{**state, "data": {**state["data"], "train": {**state["data"]["train"], key: value}}}
              for key in state["data"]["train"] for value in VALUES[:6]]
    swaps += [{**state, "scheduler": {**state["scheduler"], key: value}} for key in state["scheduler"]
              for value in VALUES[:6]]
    swaps += [{**state, "optimizer": {**state["optimizer"], key: value}} for key in state["optimizer"]
              for value in VALUES]
    swaps += [{**state, "history": [value]} for value in VALUES]
    return [_torch_bytes(s) for s in swaps]


def _resumed(folder, config, data, epochs):
    """Resume the run from ``data`` as its resume.pt: the run's result, or None for a refusal naming the file.

    A resume of other settings or data is an ArgumentError naming the file, a damaged one a CheckpointError.
    """
    return read_damaged(lambda path: train(replace(config, epochs=epochs), folder / "data", out_dir=path.parent,
                                           resume=True, progress=False),
                        folder / "run" / "resume.pt", data, (CheckpointError, ArgumentError))


def test_damaged_resume_files_are_read_or_named(run):
    folder, config, valid = run
    state = torch.load(io.BytesIO(valid), weights_only=True)
    swaps = _resume_swaps(state)

    @settings(FUZZ, max_examples=100)
    @given(data=damaged(valid, swaps))
    def check(data):
        checked = read_damaged(read_resume, folder / "d.pt", data, CheckpointError)
        assert checked is None or isinstance(checked, dict)

    check()

    @settings(FUZZ, max_examples=6)
    @given(data=damaged(valid, swaps))
    def resume(data):
        result = _resumed(folder, config, data, epochs=2)
        assert result is None or len(result.history) == 2

    resume()
    assert len(_resumed(folder, config, valid, epochs=2).history) == 2  # the valid file resumes


# ---------------------------------------------------------------- every header field


ICO2 = trimesh.creation.icosphere(2)  # 320 faces, 162 vertices
COUNTS = ["{n}", "{n_minus}", "{n_plus}", "0", "-1", "1000000000", "99999999999999999999", "x", "1.5", ""]
"""What a declared count is replaced by: itself (the control), one less or more, none, negative, huge, not an int."""


def _header_variants(text, field, value, replacements):
    """``text`` with the ``field``-th header line's ``value`` replaced by each of ``replacements`` (one text each)."""
    lines = text.split("\n")
    assert value in lines[field].split(), (lines[field], value)
    out = []
    for new in replacements:
        words = [new if word == value else word for word in lines[field].split()]
        out.append("\n".join(lines[:field] + [" ".join(w for w in words if w)] + lines[field + 1:]))
    return out


def _read_as_declared_or_named(path, data, same):
    """load_mesh of ``data``: the icosphere itself, or (``same=False`` allows nothing else) a MeshError naming the file."""
    read = read_damaged(load_mesh, path, data, MeshError)
    if read is not None:
        assert same, f"{path.name}: a changed header field was read as a mesh"
        V, F = read
        assert np.array_equal(F, ICO2.faces) and np.allclose(V, ICO2.vertices, atol=1e-6), path.name
    return read


def _count_variants(text, field, n):
    subs = [c.format(n=n, n_minus=n - 1, n_plus=n + 1) for c in COUNTS]
    return list(zip(subs, _header_variants(text, field, str(n), subs)))


@pytest.mark.parametrize("encoding", ["ascii", "binary"])
def test_every_ply_header_field_is_read_as_declared_or_refused(tmp_path, encoding):
    """Each PLY header field truncated, extended or corrupted: the same mesh when the change is harmless, else refused."""
    data = trimesh.exchange.ply.export_ply(ICO2, encoding=encoding)
    header, _, body = data.partition(b"end_header\n")
    text = header.decode() + "end_header"
    lines = text.split("\n")
    nV, nF = len(ICO2.vertices), len(ICO2.faces)
    vertex, face = lines.index(f"element vertex {nV}"), lines.index(f"element face {nF}")
    cases = []  # (what changed, file bytes, may it read as the same mesh)
    for field, n in ((vertex, nV), (face, nF)):
        for sub, variant in _count_variants(text, field, n):
            cases.append((f"{lines[field]} -> {sub!r}", variant, sub == str(n)))
    fmt = lines.index(next(line for line in lines if line.startswith("format ")))
    other = "binary_little_endian" if encoding == "ascii" else "ascii"
    for sub, same in ((other, False), ("binary_big_endian", False), ("x", False), ("", False)):
        cases += [(f"format -> {sub!r}", v, same) for v in _header_variants(text, fmt, lines[fmt].split()[1], [sub])]
    for sub, same in (("2.0", False), ("x", False), ("1.0", True)):
        cases += [(f"version -> {sub!r}", v, same) for v in _header_variants(text, fmt, "1.0", [sub])]
    x = lines.index(next(line for line in lines if line.endswith(" x")))
    typ = lines[x].split()[1]
    wider = {"float": "double", "double": "float"}[typ]
    for sub, same in ((wider, encoding == "ascii"), ("x", False), ("", False)):
        cases += [(f"x type -> {sub!r}", v, same) for v in _header_variants(text, x, typ, [sub])]
    cases += [(f"x name -> {sub!r}", v, False) for sub, v in zip(("q", "y", ""), _header_variants(text, x, "x", ["q", "y", ""]))]
    faces = lines.index(next(line for line in lines if line.startswith("property list")))
    _, _, count_type, index_type, name = lines[faces].split()
    for field_value, subs in ((count_type, [("ushort", encoding == "ascii"), ("float", False), ("x", False)]),
                              (index_type, [("uint", True), ("double", encoding == "ascii"), ("x", False)]),
                              (name, [("vertex_index", True), ("colors", False)])):
        cases += [(f"{field_value} -> {sub!r}", v, same)
                  for (sub, same), v in zip(subs, _header_variants(text, faces, field_value, [s for s, _ in subs]))]
    for k in range(1, len(lines) - 1):  # each header line deleted, then doubled
        cases.append((f"line {lines[k]!r} deleted", "\n".join(lines[:k] + lines[k + 1:]), lines[k].startswith("comment")))
        cases.append((f"line {lines[k]!r} doubled", "\n".join(lines[:k + 1] + lines[k:]), lines[k].startswith("comment")))
    cases.append(("magic -> 'plx'", text.replace("ply", "plx", 1), False))
    wrong = [what for what, variant, same in cases
             if not _case_holds(tmp_path / "m.ply", variant.encode() + b"\n" + body, same)]
    assert not wrong, wrong


def _case_holds(path, data, same):
    try:
        _read_as_declared_or_named(path, data, same)
    except AssertionError:
        return False
    return True


def test_every_off_header_field_is_read_as_declared_or_refused(tmp_path):
    text = trimesh.exchange.off.export_off(ICO2)
    lines = text.split("\n")
    nV, nF = len(ICO2.vertices), len(ICO2.faces)
    counts = next(k for k, line in enumerate(lines) if line.split()[:2] == [str(nV), str(nF)])
    cases = []
    for position, n in ((0, nV), (1, nF)):
        subs = [c.format(n=n, n_minus=n - 1, n_plus=n + 1) for c in COUNTS]
        for sub in subs:
            words = lines[counts].split()
            words[position] = sub
            changed = "\n".join(lines[:counts] + [" ".join(w for w in words if w)] + lines[counts + 1:])
            cases.append((f"count {position} -> {sub!r}", changed, sub == str(n)))
    edges = lines[counts].split()[2]
    for sub in ("0", "480", "99999999999999999999"):  # the edge count: read, never used
        cases += [(f"edges -> {sub!r}", v, True) for v in _header_variants(text, counts, edges, [sub])]
    cases += [(f"edges -> {sub!r}", v, False) for sub, v in zip(("x", "-1"), _header_variants(text, counts, edges, ["x", "-1"]))]
    for sub, same in (("COFF", False), ("NOFF", False), ("OF", False), ("off", False), ("4OFF", False)):
        cases.append((f"keyword -> {sub!r}", text.replace("OFF", sub, 1), same))
    cases.append(("counts line deleted", "\n".join(lines[:counts] + lines[counts + 1:]), False))
    cases.append(("counts line doubled", "\n".join(lines[:counts + 1] + lines[counts:]), False))
    cases.append(("last face deleted", text.rstrip("\n").rsplit("\n", 1)[0], False))
    cases.append(("a face added", text.rstrip("\n") + "\n3 0 1 2\n", False))
    wrong = [what for what, variant, same in cases if not _case_holds(tmp_path / "m.off", variant.encode(), same)]
    assert not wrong, wrong


def test_every_binary_stl_header_field_is_read_as_declared_or_refused(tmp_path):
    data = trimesh.exchange.stl.export_stl(ICO2)
    n = len(ICO2.faces)
    cases = [(f"count -> {m}", data[:80] + m.to_bytes(4, "little") + data[84:], m == n)
             for m in (n, n - 1, n + 1, 0, 2 ** 32 - 1, 10 ** 9)]
    for label, head in (("solid header", b"solid " + b"x" * 74), ("zero header", bytes(80)), ("ff header", b"\xff" * 80)):
        cases.append((label, head + data[80:], True))  # the 80 header bytes are free text, "solid" included
    cases += [("truncated by one triangle", data[:-50], False), ("extended by one triangle", data + data[-50:], False),
              ("truncated inside the count", data[:82], False), ("header only", data[:80], False)]
    wrong = []
    for what, variant, same in cases:
        path = tmp_path / "m.stl"
        read = None
        try:
            read = read_damaged(load_mesh, path, variant, MeshError)
        except AssertionError:
            wrong.append(what)
            continue
        if read is not None and not same:
            wrong.append(what)
        elif read is not None:  # STL stores every corner: the mesh comes back welded, in the file's face order
            V, F = read
            if not np.allclose(V[F], ICO2.vertices[ICO2.faces], atol=1e-6):
                wrong.append(what)
    assert not wrong, wrong
