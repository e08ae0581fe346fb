"""Training's settings (paper Sec. 4.4 and 5.1.3): one list of them, :class:`TrainConfig`, and the network it builds.

:func:`nmr_lite.training.train.train` runs a :class:`TrainConfig` and stores it (as a
dict) in every checkpoint's metadata, ``train_config``; ``nmr-lite train`` has
one flag per field.

The paper's recipe is the default: Adam, learning rate 0.002 halved every 100
epochs, 500 epochs, the Charbonnier loss against every level's ground truth
summed over levels (deep supervision, eq. 11).

For short runs (notebooks, CI with ``NMR_LITE_QUICK=1``) use :func:`quick_config`.
"""

import inspect
from dataclasses import dataclass, field

import torch

from nmr_lite.arguments import (ArgumentError, check_bool, check_device, check_int, check_real, check_reals, check_str,
                                real_list)
from nmr_lite.checkpoints.format import warm_start
from nmr_lite.nmr.loss import LOSSES
from nmr_lite.nmr.model import NMR
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision

MODELS = ("nmr", "ns")
"""Trainable networks: NMR and the neural subdivision baseline."""

NETWORKS = {"nmr": NMR, "ns": NeuralSubdivision}
"""The class each of :data:`MODELS` names."""

NETWORK_OPTIONS = {
    "features": (str, "vertex features, e.g. p, p+l1, p+l1+l2 (the network's default if omitted)"),
    "aggregation": (str, "attention, average, max or concat (the network's default if omitted)"),
    "attention_input": (str, "v_j (the paper's eq. 7) or centre_l2 (the released code's)"),
    "channels": (int, "NMR's hidden width (64 if omitted: the paper's filter of 25,827 parameters)"),
}
"""The keys of :attr:`TrainConfig.model_kwargs` the command line sets, with their type and help."""

NETWORK_FLAGS = {
    "boundary": "accept meshes with boundary: NMR(boundary=True), which reads a boundary flag per half-flap",
}
"""The on/off keys of :attr:`TrainConfig.model_kwargs` the command line sets (``--boundary``), with their help."""


PRECISIONS = ("float32", "bfloat16")
"""What the network computes in while training (:attr:`TrainConfig.precision`)."""


