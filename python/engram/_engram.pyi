"""Type stubs of the native module ``engram._engram`` (python/src/*.rs)."""

import os
from typing import Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
BUILTIN_TASKS: List[str]

_Path = Union[str, "os.PathLike[str]"]

class EngramError(Exception):
    """What went wrong: the message names the file, key or value at fault."""

class DamagedSessionWarning(UserWarning):
    """A session file is damaged; everything before the damage was read."""

class Frames:
    """Per sensor frame of an episode (n frames, d sensor values)."""

    n: int
    seq: npt.NDArray[np.uint64]
    stamp: npt.NDArray[np.uint64]
    sensors: npt.NDArray[np.float32]
    odometry: npt.NDArray[np.float64]
    behavior: npt.NDArray[np.int32]
    feasible: npt.NDArray[np.uint32]

class Events:
    """Per sensor frame, its ``events`` entry."""

    winner: npt.NDArray[np.int32]
    is_event: npt.NDArray[np.bool_]
    model_count: npt.NDArray[np.uint32]
    model_vector: npt.NDArray[np.float32]

class Steps:
    """An episode's event steps (k steps, d values, a actions)."""

    n: int
    seq: npt.NDArray[np.uint64]
    observation: npt.NDArray[np.float32]
    category: npt.NDArray[np.int64]
    mask: npt.NDArray[np.bool_]
    action: npt.NDArray[np.int64]
    reward: npt.NDArray[np.float32]
    terminal: npt.NDArray[np.bool_]
    decided: npt.NDArray[np.bool_]

class Episode:
    """One episode: frames, the ``events`` entry of each frame, its event steps."""

    index: int
    outcome: Optional[str]
    reward: float
    cue: Optional[int]
    complete: bool
    frames: Frames
    events: Events
    steps: Steps

class Session:
    """A session file read as far as it is whole."""

    path: str
    task: str
    behaviors: List[str]
    status: str
    damage: Optional[str]
    damage_offset: Optional[int]
    chunks: int
    counts: Dict[str, int]
    undecodable: int
    metadata: Dict[str, Dict[str, str]]
    episodes: List[Episode]
    def __len__(self) -> int: ...

class Dataset:
    """The episodes ``engram train`` learns from."""

    task: str
    behaviors: List[str]
    models: npt.NDArray[np.float32]
    sessions: List[str]
    episodes: List[Episode]
    skipped: List[int]

class RecordedMessage:
    """One recorded message of any topic."""

    topic: str
    schema: str
    log_time: int
    publish_time: int
    value: Optional[Dict[str, object]]
    data: bytes

class Messages(Iterator[RecordedMessage]):
    """Every message of a session file, in file order."""

    def __iter__(self) -> "Messages": ...
    def __next__(self) -> RecordedMessage: ...
    @property
    def status(self) -> Optional[str]: ...
    @property
    def damage(self) -> Optional[str]: ...
    @property
    def undecodable(self) -> int: ...

def read_session(path: _Path) -> Session:
    """Reads a session file into episodes of numpy arrays (a damaged one as far as it is whole)."""

def read_dataset(paths: Sequence[_Path]) -> Dataset:
    """The trainer's dataset of one or more sessions (events re-extracted, frozen model vectors)."""

def inspect(path: _Path) -> Dict[str, object]:
    """``engram inspect --json``'s object."""

def messages(path: _Path) -> Messages:
    """Every message of every topic of a session file, as plain Python values."""

_StepResult = Tuple[
    npt.NDArray[np.float32], int, float, bool, bool, int, int, Optional[str], Optional[int], bool, int
]

class Pipeline:
    """The in-process pipeline of one task, stepped one ARAVQ event (or frame) at a time."""

    def __init__(
        self,
        task: str,
        level: str,
        overrides: Sequence[str] = ...,
        models: Optional[npt.NDArray[np.float32]] = ...,
    ) -> None: ...
    @property
    def task(self) -> str: ...
    @property
    def behaviors(self) -> List[str]: ...
    @property
    def vector_len(self) -> int: ...
    @property
    def max_categories(self) -> int: ...
    def models(self) -> npt.NDArray[np.float32]: ...
    def reset(self, seed: Optional[int] = ...) -> _StepResult: ...
    def step(self, action: int) -> _StepResult: ...
    def counts(self) -> Tuple[int, int]: ...
