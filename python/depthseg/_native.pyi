# Type stubs of depthseg._native (crates/python); the documented API is depthseg's.
from typing import Any, List, Optional, Tuple

import numpy as np

__version__: str
CLASSES: List[str]
CAMERAS: List[str]

Intrinsics = Tuple[float, float, float, float]

class Segmenter:
    def __init__(
        self,
        model: Optional[str] = None,
        *,
        mirror: bool = True,
        people_only: bool = True,
        body_check: bool = False,
    ) -> None: ...
    @staticmethod
    def untrained(arch: str, seed: int = 0) -> "Segmenter": ...
    def segment(
        self,
        depth: np.ndarray,
        intrinsics: Optional[Intrinsics] = None,
        camera: Optional[str] = None,
        units_per_metre: float = 1000.0,
        prob: bool = False,
    ) -> Tuple[np.ndarray, Optional[np.ndarray]]: ...
    def network_input(
        self,
        depth: np.ndarray,
        intrinsics: Optional[Intrinsics] = None,
        camera: Optional[str] = None,
        units_per_metre: float = 1000.0,
    ) -> np.ndarray: ...
    def logits(self, x: np.ndarray) -> np.ndarray: ...
    def export_onnx(self, path: str) -> None: ...
    @property
    def config(self) -> dict: ...
    def time_library(
        self,
        depth: np.ndarray,
        runs: int,
        intrinsics: Optional[Intrinsics] = None,
        camera: Optional[str] = None,
        units_per_metre: float = 1000.0,
    ) -> List[float]: ...

def pose(
    depth: np.ndarray,
    labels: np.ndarray,
    intrinsics: Optional[Intrinsics] = None,
    camera: Optional[str] = None,
    units_per_metre: float = 1000.0,
    max_depth: Optional[float] = None,
    joints: str = "mesh",
) -> List[dict]: ...
def camera(name: str) -> dict: ...

class SamplesFile:
    def __init__(self, path: str) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> dict: ...
    @property
    def meta(self) -> dict: ...

class Generator:
    def __init__(self, set: str = "room", seed: int = 0) -> None: ...
    def sample(self, i: int) -> dict: ...
    @property
    def meta(self) -> dict: ...