@dataclass
class TrainConfig:
    """Everything that defines a training run; the defaults are the paper's recipe.

    ``nmr-lite train`` has one flag per field.

    Attributes
    ----------
    model : {"nmr", "ns"}
        :class:`nmr_lite.nmr.model.NMR` or ``nmr_lite.baselines.neural_subdivision.NeuralSubdivision``.
    model_kwargs : dict
        Passed to the network's constructor (``features``, ``aggregation``,
        ``boundary``, ...).
    epochs : int
        Total epochs (500).
    patience : int
        Stop early once the validation loss (the training loss without a
        validation set) has not improved for this many epochs; ``best.pt``
        keeps the best epoch. 0 (the default) runs every epoch.
    lr, step, gamma : float, int, float
        Adam's learning rate (0.002), multiplied by ``gamma`` (0.5) every ``step`` (100) epochs.
    levels : int
        Refinement levels L trained with deep supervision (3); independent of
        how many levels the trained network is later run for.
    adaptive : int
        Adaptive copies of every training and validation pair
        (:func:`nmr_lite.data.batches.load_samples`): the pair refined by
        red-green refinement under random or curvature marks, its ground
        truth that of the uniform levels. 0 (the default) trains on uniform
        refinement only; more needs ``NMR(boundary=True)``, whose masked rings
        hold the new vertices next to green faces.
    loss : {"charbonnier", "l2", "log_l2", "charbonnier_l2"}
        Eq. 11's per-vertex loss (:data:`nmr_lite.nmr.loss.LOSSES`); the last two are the project's, not the paper's.
    level_weights : tuple of float
        The weight of each level's loss in the sum of eq. 11, ``levels``
        numbers of at least 0, not all 0; ``()`` (the default) weighs every
        level 1, as the paper does. The weighted sum is what is minimised and
        what ``patience`` and ``best.pt`` follow; the history keeps each
        level's loss unweighted beside it.
    batch_meshes : int
        Meshes per step, joined into one disjoint union.
    seed : int
        Seeds initialisation and the order of meshes. CPU runs with the same
        seed repeat bit for bit given the same torch thread count (another
        count rounds matrix products differently); CUDA runs, given
        ``CUBLAS_WORKSPACE_CONFIG=:4096:8`` in the environment the process
        starts with (cuBLAS reads it; torch warns without it).
    device : {"cpu", "cuda"}
    init : str
        Start from a trained network's weights (a checkpoint file or a shipped
        name, :func:`warm_start`) instead of a random initialisation; ``""``
        (the default) starts from random weights.
    precision : {"float32", "bfloat16"}
        ``"float32"`` (the default) computes everything in float32.
        ``"bfloat16"`` runs the network's forward pass under
        ``torch.autocast`` in bfloat16 (mixed precision): every dense matrix
        product (the MLPs, the frame rotations of the descriptor, eq. 10)
        takes bfloat16 inputs, and the passes between the MLPs' layers (the
        activations, eqs. 6, 8, 9) run on bfloat16 tensors, half the memory
        traffic; the sparse products of :mod:`nmr_lite.nmr.operators`, the frames,
        the loss, the weights and Adam stay float32. Validation runs the same
        way; the saved networks are float32 and refine in float32.

    Examples
    --------
    >>> TrainConfig().epochs, TrainConfig(model="ns").lr
    (500, 0.002)
    """

    model: str = field(default="nmr", metadata={"help": "nmr, or ns (neural subdivision)", "choices": MODELS})
    model_kwargs: dict = field(default_factory=dict, metadata={"options": NETWORK_OPTIONS, "flags": NETWORK_FLAGS})
    epochs: int = field(default=500, metadata={"help": "total epochs"})
    patience: int = field(default=0, metadata={"help": "stop when validation has not improved for this many epochs "
                                                        "(0: never stop early)"})
    lr: float = field(default=0.002, metadata={"help": "Adam's learning rate"})
    step: int = field(default=100, metadata={"help": "epochs between learning-rate decays"})
    gamma: float = field(default=0.5, metadata={"help": "learning-rate decay factor"})
    levels: int = field(default=3, metadata={"help": "refinement levels trained (deep supervision)"})
    adaptive: int = field(default=0, metadata={"help": "adaptive copies of every pair: red-green refinement under "
                                                        "random or curvature marks (needs --boundary)"})
    loss: str = field(default="charbonnier", metadata={"help": "eq. 11's per-vertex loss", "choices": tuple(LOSSES)})
    level_weights: tuple = field(default=(), metadata={
        "help": "comma-separated weights of the levels' losses in eq. 11, one per level ('': all 1)",
        "type": real_list})
    batch_meshes: int = field(default=1, metadata={"help": "meshes joined into one step"})
    seed: int = field(default=0, metadata={"help": "initialisation and mesh order"})
    device: str = field(default="cpu", metadata={"help": "where to train", "choices": ("cpu", "cuda")})
    init: str = field(default="", metadata={"help": "start from this checkpoint's weights (a file or shipped name; "
                                                    "'' for random)"})
    precision: str = field(default="float32", metadata={
        "help": "float32, or bfloat16: the network's forward pass under torch.autocast (mixed precision)",
        "choices": PRECISIONS})

    def check(self):
        """Refuse a field of the wrong type or out of range, naming it; :func:`nmr_lite.training.train.train` calls it first.

        Every field is checked (:mod:`nmr_lite.arguments`), ``model_kwargs``
        against the network's constructor: its keywords, and each value of
        the type of its default (a string, an integer of at least 1, a bool).
        ``device="cuda"`` is refused where torch sees no GPU.

        Raises
        ------
        nmr_lite.arguments.ArgumentError
        """
        check_str("model", self.model, MODELS)
        check_str("loss", self.loss, tuple(LOSSES))
        check_str("precision", self.precision, PRECISIONS)
        check_str("device", self.device, ("cpu", "cuda"))
        check_device("device", self.device)
        for name in ("epochs", "step", "levels", "batch_meshes"):
            check_int(name, getattr(self, name), minimum=1)
        check_int("seed", self.seed, minimum=0)
        check_int("patience", self.patience, minimum=0)
        check_int("adaptive", self.adaptive, minimum=0)
        check_real("lr", self.lr, positive=True)
        check_real("gamma", self.gamma, positive=True)
        if self.level_weights != ():
            weights = check_reals("level_weights", self.level_weights, length=self.levels, minimum=0)
            if not any(weights):
                raise ArgumentError(f"level_weights are all 0: {self.level_weights!r}; nothing would be trained")
        check_str("init", self.init)
        if not isinstance(self.model_kwargs, dict):
            raise ArgumentError(f"model_kwargs must be a dict, got {type(self.model_kwargs).__name__}")
        network = NETWORKS[self.model]
        defaults = {p.name: p.default for p in inspect.signature(network).parameters.values()}
        for key, value in self.model_kwargs.items():
            if key not in defaults:
                raise ArgumentError(f"model_kwargs: {network.__name__} has no setting {key!r}; it has {sorted(defaults)}")
            if isinstance(defaults[key], (bool, str)):
                (check_bool if isinstance(defaults[key], bool) else check_str)(f"model_kwargs[{key!r}]", value)
            else:  # the sizes: channels, hidden, latent
                check_int(f"model_kwargs[{key!r}]", value, minimum=1)
        try:  # the settings together (an unknown aggregation, features that exclude each other): the network knows
            with torch.random.fork_rng(devices=[]):  # its initial weights draw from torch's generator: give it back
                network(**self.model_kwargs)
        except ValueError as exc:
            raise ArgumentError(f"model_kwargs: {exc}") from None
        if self.adaptive and not (self.model == "nmr" and self.model_kwargs.get("boundary")):
            raise ArgumentError(f"adaptive={self.adaptive} needs NMR(boundary=True) (model='nmr', model_kwargs="
                                "{'boundary': True}; nmr-lite train --boundary): the new vertices next to green "
                                "faces have masked ring slots")


