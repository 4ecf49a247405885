"""Type stubs of the native module (python/src/); tests/test_stubs.py checks that every
name and parameter here matches the compiled module."""

from os import PathLike
from typing import Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]
Rollout = Tuple[F64, F64, F64]

__version__: str

class Error(Exception): ...

class Config:
    def __init__(
        self,
        *,
        n_basis: int = 25,
        alpha_z: float = 48.0,
        beta_z: Optional[float] = None,
        alpha_x: float = 2.0,
        tau: float = 3.0,
        dt: float = 0.01,
        integration_steps: int = 8192,
    ) -> None: ...
    n_basis: int
    alpha_z: float
    beta_z: float
    alpha_x: float
    tau: float
    dt: float
    integration_steps: int
    centers: F64
    widths: F64
    def time_grid(self) -> F64: ...

class AlDmp:
    @staticmethod
    def fit(points: ArrayLike, *, optimal: bool = False, config: Optional[Config] = None) -> AlDmp: ...
    @staticmethod
    def from_vec(v: ArrayLike, *, dim: int = 2, config: Optional[Config] = None) -> AlDmp: ...
    def integrate(self, s: ArrayLike) -> Rollout: ...
    def to_vec(self) -> F64: ...
    def similar(self, scale: float, offset: ArrayLike) -> AlDmp: ...
    start: F64
    start_velocity: F64
    goal: F64
    weights: F64
    length: float
    dim: int
    config: Config

class TimeDmp:
    @staticmethod
    def fit(trajectory: ArrayLike, *, optimal: bool = False, config: Optional[Config] = None) -> TimeDmp: ...
    @staticmethod
    def from_vec(v: ArrayLike, *, dim: int = 2, config: Optional[Config] = None) -> TimeDmp: ...
    def integrate(self, t: ArrayLike) -> Rollout: ...
    def to_vec(self) -> F64: ...
    start: F64
    goal: F64
    weights: F64
    dim: int
    config: Config

def sensitivity_matrix(grid: ArrayLike, *, dim: int = 2, kind: str = "aldmp", config: Optional[Config] = None) -> F64: ...

class Alignment:
    cost: float
    px: float
    mean_aligned_px: float
    steps: int
    path: Optional[npt.NDArray[np.int64]]

def dtw(a: ArrayLike, b: ArrayLike, *, band: Optional[int] = None, path: bool = False) -> Alignment: ...
def dataset_kinds() -> list[str]: ...
def generate(
    kind: str = "smnist",
    per_digit: int = 100,
    digits: Sequence[int] = (0, 6, 8, 9),
    seed: int = 1,
    *,
    image_size: Optional[int] = None,
    sizes: Sequence[int] = (),
    composite: str = "patch",
    backgrounds: Optional[Union[str, PathLike[str]]] = None,
) -> dict[str, np.ndarray]: ...

class Prediction:
    path: F64
    strokes: list[F64]
    frame: str
    aldmp: Optional[AlDmp]
    segments: list[AlDmp]
    time_dmp: Optional[TimeDmp]
    parameters: F64
    ink: str  # "dark-ink" or "light-strokes"
    snapped: bool
    bbox: Optional[Tuple[float, float, float, float]]
    crop: Optional[Tuple[float, float, float]]
    agreement: Optional[float]
    digit_logit: Optional[float]
    confidence: Optional[float]
    doubtful: bool
    label: Optional[int]
    label_probability: Optional[float]

class Reading:
    digits: list[Prediction]
    text: str
    truncated: bool
    def document(self, image: str, model: Optional[str] = None) -> str: ...
    def __len__(self, /) -> int: ...
    def __getitem__(self, key: int, /) -> Prediction: ...

class Model:
    @staticmethod
    def load(path: Optional[Union[str, PathLike[str]]] = None) -> Model: ...
    def predict(self, image: ArrayLike, *, invert: Optional[bool] = None, points: int = 400, snap: bool = True, read_once: bool = False, max_digits: int = 32, max_pixels: int = 307200) -> Reading: ...
    net: str
    head: str
    trained_on: str
    config: Config

def sample(aldmp: AlDmp, *, duration: Optional[float] = None, limits: Optional[Tuple[float, float]] = None, dt: float = 0.01) -> dict[str, F64]: ...
def shortest_duration(aldmp: AlDmp, *, max_speed: float, max_acceleration: float) -> float: ...
def write(
    segments: Sequence[AlDmp],
    *,
    limits: Tuple[float, float],
    duration: Optional[float] = None,
    dt: float = 0.01,
    scale: float = 0.002,
    approach_height: float = 0.02,
    touch: float = 1.0,
    travel: Optional[Tuple[float, float]] = None,
) -> dict[str, np.ndarray]: ...
