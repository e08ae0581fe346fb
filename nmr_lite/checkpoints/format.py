"""nmr_lite's checkpoint format (:data:`CHECKPOINT_FIELDS`): save a network, load one (or the authors'), warm-start."""

import os

import torch

from nmr_lite.arguments import ArgumentError, check_device
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint, save_torch
from nmr_lite.checkpoints.shipped import checkpoint_path
from nmr_lite.nmr.model import NMR
from nmr_lite.rules.layer import Ruled, with_rules

ARCHITECTURES = {"NMR": NMR, "NeuralSubdivision": NeuralSubdivision}
"""The networks a checkpoint of nmr_lite's format can hold, by class name."""

CHECKPOINT_FIELDS = {"architecture": (str, "a string"), "config": (dict, "a dict"), "state_dict": (dict, "a dict")}
"""The fields of nmr_lite's format and their types; ``metadata``, a dict, may be left out."""

RULE_SETTINGS = ("domain", "flattest")
"""The rules' settings (:mod:`nmr_lite.rules.layer`), saved in the field ``rules``; read from the config too."""

_OFFICIAL_PREFIXES = ("edge_feature_embedding.", "graph_attention_aggregation.", "vertex_reposition.")


def first_line(exc):
    """The first line of ``exc``'s message, or its type's name if it has none (str).

    Examples
    --------
    >>> first_line(RuntimeError("size mismatch for w" + chr(10) + "copying a param ...")), first_line(KeyError())
    ('size mismatch for w', 'KeyError')
    """
    return (str(exc).splitlines() or [type(exc).__name__])[0]


def check_fields(source, state, kinds, what):
    """Refuse a loaded ``state`` that is no dict, lacks a field of ``kinds`` or holds one of another type.

    ``kinds``: field name -> ``(type or tuple of types, description)``, a bool no integer; ``source``
    (the file) and ``what`` (what it should be) are for the message. Raises :class:`CheckpointError`.

    Examples
    --------
    >>> check_fields("r.pt", {"epochs_done": "3"}, {"epochs_done": (int, "an integer")}, "a resume.pt")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.files.CheckpointError: r.pt: field 'epochs_done' must be an integer, holds str
    """
    if not isinstance(state, dict):
        raise CheckpointError(f"{source}: not {what} (it holds a {type(state).__name__}, not a dict of fields)")
    missing = [key for key in kinds if key not in state]
    if missing:
        raise CheckpointError(f"{source}: not {what} (missing {missing})")
    for key, (types, description) in kinds.items():
        value, types = state[key], types if isinstance(types, tuple) else (types,)
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            raise CheckpointError(f"{source}: field {key!r} must be {description}, holds {type(value).__name__}")


def check_state_dict(source, state_dict, field):
    """Refuse (:class:`CheckpointError`) weights not a dict of names (str) to tensors; ``source``, ``field`` name them.

    Examples
    --------
    >>> check_state_dict("m.pt", {"w": [1.0]}, "state_dict")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.files.CheckpointError: m.pt: state_dict must map parameter names to tensors; 'w' holds list
    """
    for key, value in state_dict.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise CheckpointError(f"{source}: {field} must map parameter names to tensors; {key!r} holds "
                                  f"{type(value).__name__}")


def save_checkpoint(path, model, overwrite=True, **metadata):
    """Save ``model`` (NMR, NeuralSubdivision or :class:`~nmr_lite.rules.layer.Ruled`) in nmr_lite's format.

    A ``Ruled`` one as its network, its rules' settings in the field ``rules``; ``**metadata`` (JSON-like)
    in ``metadata``; ``overwrite`` and the refusals as :func:`nmr_lite.checkpoints.files.save_torch`.

    Examples
    --------
    >>> import tempfile; from pathlib import Path; path = Path(tempfile.mkdtemp()) / "m.pt"
    >>> save_checkpoint(path, NMR(), note="untrained"); load_checkpoint(path).metadata
    {'note': 'untrained'}
    """
    network, rules = (model.network, model.settings) if isinstance(model, Ruled) else (model, {})
    save_torch(path, {"format": "nmr_lite", "architecture": type(network).__name__, "config": network.config,
                      "state_dict": network.state_dict(), "metadata": metadata, **({"rules": rules} if rules else {})},
               overwrite)


def training_epochs(metadata):
    """The epochs a checkpoint's ``metadata`` (dict) records: of its weights, the best one, run, and configured.

    Returns
    -------
    dict
        ``epoch``, ``best_epoch``, ``epochs_run``, ``epochs_configured``: int, or None where not recorded.

    Examples
    --------
    >>> training_epochs({"epochs_done": 62, "train_config": {"epochs": 500}})  # the epoch of its weights only
    {'epoch': 62, 'best_epoch': None, 'epochs_run': None, 'epochs_configured': 500}
    """
    return {"epoch": metadata.get("epoch", metadata.get("epochs_done")), "best_epoch": metadata.get("best_epoch"),
            "epochs_run": metadata.get("epochs_run"),
            "epochs_configured": metadata.get("epochs_configured", metadata.get("train_config", {}).get("epochs"))}


