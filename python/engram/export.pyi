"""Type stubs of ``engram.export`` (python/engram/export.py)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Union

from ._engram import Dataset

_Path = Union[str, "os.PathLike[str]"]
_Paths = Union[_Path, Sequence[_Path]]

LEROBOT_CODEBASE_VERSION: str

def minari_episodes(dataset: Dataset) -> List[Dict[str, Any]]:
    """The dataset's episodes as Minari's episode arrays (k steps, k + 1 observations)."""

def to_minari(
    paths: _Paths,
    dataset_id: str,
    *,
    author: Optional[str] = None,
    description: Optional[str] = None,
    data_format: str = "arrow",
) -> Any:
    """Writes the sessions' event steps as the Minari dataset ``dataset_id``; returns it."""

def to_lerobot(
    paths: _Paths,
    root: _Path,
    *,
    fps: Optional[int] = None,
    task: Optional[str] = None,
    overwrite: bool = False,
) -> Dict[str, Any]:
    """Writes the sessions' sensor frames as a LeRobot v3.0 dataset in ``root``; returns its
    ``meta/info.json`` object."""
