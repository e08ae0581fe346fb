"""Recording what a network's rules need (:mod:`nmr_lite.rules.record`): the filter domain, the flattest half-flap.

:func:`filter_domain` reads the inputs a network gets on its training meshes,
so on those meshes the rules it enables change nothing, bit for bit;
:func:`record_domain` saves a checkpoint with the rules' settings beside its
weights and metadata, and refuses what it cannot record.
"""

import pytest
import torch
import trimesh

from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint
from nmr_lite.checkpoints.format import load_checkpoint, save_checkpoint
from nmr_lite.data.pairs import TrainingPair, load_pair, save_pair
from nmr_lite.nmr.model import NMR
from nmr_lite.rules.domain import FILTER_RULES, PLANAR_TOLERANCE, FilterDomain
from nmr_lite.rules.flat_half_flaps import flattest_half_flap
from nmr_lite.rules.layer import RULES, Ruled
from nmr_lite.rules.record import filter_domain, record_domain
from tests.fixtures import bumpy_icosphere


@pytest.fixture
def pair_file(tmp_path):
    """One training pair of a bumpy icosphere (80 faces), its ground truth its midpoint subdivision."""
    V, F = bumpy_icosphere()
    mesh = trimesh.Trimesh(V, F, process=False)
    path = tmp_path / "bumpy.npz"
    save_pair(path, TrainingPair("bumpy", V, F, mesh.subdivide().vertices, levels=1))
    return path


def test_on_its_own_meshes_a_network_stays_inside_its_filter_domain():
    torch.manual_seed(0)
    network = NMR().double()
    V, F = bumpy_icosphere()
    domain = filter_domain(network, [(V, F)], levels=2)
    assert isinstance(domain, FilterDomain) and len(domain.bound) == 33
    assert domain.flattest > PLANAR_TOLERANCE  # no floor raised it: every input is inside
    one = filter_domain(network, [(V, F)], levels=1)  # a level more sees more
    assert all(b >= a for a, b in zip(one.bound, domain.bound))
    assert domain.thinnest <= one.thinnest and domain.flattest <= one.flattest
    ruled = Ruled(network, {"domain": domain}, FILTER_RULES)
    with torch.no_grad():
        a, b = network(torch.as_tensor(V), F, 2), ruled(torch.as_tensor(V), F, 2)
    assert all(torch.equal(x, y) for x, y in zip(a, b))


def test_filter_domain_needs_an_nmr_network_with_vertex_features():
    V, F = bumpy_icosphere()
    for network in (NeuralSubdivision(hidden=16, latent=8), NMR(features="meshcnn")):
        with pytest.raises(ValueError, match="NMR network with vertex features"):
            filter_domain(network, [(V, F)], levels=1)


def test_record_domain_saves_the_domain_beside_the_weights_and_metadata(tmp_path, pair_file):
    torch.manual_seed(0)
    save_checkpoint(tmp_path / "m.pt", NMR(), data={"train": {"path": str(pair_file)}}, seed=3)
    recorded = record_domain(tmp_path / "m.pt", tmp_path / "ruled.pt", levels=1)  # the pairs its metadata names
    pair = load_pair(pair_file)
    assert recorded.rules == RULES and recorded.domain == filter_domain(recorded.network, [(pair.V, pair.F)], 1)
    ckpt = read_checkpoint(tmp_path / "ruled.pt")
    assert set(ckpt["rules"]) == {"domain"} and "domain" not in ckpt["config"]
    loaded = load_checkpoint(tmp_path / "ruled.pt")
    assert loaded.rules == RULES and loaded.domain == recorded.domain and loaded.metadata["seed"] == 3
    plain = load_checkpoint(tmp_path / "m.pt")  # the checkpoint it read records no rules, and is left as it was
    assert isinstance(plain, NMR)
    assert all(torch.equal(v, w) for v, w in zip(plain.state_dict().values(), loaded.network.state_dict().values()))
    again = record_domain(tmp_path / "ruled.pt", tmp_path / "ruled.pt", sources=pair_file, levels=1)  # in place
    assert again.domain == recorded.domain


def test_record_domain_gives_neural_subdivision_its_flattest_half_flap(tmp_path, pair_file):
    torch.manual_seed(0)
    network = NeuralSubdivision(hidden=16, latent=8)
    save_checkpoint(tmp_path / "ns.pt", network)
    recorded = record_domain(tmp_path / "ns.pt", tmp_path / "ns.pt", sources=pair_file, levels=1)
    pair = load_pair(pair_file)
    assert recorded.rules == ("flat-rings",) and recorded.domain is None
    assert recorded.settings == {"flattest": flattest_half_flap(network, [(pair.V, pair.F)], 1)}
    assert load_checkpoint(tmp_path / "ns.pt").settings == recorded.settings


def test_record_domain_takes_the_thresholds_from_another_checkpoint(tmp_path, pair_file):
    torch.manual_seed(0)
    save_checkpoint(tmp_path / "m.pt", NMR())
    own = record_domain(tmp_path / "m.pt", tmp_path / "own.pt", sources=pair_file, levels=1).domain
    like = load_checkpoint("nmr-open").domain
    taken = record_domain(tmp_path / "m.pt", tmp_path / "taken.pt", sources=pair_file, levels=1,
                          thresholds_from="nmr-open").domain
    assert taken == own._replace(thinnest=like.thinnest, flattest=like.flattest)
    with pytest.raises(CheckpointError, match="has no domain to take the thresholds from"):
        record_domain(tmp_path / "m.pt", tmp_path / "x.pt", sources=pair_file, levels=1, thresholds_from=tmp_path / "m.pt")


def test_record_domain_refuses_what_it_cannot_record(tmp_path, pair_file):
    save_checkpoint(tmp_path / "meshcnn.pt", NMR(features="meshcnn"))
    with pytest.raises(CheckpointError, match="meshcnn.pt: a filter domain needs vertex features"):
        record_domain(tmp_path / "meshcnn.pt", tmp_path / "out.pt", sources=pair_file)
    save_checkpoint(tmp_path / "m.pt", NMR())
    with pytest.raises(CheckpointError, match="m.pt: its metadata names no training data"):
        record_domain(tmp_path / "m.pt", tmp_path / "out.pt")
    assert not (tmp_path / "out.pt").exists()