def _from_official_state_dict(state_dict):
    """Rename the authors' keys (``layerIn``, ``hidden.0``, ``layerOut``) to this package's."""
    renamed = {}
    for key, value in state_dict.items():
        module, rest = key.split(".", 1)
        rest = rest.replace("layerIn.", "layer_in.").replace("layerOut.", "layer_out.")
        renamed[f"{module}.mlp.{rest}"] = value
    return renamed


def model_from_checkpoint_dict(ckpt, source):
    """The network (in eval mode, with a ``metadata`` dict) that a loaded ``ckpt`` describes.

    Parameters
    ----------
    ckpt : object
        What :func:`nmr_lite.checkpoints.files.read_checkpoint` returned: nmr_lite's format, or an
        authors' state_dict, which gives ``NMR(attention_input="centre_l2")`` with ``tie_tolerance = 0``.
    source : str
        Where it came from, for the messages.

    Raises
    ------
    CheckpointError
        For another program's file, an unknown architecture, a field of the wrong type, or weights that do not fit.

    Examples
    --------
    >>> ckpt = {"format": "nmr_lite", "architecture": "NMR", "config": NMR().config, "state_dict": NMR().state_dict()}
    >>> model = model_from_checkpoint_dict(ckpt, "in memory"); type(model).__name__, model.training, model.metadata
    ('NMR', False, {})
    """
    if isinstance(ckpt, dict) and ckpt.get("format") == "nmr_lite":
        check_fields(source, ckpt, {"architecture": CHECKPOINT_FIELDS["architecture"]}, "an nmr_lite checkpoint")
        if ckpt["architecture"] not in ARCHITECTURES:
            raise CheckpointError(f"{source}: unknown architecture {ckpt['architecture']!r}; "
                                  f"nmr_lite knows {sorted(ARCHITECTURES)}")
        check_fields(source, ckpt, CHECKPOINT_FIELDS, "an nmr_lite checkpoint")
        check_state_dict(source, ckpt["state_dict"], "state_dict")
        if not all(isinstance(key, str) for key in ckpt["config"]):
            raise CheckpointError(f"{source}: field 'config' must map setting names (strings) to values")
        metadata = ckpt.get("metadata", {})
        if not isinstance(metadata, dict):
            raise CheckpointError(f"{source}: field 'metadata' must be a dict, holds {type(metadata).__name__}")
        try:
            model = ARCHITECTURES[ckpt["architecture"]](**network_config(ckpt["config"]))
            model.load_state_dict(ckpt["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:
            raise CheckpointError(f"{source}: the weights do not fit the {ckpt['architecture']} network "
                                  f"the checkpoint describes ({first_line(exc)})") from exc
        model.metadata = metadata
    elif isinstance(ckpt, dict) and ckpt and all(isinstance(k, str) and k.startswith(_OFFICIAL_PREFIXES) for k in ckpt):
        # the authors' released checkpoints were trained with the released code's attention input
        model = NMR(features="p+l1+l2", aggregation="attention", attention_input="centre_l2")
        check_state_dict(source, ckpt, "the authors' state_dict")
        try:
            model.load_state_dict(_from_official_state_dict(ckpt))
        except RuntimeError as exc:
            raise CheckpointError(f"{source}: looks like the authors' format, but its weights do not fit "
                                  f"their network ({first_line(exc)})") from exc
        model.tie_tolerance = 0.0  # their code breaks longest-edge ties by float rounding
        model.metadata = {"source": "authors' release"}
    else:
        raise CheckpointError(f"{source}: not an NMR checkpoint (neither nmr_lite's format nor the authors' state_dict)")
    return model.eval()


def network_config(config):
    """A checkpoint's ``config`` (dict) without the rules' settings (:data:`RULE_SETTINGS`).

    Examples
    --------
    >>> network_config({"features": "p+l1+l2", "domain": {"bound": [1.0]}})
    {'features': 'p+l1+l2'}
    """
    return {k: v for k, v in config.items() if k not in RULE_SETTINGS}


def rule_settings(ckpt):
    """What a loaded ``ckpt`` records for its rules (dict): its field ``rules`` over the settings in its config.

    An authors' state_dict records none. Raises :class:`CheckpointError` if the field ``rules`` is not a dict.

    Examples
    --------
    >>> rule_settings({"format": "nmr_lite", "config": {"hidden": 64, "flattest": 1e-3}})
    {'flattest': 0.001}
    """
    if not (isinstance(ckpt, dict) and ckpt.get("format") == "nmr_lite"):
        return {}
    rules = ckpt.get("rules", {})
    if not isinstance(rules, dict):
        raise CheckpointError(f"field 'rules' must be a dict, holds {type(rules).__name__}")
    config = ckpt.get("config", {})
    return {**{k: config[k] for k in RULE_SETTINGS if k in config}, **rules}  # older files keep them in the config


def load_checkpoint(path_or_name, device="cpu", rules="all"):
    """Load a trained network, from a file or by a shipped model's name, with its rules.

    Parameters
    ----------
    path_or_name : str or Path
        A file (nmr_lite's format or an authors' ``.dat``) or a key of
        :data:`nmr_lite.checkpoints.shipped.PRETRAINED`.
    device : str
    rules : "all", "none", str or list of str
        The rules on top (:func:`nmr_lite.rules.layer.select_rules`); ``"none"``: the network as published.

    Returns
    -------
    torch.nn.Module
        In eval mode (:class:`~nmr_lite.rules.layer.Ruled` where rules apply), with a ``metadata``
        dict and a ``name``: ``str(path_or_name)``.

    Raises
    ------
    CheckpointError
        For a missing, unreadable, foreign or mismatched file, or fields missing or of the wrong type.
    nmr_lite.arguments.ArgumentError
        For a ``path_or_name`` neither str nor path, or ``device="cuda"`` where torch sees no GPU.

    Examples
    --------
    >>> model = load_checkpoint("nmr-fish"); model.name, type(model).__name__, type(model.network).__name__
    ('nmr-fish', 'Ruled', 'NMR')
    >>> type(load_checkpoint("nmr-fish", rules="none")).__name__
    'NMR'
    """
    if not isinstance(path_or_name, (str, os.PathLike)):
        raise ArgumentError(f"path_or_name must be a checkpoint file or a shipped model's name, "
                            f"got {type(path_or_name).__name__}")
    check_device("device", device)
    path = checkpoint_path(path_or_name)
    ckpt = read_checkpoint(path)
    model = model_from_checkpoint_dict(ckpt, str(path_or_name))
    model.name = str(path_or_name)
    try:
        settings = rule_settings(ckpt)
    except CheckpointError as exc:
        raise CheckpointError(f"{path_or_name}: {exc}") from None
    return with_rules(model, rules, settings).to(device)


def warm_start(model, path_or_name):
    """Copy the weights of the checkpoint ``path_or_name`` into ``model`` (changed in place and returned).

    ``model`` (NMR or NeuralSubdivision) must be the checkpoint's network, but a boundary NMR may
    start from a closed one. Raises ``CheckpointError`` for another network (type or settings), and
    refuses as :func:`load_checkpoint`.

    Examples
    --------
    >>> V = torch.tensor([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]); F = torch.tensor([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> model = warm_start(NMR(boundary=True), "nmr-fish")
    >>> bool(torch.equal(model(V, F, levels=1)[0], load_checkpoint("nmr-fish")(V, F, levels=1)[0]))
    True
    >>> warm_start(NMR(), "nmr-open")  # a boundary network does not start a closed one
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.files.CheckpointError: nmr-open: holds NMR with boundary=True, not the boundary=False being trained
    """
    source = load_checkpoint(path_or_name, rules="none")
    if type(source) is not type(model):
        raise CheckpointError(f"{path_or_name}: holds {type(source).__name__}, not the {type(model).__name__} being "
                              "trained")
    # every setting, boundary spelled out (a closed NMR's config leaves it out); a closed network may start a boundary one
    theirs, ours = ({**net.config, "boundary": getattr(net, "boundary", False)} for net in (source, model))
    if not theirs["boundary"]:
        theirs["boundary"] = ours["boundary"]
    if theirs != ours:
        raise CheckpointError(f"{path_or_name}: holds {type(source).__name__} with "
                         f"{', '.join(f'{k}={v!r}' for k, v in theirs.items() if v != ours[k])}, not the "
                         f"{', '.join(f'{k}={v!r}' for k, v in ours.items() if v != theirs[k])} being trained")
    state, target = source.state_dict(), model.state_dict()
    for key, value in state.items():
        # E's first layer without the boundary flag's column: append it as 0, so a closed mesh (flag 0)
        # gives what the closed network gives (docs/reference.md, "Meshes with boundary")
        if value.shape != target[key].shape:
            state[key] = torch.cat([value, value.new_zeros(value.shape[0], target[key].shape[1] - value.shape[1])], 1)
    model.load_state_dict(state)
    return model
