"""Type stubs of the extension module (python/src/*.rs); the documented API is goat_data's."""

from os import PathLike
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_F32 = npt.NDArray[np.float32]
_Bool = npt.NDArray[np.bool_]
_U8 = npt.NDArray[np.uint8]

class GoatError(ValueError): ...

MAX_WORLD_SIZE: int

def read_disparity(
    path: _Path,
    scale: Optional[float] = None,
    invalid: str = "nan",
    family: Optional[str] = None,
    encoding: Optional[str] = None,
    fx: Optional[float] = None,
    baseline: Optional[float] = None,
) -> tuple[_F32, str]: ...
def write_disparity(path: _Path, disp: _F32) -> str: ...
def read_mask(path: _Path) -> _Bool: ...
def write_mask(path: _Path, mask: _Bool) -> None: ...
def occlusion(
    disp_left: _F32,
    disp_right: _F32,
    convention: str = "sttr",
    threshold: Optional[float] = None,
    rounding: Optional[str] = None,
) -> tuple[_Bool, _Bool]: ...
def labels(
    disp_left: _F32,
    disp_right: _F32,
    convention: str = "sttr",
    threshold: Optional[float] = None,
    rounding: Optional[str] = None,
) -> tuple[_U8, _U8]: ...
def epe(pred: _F32, gt: _F32) -> Optional[float]: ...
def bad(pred: _F32, gt: _F32, threshold: float = 3.0) -> Optional[float]: ...
def kitti_d1(pred: _F32, gt: _F32) -> Optional[float]: ...
def middlebury_evaldisp(
    pred: _F32,
    gt: _F32,
    max_disp: float,
    bad_threshold: float = 2.0,
    mask: Optional[_U8] = None,
    round: bool = False,
) -> dict[str, Optional[float]]: ...
def occlusion_scores(
    pred: _Bool, truth: _Bool, valid: Optional[_Bool] = None
) -> dict[str, Optional[float]]: ...
def decode_image(data: bytes) -> _U8: ...
def read_image(path: _Path) -> _U8: ...
def encode_png(image: _U8) -> bytes: ...
def sample_hash(algorithm: str, members: Sequence[tuple[str, bytes]]) -> Optional[str]: ...
def shard_layout() -> str: ...
def run_tool(name: str, args: Sequence[Union[str, bytes]]) -> int: ...
def tool_names() -> list[str]: ...
def scan(
    root: _Path,
    manifest: Optional[_Path] = None,
    split: Optional[str] = None,
    family: Optional[str] = None,
) -> tuple[str, list[str]]: ...
def epoch_share(
    n: int,
    seed: int,
    epoch: int,
    shuffle: bool,
    consumed: int,
    rank: int,
    world_size: int,
    drop_last: bool = False,
    extra: Sequence[int] = (),
) -> tuple[list[int], list[int]]: ...
def epoch_position(
    n: int,
    consumed: int,
    extra: Sequence[int],
    counts: Sequence[int],
    world_size: int,
    drop_last: bool = False,
) -> tuple[int, list[int]]: ...

class Augment:
    def __init__(self, pipeline: Optional[str] = None, seed: int = 0) -> None: ...
    def apply(self, sample: dict[str, Any], key: str) -> tuple[dict[str, Any], str]: ...

class Dataset:
    def __new__(
        cls,
        sources: str,
        options: str,
        length: Optional[int] = None,
        split: Optional[str] = None,
        family: Optional[str] = None,
    ) -> tuple["Dataset", list[str]]: ...
    def __len__(self) -> int: ...
    def record(self, i: int) -> tuple[str, Path]: ...
    def keys(self) -> list[str]: ...
    def fingerprint(self) -> str: ...
    def get(self, i: int, epoch: int = 0, invalid: str = "zero") -> dict[str, Any]: ...
    def get_many(
        self, items: Sequence[tuple[int, int]], invalid: str = "zero"
    ) -> list[Union[dict[str, Any], BaseException]]: ...
    def state(self) -> str: ...
    @staticmethod
    def from_state(state: str) -> "Dataset": ...