def quick_config(**overrides):
    """A short run for notebooks and CI: 25 epochs at L = 2, one mesh a step, lr 0.004 halved every 10.

    On data_small's 12 fish pairs that is 300 steps, about 40 CPU-seconds
    on one thread, and enough to beat midpoint subdivision on the validation
    pairs clearly: from the second epoch on, and at the end by about a
    quarter in validation loss and 40% in mean vertex error. The paper's
    recipe (:class:`TrainConfig`) runs 500 epochs at L = 3. Notebooks use it
    when ``NMR_LITE_QUICK=1``, as CI sets.

    Examples
    --------
    >>> config = quick_config(seed=1)
    >>> config.epochs, config.levels, config.lr, config.seed
    (25, 2, 0.004, 1)
    """
    return TrainConfig(**{"epochs": 25, "lr": 0.004, "step": 10, "levels": 2, "batch_meshes": 1, **overrides})


def build_model(config):
    """The network ``config`` names, untrained or from ``config.init`` (seed torch first for a repeatable initialisation).

    :func:`nmr_lite.training.train.train` calls it.

    Examples
    --------
    >>> type(build_model(TrainConfig(model="ns"))).__name__, build_model(TrainConfig()).config["aggregation"]
    ('NeuralSubdivision', 'attention')
    """
    model = NETWORKS[config.model](**config.model_kwargs)
    return warm_start(model, config.init) if config.init else model
