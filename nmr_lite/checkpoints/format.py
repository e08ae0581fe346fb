"""Trained networks on disk: nmr_lite's checkpoints, the authors' released ones, the shipped models.

* :func:`save_checkpoint` / :func:`load_checkpoint`: nmr_lite's format, a
  dict with the state_dict, the network's config and metadata (data hash,
  epochs, seed, versions).
* The authors' released ``.dat`` files (plain state_dicts with their own key
  names) load through the same :func:`load_checkpoint`; they switch on the
  released code's attention input and tie-breaking (``docs/reference.md``,
  "The authors' released code and where it departs from the paper"). Those
  files are not part of nmr_lite: :func:`authors_release` finds a copy of the
  authors' repository when one is on the machine.
* :data:`PRETRAINED`: the models shipped inside the package, by name.
* :func:`warm_start`: a network started from a checkpoint's weights (a
  boundary network from a closed one).

Every way a checkpoint can be unusable (missing, empty, truncated, not a
PyTorch file, another program's file, weights that do not fit the network)
raises one :class:`CheckpointError` that names the file and the problem.
"""

import io
import os
import pickle
import zipfile
from importlib import resources
from pathlib import Path

import torch

from nmr_lite.arguments import ArgumentError, check_device
from nmr_lite.mesh.files import atomic_write
from nmr_lite.nmr.model import NMR
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.rules.layer import Ruled, with_rules

PRETRAINED = {"nmr-fish": "nmr-fish.pt", "ns-fish": "ns-fish.pt", "nmr-part": "nmr-part.pt", "nmr-mix": "nmr-mix.pt",
              "nmr-open": "nmr-open.pt", "nmr-real": "nmr-real.pt"}
"""Models shipped inside the package, by name -> file in ``nmr_lite/weights``.

``nmr-fish``: NMR trained on data_small's single fish with the paper's recipe;
``ns-fish``: the neural subdivision baseline trained on the same pairs;
``nmr-part``: NMR trained the same way on one mechanical part
(``data_small/part_train``), the second single-shape style;
``nmr-mix``: NMR trained on a diverse set (4 fish pairs, part 0's pairs and
the 14 pairs of ``data_small/mix_train``), the adaptive model of Fig. 14
(``docs/results.md``, "Refinement styles"); ``nmr-open``: ``NMR(boundary=True)`` started
from ``nmr-mix``'s weights and trained on its pairs and the open pairs of
``data_small/open_train``, the one shipped model that refines meshes with
boundary (``docs/results.md``, "Meshes with boundary"); ``nmr-real``:
``nmr-open`` trained further on real meshes decimated with quadric
placement, closed and open (``docs/training.md``, "Real meshes"), the model
for coarse meshes made by a quadric decimator (qslim, MeshLab, Blender)
(``docs/results.md``, "Real meshes").
"""

DEFAULT_MODEL = "nmr-open"
"""What :func:`nmr_lite.refine` and ``nmr-lite refine`` use when no model is given."""

ARCHITECTURES = {"NMR": NMR, "NeuralSubdivision": NeuralSubdivision}
"""The networks a checkpoint of nmr_lite's format can hold, by class name."""

AUTHORS_RELEASE_ENV = "NMR_LITE_AUTHORS_RELEASE"
"""The one setting for the authors' released files: a folder laid out like their repository
(``ckpt/*.dat``, ``meshes/*.obj``, ``outputs/NAME_CKPT/``)."""

_AUTHORS_FALLBACK = Path(__file__).resolve().parents[3] / "shared" / "reference" / "official_nmr"

