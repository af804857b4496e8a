"""sonarmatch: learned and classic patch matching for forward-looking sonar, on NumPy arrays.

    import numpy as np
    import sonarmatch as sm

    test = sm.read_pairs("d/test.pairs")            # a .pairs file from `sonarmatch pairs`
    net = sm.load("runs/2ch")                       # any run directory, or "sift"
    scores = net.score_batch(test.a, test.b)        # float32 (N,): a network's match probabilities
    print(sm.evaluate(scores, test.labels, test.kinds)["auc"])
    x = sm.load_describer("runs/desc").embed(test.patches)   # float32 (P, 96) unit descriptors

Patches are (N, 96, 96) arrays of uint8, or of float32 grey values 0 to 255. A network's
scores are match probabilities; a keypoint matcher's are its good-match counts; each scorer's
`threshold` says where a match begins. Bad values, files and run directories raise a
`SonarmatchError` (a `ValueError`) with the message the command line would print; arguments
of the wrong Python type raise `TypeError`.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any, Dict, Sequence

import numpy as np

from . import _native
from ._native import (
    PATCH_SIZE,
    Describer,
    PairSet,
    Scorer,
    SonarmatchError,
    __version__,
    read_pairs,
)

__all__ = [
    "PATCH_SIZE",
    "Describer",
    "PairSet",
    "Scorer",
    "SonarmatchError",
    "__version__",
    "evaluate",
    "load",
    "load_describer",
    "make_pairs",
    "read_pairs",
]


def load(spec: str) -> Scorer:
    """A scorer: a run directory (a trained network, a learned baseline, a tuned keypoint
    matcher), a built-in keypoint matcher's name such as "sift" or "orb:20", "ensemble:RUN,RUN",
    or any of these after "mirrored:" (each pair also scored mirrored left to right, the
    two averaged), or after "both-orders:" (each pair also scored swapped, (b, a)). A run
    trained with `--model best` or `--test-views mirrored` scores mirrored by itself, and
    "mirrored:" before it is refused; one trained with `--test-views mirrored-both-orders`
    scores both ways by itself, and either prefix before it is refused. "mc-dropout:RUN"
    scores a network trained with dropout by the mean of several passes with its dropout
    on (Monte Carlo dropout, seeded masks; `sonarmatch evaluate --help` says how many)."""
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"load takes a run directory or a matcher name, not {type(spec).__name__}")
    return _native.load(os.fspath(spec))


def load_describer(spec: str) -> Describer:
    """A descriptor model, for `Describer.embed` (one unit vector a patch): a siamese
    network's run directory (siamese-class, siamese-score, siamese-descriptor), a tuned keypoint
    run, or a keypoint mean descriptor's name such as "sift-mean" or "orb-mean:20"; any of
    these after "mirrored:" describes each patch with its mirror image (as a run trained with
    `--model best-descriptor`, `--test-views mirrored` or `mirrored-both-orders` does by itself)."""
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(
            f"load_describer takes a run directory or a descriptor name, not {type(spec).__name__}"
        )
    return _native.load_describer(os.fspath(spec))


def make_pairs(data_dir: str, split: str = "d", seed: int = 42) -> Dict[str, PairSet]:
    """Algorithm 1 of the paper on a labelled data set (Images/ + BoxAnnotations/): the pair
    sets of split "d" (train, val, test; unseen test classes) or "s" (test). What the command
    line would print as warnings (frames or classes left out) comes as `UserWarning`s."""
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise TypeError(f"seed must be an int, not {type(seed).__name__}")
    if not 0 <= seed < 2**64:
        raise SonarmatchError(f"seed must be 0 to 2**64 - 1, got {seed}")
    sets, notes = _native.make_pairs(os.fspath(data_dir), split, seed)
    for note in notes:
        warnings.warn(note, stacklevel=2)
    return dict(sets)


def evaluate(
    scores: Sequence[float],
    labels: Sequence[bool],
    kinds: Sequence[str],
    threshold: float = 0.5,
    name: str = "scores",
) -> Dict[str, Any]:
    """The figures `sonarmatch evaluate --json` reports: "auc", "auc_ci", "fpr95",
    "accuracy", "per_kind" and "mean_accuracy" (accuracies at `threshold`), "roc"."""
    scores = np.asarray(scores, dtype=np.float32).ravel().tolist()
    raw = np.asarray(labels).ravel()
    # bool() would call every non-empty string (even "False") a match.
    if raw.dtype.kind not in "biu" or not np.isin(raw, (0, 1)).all():
        raise SonarmatchError(
            f"labels must be booleans or 0/1, got {raw.dtype} values such as {raw[:3].tolist()}"
        )
    labels = [bool(v) for v in raw]
    return json.loads(_native._evaluate_json(scores, labels, list(kinds), threshold, name))
