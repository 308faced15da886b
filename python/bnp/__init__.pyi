"""Type stubs of bnp (units in the docstrings: d0, m0, t0 = sqrt(d0/g), forces in m0 g)."""

import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
Value = Union[bool, int, float, str, Sequence[Any]]

__version__: str

class BnpError(Exception):
    """A bnp error; the message names the key, file or value and the fix, as the CLI does."""

class Scene:
    """A scene: a TOML file's keys with Table I defaults, addressed by --set key paths."""
    @staticmethod
    def load(path: PathLike) -> "Scene": ...
    @staticmethod
    def from_toml(text: str) -> "Scene": ...
    def set(self, path: str, value: Value) -> None:
        """Sets `path` (e.g. "contact.mu", "species.large.diameter") with --set's errors."""
    def get(self, path: str) -> Any:
        """The value at `path` as the scene runs it (derived defaults filled in)."""
    def check(self) -> None: ...
    @property
    def name(self) -> str: ...
    def to_toml(self) -> str: ...

class Simulation:
    """A scene being simulated, validated exactly as `bnp run`."""
    def __init__(self, scene: Scene) -> None: ...
    def step(self, n: int = 1) -> None:
        """n steps of dt with the GIL released; Ctrl-C raises KeyboardInterrupt between steps."""
    def run(self, cycles: Optional[float] = None, duration: Optional[float] = None) -> None:
        """cycles (vibration cycles) or duration (t0), rounded to whole steps."""
    @property
    def t(self) -> float:
        """Simulated time, t0."""
    @property
    def cycle(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def dt(self) -> float:
        """Time step, t0."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """(N, 3) particle centres, d0 (a copy)."""
    @property
    def velocities(self) -> npt.NDArray[np.float64]:
        """(N, 3), d0/t0 (a copy)."""
    @property
    def spins(self) -> npt.NDArray[np.float64]:
        """(N, 3) angular velocities, 1/t0 (a copy)."""
    @property
    def radii(self) -> npt.NDArray[np.float64]:
        """(N,), d0."""
    @property
    def masses(self) -> npt.NDArray[np.float64]:
        """(N,), m0."""
    @property
    def ids(self) -> npt.NDArray[np.int64]: ...
    @property
    def species(self) -> List[str]: ...
    @property
    def scene(self) -> Scene: ...
    def contacts(self) -> Dict[str, Any]:
        """The last step's contacts: i, j, kind, overlap (d0), fn, ft (m0 g), normal, point (d0),
        force (m0 g) as numpy arrays ((M,) or (M, 3)); kind a list of names."""
    def series_row(self) -> Dict[str, Optional[float]]:
        """The series.csv columns of this state."""
    def analyze(self) -> Dict[str, Any]:
        """The keys of `bnp analyze --json` for the last step's contacts."""
    def set_state(self, positions: npt.ArrayLike, velocities: npt.ArrayLike) -> None:  # (N, 3) each
        """(N, 3) positions (d0) and velocities (d0/t0), checked as a packing is."""

class Run:
    path: str
    def __init__(self, path: PathLike) -> None: ...
    @property
    def series(self) -> Any:
        """series.csv as a pandas.DataFrame."""
    def metrics(self, fraction: float = 0.8) -> Dict[str, Any]: ...
    @property
    def scene(self) -> Scene: ...
    @property
    def snapshots(self) -> Dict[float, Tuple[str, str]]: ...

class Picture:
    png: bytes
    def save(self, path: PathLike) -> None: ...

def run(scene: Optional[Scene] = None, out: Optional[PathLike] = None,
        cycles: Optional[float] = None, duration: Optional[float] = None,
        overwrite: bool = False, resume: Optional[PathLike] = None,
        checkpoint_every: Optional[float] = None, progress: bool = True) -> Run: ...
def sweep(file: PathLike, out: Optional[PathLike] = None, jobs: int = 0,
          progress: bool = True) -> Dict[str, Any]: ...
def analyze(*files: PathLike, format: Optional[str] = None, at: Optional[float] = None,
            lammps_columns: Optional[str] = None, step: Optional[int] = None,
            passes: int = 5, elongation: float = 1.2) -> Dict[str, Any]: ...
def analyze_arrays(ids: npt.ArrayLike, radii: npt.ArrayLike, positions: npt.ArrayLike,
                   i: npt.ArrayLike, j: npt.ArrayLike, fn: npt.ArrayLike,
                   points: npt.ArrayLike, passes: int = 5,
                   elongation: float = 1.2) -> Dict[str, Any]: ...
def render(run: Union[Run, PathLike], frame: int = -1, view: str = "side",
           size: Tuple[int, int] = (800, 600), chains: bool = False) -> Picture: ...
