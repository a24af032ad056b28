"""depthseg: body-part segmentation and pose of people in depth images, numpy arrays in and out.

The pipeline of the depthseg command lines (``fcn predict``, ``pose estimate``,
``raycast-gen``) as Python calls, with no files in between:

>>> import numpy as np, depthseg
>>> seg = depthseg.Segmenter()                       # the shipped model
>>> depth = np.zeros((480, 640), np.uint16)          # millimetres; 0 = no reading
>>> out = seg.segment(depth, camera="kinect-v1")        # or intrinsics=(fx, fy, cx, cy)
>>> out.labels.shape, out.person.dtype
((480, 640), dtype('bool'))
>>> depthseg.pose(depth, out.labels, camera="kinect-v1")  # one dict per person found
[]

Labels are the 13 classes of ``CLASSES`` (0: no person). Every call releases the GIL while
it works; bad input raises ``ValueError`` with the library's message.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Optional, Tuple

import numpy as np

from . import _native
from ._native import CAMERAS, CLASSES, Generator, SamplesFile, __version__, camera, pose

__all__ = [
    "CAMERAS",
    "CLASSES",
    "Generator",
    "SampleStream",
    "SamplesFile",
    "Segmentation",
    "Segmenter",
    "camera",
    "pose",
    "__version__",
]

Intrinsics = Tuple[float, float, float, float]


@dataclass(frozen=True)
class Segmentation:
    """The labels of one depth frame.

    labels: uint8 [H, W], class ids of ``CLASSES`` (0: no person, also where there is no
        reading).
    prob: uint8 [13, H, W], each class' probability × 255 (as in predictions files), when
        asked for with ``prob=True``; else None.
    """

    labels: np.ndarray
    prob: Optional[np.ndarray] = None

    @property
    def person(self) -> np.ndarray:
        """bool [H, W]: the pixels of any body part."""
        return self.labels > 0


class Segmenter:
    """A model that labels depth frames, as ``fcn predict --input`` labels frame files.

    model: a checkpoint directory (``fcn train`` or ``fcn adapt`` output); None: the shipped
        model (assets/models/room-skip).
    mirror: average the network over the frame and its mirror image (twice the time, better
        labels); people_only: keep only labelled blobs that are people; body_check: drop
        people that are no plausible body in 3D. The defaults are the command line's.
    """

    def __init__(
        self,
        model: Optional[str] = None,
        *,
        mirror: bool = True,
        people_only: bool = True,
        body_check: bool = False,
    ) -> None:
        self._native = _native.Segmenter(
            None if model is None else str(model),
            mirror=mirror,
            people_only=people_only,
            body_check=body_check,
        )

    @classmethod
    def untrained(cls, arch: str, seed: int = 0) -> "Segmenter":
        """An untrained "thesis" or "skip" network (weights from ``seed``), for checks."""
        s = cls.__new__(cls)
        s._native = _native.Segmenter.untrained(arch, seed)
        return s

    def segment(
        self,
        depth: np.ndarray,
        intrinsics: Optional[Intrinsics] = None,
        camera: Optional[str] = None,
        *,
        units_per_metre: float = 1000.0,
        prob: bool = False,
    ) -> Segmentation:
        """Labels of ``depth``: a 2-D uint16 array (``units_per_metre`` per metre, 1000 for
        millimetres) or float32 array (metres); 0, NaN and negative values are no reading.
        Give the camera as ``intrinsics=(fx, fy, cx, cy)`` in pixels or ``camera=`` a preset
        of ``CAMERAS``; frames of another camera than the model's are resampled to its pixel
        size and the labels mapped back."""
        labels, p = self._native.segment(depth, intrinsics, camera, units_per_metre, prob)
        return Segmentation(labels, p)

    def network_input(
        self,
        depth: np.ndarray,
        intrinsics: Optional[Intrinsics] = None,
        camera: Optional[str] = None,
        *,
        units_per_metre: float = 1000.0,
    ) -> np.ndarray:
        """What the network sees of ``depth``: float32 [1, 1, h, w], normalised, at the model's
        pixel size; the input of ``logits`` and of the exported ONNX graph."""
        return self._native.network_input(depth, intrinsics, camera, units_per_metre)

    def logits(self, x: np.ndarray) -> np.ndarray:
        """The network alone, one pass: float32 [N, 1, H, W] -> float32 [N, 13, H, W]."""
        return self._native.logits(np.ascontiguousarray(x, dtype=np.float32))

    def export_onnx(self, path: str) -> None:
        """Writes the network as an ONNX model (opset 17), as ``fcn export --onnx``."""
        self._native.export_onnx(str(path))

    @property
    def config(self) -> dict:
        """The checkpoint's config.json: arch, classes, camera, scale, normalisation, ..."""
        return self._native.config

    def time_library(
        self,
        depth: np.ndarray,
        runs: int,
        intrinsics: Optional[Intrinsics] = None,
        camera: Optional[str] = None,
        *,
        units_per_metre: float = 1000.0,
    ) -> list:
        """Seconds of each of ``runs`` segmentations of ``depth`` timed inside Rust."""
        return self._native.time_library(depth, runs, intrinsics, camera, units_per_metre)


class SampleStream:
    """Samples ``start .. start + n`` of a generated set, drawn on the fly (``n=None``: no
    end): index it or iterate it. Sample i is sample i of ``raycast-gen --set SET --seed
    SEED``, bit for bit, whoever draws it, so workers can split the indices between them."""

    def __init__(self, set: str = "room", seed: int = 0, n: Optional[int] = None, start: int = 0):
        self.generator = Generator(set, seed)
        self.n, self.start = n, start

    def __len__(self) -> int:
        if self.n is None:
            raise TypeError("an endless stream (n=None) has no length")
        return self.n

    def __getitem__(self, i: int) -> dict:
        if i < 0 or (self.n is not None and i >= self.n):
            raise IndexError(f"sample {i} of a stream of {self.n}")
        return self.generator.sample(self.start + i)

    def __iter__(self) -> Iterator[dict]:
        i = 0
        while self.n is None or i < self.n:
            yield self[i]
            i += 1
