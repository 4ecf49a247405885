"""im2path: from an image of a handwritten digit to a path a robot can write.

The project's Rust crates as a Python module, numpy arrays in and out:

- ``Config``, ``AlDmp``, ``TimeDmp``, ``sensitivity_matrix``: arc-length and time DMPs
  (fit, integrate, flat parameter vectors, the sensitivity matrix Φ with path = Φ @ p);
- ``dtw``: exact dynamic time warping, the metric of the paper's tables;
- ``generate``: the paper's datasets (and ours), the same arrays and bytes as
  ``cargo xtask gen-data``;
- ``Model``: a trained network; ``Model.load().predict(image)`` reads every digit of a photo
  (a ``Reading``: one ``Prediction`` per digit, in reading order, with its label and strokes);
- ``im2path.robot``: time-parameterized trajectories from an AL-DMP.

Every error is an ``im2path.Error`` with the message the command line prints.
See docs/python.md in the repository.
"""

from ._native import (
    AlDmp,
    Alignment,
    Config,
    Error,
    Model,
    Prediction,
    Reading,
    TimeDmp,
    __version__,
    dataset_kinds,
    dtw,
    generate,
    sensitivity_matrix,
)
from . import robot

__all__ = [
    "AlDmp",
    "Alignment",
    "Config",
    "Error",
    "Model",
    "Prediction",
    "Reading",
    "TimeDmp",
    "__version__",
    "dataset_kinds",
    "dtw",
    "generate",
    "robot",
    "sensitivity_matrix",
]