_OFFICIAL_PREFIXES = ("edge_feature_embedding.", "graph_attention_aggregation.", "vertex_reposition.")


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and what is wrong with it.

    :func:`load_checkpoint`, :func:`read_checkpoint` and resuming a training
    run raise it.

    Examples
    --------
    >>> try:
    ...     load_checkpoint("no-such.pt")
    ... except ValueError as error:  # a CheckpointError is a ValueError
    ...     print(type(error).__name__, str(error).split(":")[0])
    CheckpointError no-such.pt
    """


def authors_release():
    """The folder of the authors' released checkpoints and outputs, or None if there is none.

    Read from the environment variable :data:`AUTHORS_RELEASE_ENV`; when it is
    unset, ``../shared/reference/official_nmr`` beside the repository is used
    if it exists. Tests and notebooks that need these files skip, printing
    why, when this returns None (``docs/reference.md``, "The authors' files").

    Returns
    -------
    Path or None

    Raises
    ------
    CheckpointError
        If the variable is set but names no folder (a typo should not pass as "absent").

    Examples
    --------
    >>> folder = authors_release()
    >>> folder is None or (folder / "ckpt").is_dir()
    True
    """
    value = os.environ.get(AUTHORS_RELEASE_ENV)
    if value:
        folder = Path(value)
        if not folder.is_dir():
            raise CheckpointError(f"{AUTHORS_RELEASE_ENV}={value}: no such folder")
        return folder
    return _AUTHORS_FALLBACK if _AUTHORS_FALLBACK.is_dir() else None


def save_checkpoint(path, model, overwrite=True, **metadata):
    """Save ``model`` in nmr_lite's format: state_dict, config, its rules' settings and any metadata.

    Written atomically (:func:`save_torch`). :func:`nmr_lite.training.train.train`
    writes ``best.pt`` and ``last.pt`` with it.

    Parameters
    ----------
    path : str or Path
    model : NMR, NeuralSubdivision or nmr_lite.rules.layer.Ruled
        A :class:`~nmr_lite.rules.layer.Ruled` network is saved as its network,
        with the settings of its rules in the field ``rules`` beside the config.
    overwrite : bool
        As :func:`save_torch`.
    **metadata
        Anything JSON-like worth keeping (data hash, epochs, seed, versions, ...).

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "m.pt"
    >>> save_checkpoint(path, NMR(), note="untrained")
    >>> load_checkpoint(path).metadata
    {'note': 'untrained'}
    """
    network, rules = (model.network, model.settings) if isinstance(model, Ruled) else (model, {})
    save_torch(path, {"format": "nmr_lite", "architecture": type(network).__name__, "config": network.config,
                      "state_dict": network.state_dict(), "metadata": metadata, **({"rules": rules} if rules else {})},
               overwrite)


def training_epochs(metadata):
    """The epochs of a trained checkpoint: of its weights, the best one, run, and configured.

    Checkpoints of :func:`nmr_lite.training.train.train` and the shipped models record
    all four; a checkpoint that records only the epoch of its weights
    (``epochs_done``) gives None (unknown) for its best epoch and epochs run.

    Parameters
    ----------
    metadata : dict
        A loaded network's ``metadata`` (:func:`load_checkpoint`).

    Returns
    -------
    dict
        ``epoch``, ``best_epoch``, ``epochs_run``, ``epochs_configured`` (int or None).

    Examples
    --------
    >>> training_epochs({"epoch": 62, "best_epoch": 62, "epochs_run": 162, "epochs_configured": 500})
    {'epoch': 62, 'best_epoch': 62, 'epochs_run': 162, 'epochs_configured': 500}
    >>> training_epochs({"epochs_done": 62, "train_config": {"epochs": 500}})  # the epoch of its weights only
    {'epoch': 62, 'best_epoch': None, 'epochs_run': None, 'epochs_configured': 500}
    """
    return {"epoch": metadata.get("epoch", metadata.get("epochs_done")), "best_epoch": metadata.get("best_epoch"),
            "epochs_run": metadata.get("epochs_run"),
            "epochs_configured": metadata.get("epochs_configured", metadata.get("train_config", {}).get("epochs"))}


def save_torch(path, obj, overwrite=True):
    """``torch.save`` through :func:`nmr_lite.mesh.files.atomic_write`: an interrupted save leaves the old file whole.

    :func:`save_checkpoint` and training's ``resume.pt`` use it.

    Parameters
    ----------
    path : str or Path
    obj : object
        Anything ``torch.save`` takes; :func:`read_checkpoint` reads back
        tensors and plain containers only.
    overwrite : bool
        Replace a file already at ``path`` (default); with False the name is
        claimed by exclusive creation (:func:`nmr_lite.mesh.files.atomic_write`).

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "state.pt"
    >>> save_torch(path, {"step": 3, "w": torch.ones(2)})
    >>> read_checkpoint(path)
    {'step': 3, 'w': tensor([1., 1.])}
    """
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write(path, buffer.getvalue(), overwrite)


def first_line(exc):
    """The first line of an exception's message, or its type's name if it has none.

    The refusals of weights that do not fit a
    network quote torch's reason with it.

    Examples
    --------
    >>> first_line(RuntimeError("size mismatch for w" + chr(10) + "copying a param ...")), first_line(KeyError())
    ('size mismatch for w', 'KeyError')
    """
    return (str(exc).splitlines() or [type(exc).__name__])[0]


def _from_official_state_dict(state_dict):
    """Rename the authors' keys (``layerIn``, ``hidden.0``, ``layerOut``) to this package's."""
    renamed = {}
    for key, value in state_dict.items():
        module, rest = key.split(".", 1)
        rest = rest.replace("layerIn.", "layer_in.").replace("layerOut.", "layer_out.")
        renamed[f"{module}.mlp.{rest}"] = value
    return renamed


def model_from_checkpoint_dict(ckpt, source):
    """Build the network a loaded checkpoint describes (nmr_lite or the authors' format).

    :func:`load_checkpoint` calls it. An authors' state_dict gives their
    network: ``NMR`` with ``attention_input="centre_l2"`` and
    ``tie_tolerance = 0`` (``docs/reference.md``, "The authors' released code
    and where it departs from the paper" and "Tie-breaking").

    Parameters
    ----------
    ckpt : dict
        What ``torch.load`` returned.
    source : str
        Where it came from, for error messages.

    Returns
    -------
    nn.Module
        In eval mode, with a ``metadata`` dict.

    Raises
    ------
    CheckpointError
        For another program's file, an unknown architecture, or weights that do
        not fit the network the checkpoint describes.

    Examples
    --------
    >>> ckpt = {"format": "nmr_lite", "architecture": "NMR", "config": NMR().config, "state_dict": NMR().state_dict()}
    >>> model = model_from_checkpoint_dict(ckpt, "in memory")
    >>> type(model).__name__, model.training, model.metadata
    ('NMR', False, {})
    >>> model_from_checkpoint_dict({"weights": [1, 2]}, "other.pt")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: other.pt: not an NMR checkpoint (neither nmr_lite's format nor the authors' state_dict)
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


RULE_SETTINGS = ("domain", "flattest")
"""The settings of the rules (:mod:`nmr_lite.rules.layer`): saved in the field ``rules``; a file that holds
them in its config (the format before the rules were a layer) still loads."""


def network_config(config):
    """A checkpoint's network config without the settings of the rules (:data:`RULE_SETTINGS`).

    Examples
    --------
    >>> network_config({"features": "p+l1+l2", "domain": {"bound": [1.0]}})
    {'features': 'p+l1+l2'}
    """
    return {k: v for k, v in config.items() if k not in RULE_SETTINGS}


def rule_settings(ckpt):
    """What a checkpoint records for its rules: its field ``rules``, or the rule settings in its config.

    Parameters
    ----------
    ckpt : dict
        What ``torch.load`` returned; the authors' state_dicts record none.

    Returns
    -------
    dict

    Examples
    --------
    >>> rule_settings({"format": "nmr_lite", "config": {"hidden": 64, "flattest": 1e-3}})
    {'flattest': 0.001}
    >>> rule_settings({"format": "nmr_lite", "config": {}, "rules": {"flattest": 1e-3}})
    {'flattest': 0.001}
    """
    if not (isinstance(ckpt, dict) and ckpt.get("format") == "nmr_lite"):
        return {}
    rules = ckpt.get("rules", {})
    if not isinstance(rules, dict):
        raise CheckpointError(f"field 'rules' must be a dict, holds {type(rules).__name__}")
    config = ckpt.get("config", {})
    return {**{k: config[k] for k in RULE_SETTINGS if k in config}, **rules}


CHECKPOINT_FIELDS = {"architecture": (str, "a string"), "config": (dict, "a dict"), "state_dict": (dict, "a dict")}
"""The fields of nmr_lite's checkpoint format (``format`` is ``"nmr_lite"``) and their types; ``metadata``,
a dict, may be left out."""


def check_fields(source, state, kinds, what):
    """Refuse a loaded file whose fields are missing or of the wrong type, naming the file and the field.

    :func:`model_from_checkpoint_dict` and resuming
    a training run (:func:`nmr_lite.training.train.train`) check what they read with it.

    Parameters
    ----------
    source : str or Path
        The file, for the message.
    state : object
        What :func:`read_checkpoint` returned.
    kinds : dict
        Field name -> ``(type or tuple of types, description)``; a bool is not
        taken for an integer.
    what : str
        What the file should be, for the message ("a resume.pt of an nmr_lite run").

    Raises
    ------
    CheckpointError

    Examples
    --------
    >>> check_fields("r.pt", {"epochs_done": "3"}, {"epochs_done": (int, "an integer")}, "a resume.pt")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: r.pt: field 'epochs_done' must be an integer, holds str
    >>> check_fields("r.pt", [], {"epochs_done": (int, "an integer")}, "a resume.pt")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: r.pt: not a resume.pt (it holds a list, not a dict of fields)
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
    """Refuse weights that are not a dict of parameter names (strings) to tensors, naming the file.

    :func:`model_from_checkpoint_dict` and resuming
    a training run call it before ``load_state_dict``.

    Examples
    --------
    >>> check_state_dict("m.pt", {"w": [1.0]}, "state_dict")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: m.pt: state_dict must map parameter names to tensors; 'w' holds list
    """
    for key, value in state_dict.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise CheckpointError(f"{source}: {field} must map parameter names to tensors; {key!r} holds "
                                  f"{type(value).__name__}")


def checkpoint_path(path_or_name):
    """The file behind a checkpoint argument: a shipped model's name or a path.

    :func:`load_checkpoint` calls it.

    Parameters
    ----------
    path_or_name : str or Path
        A key of :data:`PRETRAINED` or a file.

    Returns
    -------
    Path

    Raises
    ------
    CheckpointError
        If it is neither a shipped name nor an existing file.

    Examples
    --------
    >>> checkpoint_path("nmr-fish").name
    'nmr-fish.pt'
    >>> checkpoint_path("no-such.pt")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: no-such.pt: no such checkpoint file (shipped models: nmr-fish, nmr-mix, nmr-open, nmr-part, nmr-real, ns-fish)
    """
    if str(path_or_name) in PRETRAINED:
        return Path(str(resources.files("nmr_lite") / "weights" / PRETRAINED[str(path_or_name)]))
    path = Path(path_or_name)
    if not path.is_file():
        raise CheckpointError(f"{path_or_name}: no such checkpoint file (shipped models: {', '.join(sorted(PRETRAINED))})")
    return path


def read_checkpoint(path):
    """``torch.load`` a checkpoint file safely (tensors and plain containers only), or a named error.

    Tensors are loaded onto the CPU. :func:`load_checkpoint` and resuming a
    training run call it.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    object
        What the file holds.

    Raises
    ------
    CheckpointError
        Naming the file for a missing, empty, truncated, corrupt or non-PyTorch
        file, and never advising to unpickle it unsafely.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "empty.pt"
    >>> _ = path.write_bytes(b"")
    >>> read_checkpoint(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: ...empty.pt: empty file (0 bytes), not a checkpoint
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: empty file (0 bytes), not a checkpoint")
    try:
        with open(path, "rb") as fh:
            return torch.load(fh, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, EOFError, zipfile.BadZipFile, RuntimeError, OSError, ValueError,
            TypeError, AttributeError, IndexError, KeyError) as exc:
        # torch's own message advises unpickling untrusted files unsafely: not repeated here
        raise CheckpointError(f"{path}: cannot be read as a checkpoint: truncated, corrupt, or not a PyTorch "
                              f"file of tensors and plain containers ({type(exc).__name__})") from None


def load_checkpoint(path_or_name, device="cpu", rules="all"):
    """Load a trained network from a file or by the name of a shipped model, with its rules.

    Reads nmr_lite's own checkpoints and the authors' released ``.dat``
    state_dicts (which switch on their attention input and their tie-breaking,
    ``docs/reference.md``).

    Parameters
    ----------
    path_or_name : str or Path
        A checkpoint file, or a key of :data:`PRETRAINED`.
    device : str
        Where to put the network.
    rules : "all", "none", str or list of str
        The rules on top (:func:`nmr_lite.rules.layer.select_rules`): every one
        the checkpoint records by default; ``"none"``, the network as published.

    Returns
    -------
    torch.nn.Module
        The network in eval mode (a :class:`~nmr_lite.rules.layer.Ruled` one
        where rules apply), with a ``metadata`` dict and a ``name``
        (the shipped name or the path it was loaded from).

    Raises
    ------
    CheckpointError
        For a missing, unreadable, truncated, empty, foreign or mismatched
        file, or one whose fields are missing or of the wrong type
        (:data:`CHECKPOINT_FIELDS`).
    nmr_lite.arguments.ArgumentError
        For a ``path_or_name`` that is no name, or ``device="cuda"`` where
        torch sees no GPU.

    Examples
    --------
    >>> model = load_checkpoint("nmr-fish")
    >>> model.name, type(model).__name__, type(model.network).__name__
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
    """Copy a trained network's weights into ``model``; a boundary NMR may start from a closed one.

    The networks must be the same but for ``boundary``. Starting
    ``NMR(boundary=True)`` from a closed model, ``E``'s first layer gets one
    more input column, the boundary flag, and its weights start at 0: on a
    closed mesh (flag 0 everywhere) the network then computes what the closed
    model computes, and training only has to learn the rim.
    :func:`nmr_lite.training.config.build_model` calls it for ``TrainConfig.init``
    (``nmr-lite train --init``).

    Parameters
    ----------
    model : NMR or NeuralSubdivision
        Changed in place.
    path_or_name : str or Path
        A checkpoint (:func:`load_checkpoint`).

    Returns
    -------
    The same ``model``.

    Raises
    ------
    ValueError
        When the checkpoint holds another network (type or settings).

    Examples
    --------
    >>> V = torch.tensor([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]); F = torch.tensor([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> model = warm_start(NMR(boundary=True), "nmr-fish")
    >>> bool(torch.equal(model(V, F, levels=1)[0], load_checkpoint("nmr-fish")(V, F, levels=1)[0]))
    True
    >>> warm_start(NMR(aggregation="max"), "nmr-fish")
    Traceback (most recent call last):
    ...
    ValueError: nmr-fish: holds NMR with aggregation='attention', not the aggregation='max' being trained
    >>> warm_start(NMR(), "nmr-open")  # a boundary network does not start a closed one
    Traceback (most recent call last):
    ...
    ValueError: nmr-open: holds NMR with boundary=True, not the boundary=False being trained
    """
    source = load_checkpoint(path_or_name, rules="none")
    if type(source) is not type(model):
        raise ValueError(f"{path_or_name}: holds {type(source).__name__}, not the {type(model).__name__} being trained")
    # every setting, boundary spelled out (a closed NMR's config leaves it out); a closed network may start a boundary one
    theirs, ours = ({**net.config, "boundary": getattr(net, "boundary", False)} for net in (source, model))
    if not theirs["boundary"]:
        theirs["boundary"] = ours["boundary"]
    if theirs != ours:
        raise ValueError(f"{path_or_name}: holds {type(source).__name__} with "
                         f"{', '.join(f'{k}={v!r}' for k, v in theirs.items() if v != ours[k])}, not the "
                         f"{', '.join(f'{k}={v!r}' for k, v in ours.items() if v != theirs[k])} being trained")
    state, target = source.state_dict(), model.state_dict()
    for key, value in state.items():
        if value.shape != target[key].shape:  # E's first layer without the boundary flag's column: append it as 0
            state[key] = torch.cat([value, value.new_zeros(value.shape[0], target[key].shape[1] - value.shape[1])], 1)
    model.load_state_dict(state)
    return model


RESUME_FIELDS = {
    "model": (dict, "a state_dict"), "optimizer": (dict, "Adam's state_dict"),
    "scheduler": (dict, "StepLR's state_dict"), "history": (list, "a list of epochs"),
    "best_epoch": (int, "an integer"), "best_loss": ((int, float), "a number"), "train_config": (dict, "a dict"),
    "data": (dict, "a dict of data fingerprints"), "epochs_done": (int, "an integer")}
"""What a training run's ``resume.pt`` holds (:func:`nmr_lite.training.train.train`), with the types :func:`read_resume` checks."""

_FINGERPRINT_FIELDS = {"sha256": (str, "a string"), "files": (int, "an integer"), "path": ((str, list), "a path")}


def read_resume(path):
    """Read a training run's ``resume.pt`` and check every field, or a :class:`CheckpointError` naming the file and the field.

    Beyond :data:`RESUME_FIELDS`' types: the network's state is a dict of
    tensors, ``data`` holds the ``train`` and ``val`` fingerprints of
    :func:`nmr_lite.training.train.data_fingerprint` (``val`` may be None), and
    ``epochs_done``, ``best_epoch`` and ``history`` describe one run (one
    history row, a dict, per epoch done). :func:`nmr_lite.training.train.train` calls it for ``resume=True``.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict

    Raises
    ------
    CheckpointError

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "resume.pt"
    >>> save_torch(path, {"train_config": [], "epochs_done": "3"})
    >>> read_resume(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: ...resume.pt: not a resume.pt of an nmr_lite run (missing ['model', ...])
    """
    state = read_checkpoint(path)
    check_fields(path, state, RESUME_FIELDS, "a resume.pt of an nmr_lite run")
    check_state_dict(path, state["model"], "field 'model'")
    if set(state["data"]) != {"train", "val"}:
        raise CheckpointError(f"{path}: field 'data' must hold the 'train' and 'val' fingerprints, "
                              f"holds {sorted(map(str, state['data']))}")
    for split, fingerprint in state["data"].items():
        if fingerprint is not None or split == "train":
            check_fields(path, fingerprint, _FINGERPRINT_FIELDS, f"a resume.pt of an nmr_lite run: field 'data' ({split!r})")
    done = state["epochs_done"]
    if not 0 <= state["best_epoch"] <= done or len(state["history"]) != done \
            or not all(isinstance(row, dict) for row in state["history"]):
        raise CheckpointError(f"{path}: fields 'epochs_done' ({done}), 'best_epoch' ({state['best_epoch']}) and "
                              f"'history' ({len(state['history'])} rows) do not describe one run")
    return state


def load_resume(path, state, model, optimizer, scheduler):
    """Load a checked ``resume.pt``'s network, Adam and StepLR states, or a :class:`CheckpointError` naming the file.

    StepLR's ``load_state_dict`` takes any dict, so every field of a fresh
    scheduler's state must be there with the same type first. Not used in the
    notebooks; :func:`nmr_lite.training.train.train` calls it after :func:`read_resume`.

    Parameters
    ----------
    path : str or Path
        The file, for the message.
    state : dict
        From :func:`read_resume`.
    model, optimizer, scheduler
        The network, its ``torch.optim.Adam`` and ``StepLR``, changed in place.

    Raises
    ------
    CheckpointError

    Examples
    --------
    >>> model = NMR()
    >>> optimizer = torch.optim.Adam(model.parameters())
    >>> scheduler = torch.optim.lr_scheduler.StepLR(optimizer, 10)
    >>> state = {"model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": {"step_size": "10"}}
    >>> load_resume("r.pt", state, model, optimizer, scheduler)
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.format.CheckpointError: r.pt: its state does not fit this run (scheduler field 'step_size' holds str)
    """
    fresh = scheduler.state_dict()
    wrong = [key for key, value in fresh.items() if type(state["scheduler"].get(key)) is not type(value)]
    try:
        if wrong:
            raise ValueError(f"scheduler field {wrong[0]!r} holds {type(state['scheduler'].get(wrong[0])).__name__}")
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
    except (RuntimeError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        raise CheckpointError(f"{path}: its state does not fit this run ({first_line(exc)})") from exc
