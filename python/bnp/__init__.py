"""bnp from Python: the Brazil-nut problem on rapier (Sun, Battaglia & Subramaniam, PRE 74,
061307, 2006), granular scenes beyond it, and the force-network analysis of any DEM state.

Reduced units throughout: d0 = m0 = g = 1, t0 = sqrt(d0/g); forces in m0 g, energies in
m0 g d0, velocities in d0/t0, angular velocities in 1/t0.

    import bnp
    scene = bnp.Scene.load("scenes/small_bed.toml")
    scene.set("contact.mu", 0.3)
    sim = bnp.Simulation(scene)          # validated exactly as `bnp run`
    sim.run(cycles=0.1)                  # releases the GIL; Ctrl-C stops it
    sim.positions                        # numpy (N, 3) float64, a copy
    sim.series_row()["large_z"], sim.contacts()["fn"], sim.analyze()["networks"]
"""

import os
import sys

from ._bnp import BnpError, Scene, Simulation, __version__
from . import _bnp

__all__ = [
    "BnpError",
    "Scene",
    "Simulation",
    "Run",
    "run",
    "sweep",
    "analyze",
    "analyze_arrays",
    "render",
    "__version__",
]


def _progress_bar(total_label):
    """A callback (steps, total, time) drawing a progress bar: tqdm's (a notebook's widget or a
    terminal's bar) when it is installed, else a line on stderr at every tenth."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        tqdm = None
    state = {"bar": None, "tenth": -1}

    def show(steps, total, time):
        if total == 0:
            return
        if tqdm is not None:
            if state["bar"] is None:
                state["bar"] = tqdm(total=total, unit="step", desc=total_label)
            bar = state["bar"]
            bar.update(steps - bar.n)
            bar.set_postfix_str(f"at {time:.3f}")
            if steps >= total:
                bar.close()
            return
        tenth = int(10 * steps / total)
        if tenth != state["tenth"]:
            state["tenth"] = tenth
            print(f"{total_label}: {100 * steps / total:.0f}% (step {steps} of {total}, at {time:.3f} cycles or t0)",
                  file=sys.stderr)

    return show


class Run:
    """An existing run directory (what `bnp run` or `bnp.run` wrote).

    series: its series.csv as a pandas DataFrame with the CSV's column names;
    metrics(): `bnp metrics --json` as a dict; scene: the scene that ran;
    snapshots: the snapshot times with their files.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        if not os.path.isfile(os.path.join(self.path, "series.csv")):
            raise BnpError(f"{self.path} holds no run (no series.csv); give a run directory")

    @property
    def series(self):
        import pandas
        return pandas.read_csv(os.path.join(self.path, "series.csv"))

    def metrics(self, fraction=0.8):
        """The run's metrics (rise cycle and rate, heights, coordination...), as `bnp metrics`."""
        return _bnp.metrics(self.path, fraction)

    @property
    def scene(self):
        return Scene.load(os.path.join(self.path, "scene.toml"))

    @property
    def snapshots(self):
        """{time: (particles file, contacts file)} of the run's CSV snapshots."""
        folder = os.path.join(self.path, "snapshots")
        found = {}
        if os.path.isdir(folder):
            for name in sorted(os.listdir(folder)):
                if name.startswith("particles_") and name.endswith(".csv"):
                    stem = name[len("particles_"):-len(".csv")]
                    try:
                        time = float(stem)
                    except ValueError:
                        continue  # particles_failed.csv: the state a guard stopped the run at
                    found[time] = (os.path.join(folder, name),
                                   os.path.join(folder, f"contacts_{stem}.csv"))
        return found

    def __repr__(self):
        return f"bnp.Run({self.path!r})"


def run(scene=None, out=None, cycles=None, duration=None, overwrite=False, resume=None,
        checkpoint_every=None, progress=True):
    """What `bnp run` writes (scene.toml, series.csv, snapshots, plots) into `out` (default
    runs/<name>), for `cycles` (a vibrating scene) or `duration` (t0, a still one). With
    `checkpoint_every` (cycles, or t0), as `--checkpoint-every`, a checkpoint is written that
    often and at the end or a stop, and `resume` (the run directory) continues from it. Ctrl-C
    stops it with every file valid, raising KeyboardInterrupt. Returns the `Run`."""
    show = _progress_bar("bnp run") if progress else None
    path = _bnp.run(scene=scene, out=None if out is None else os.fspath(out), cycles=cycles,
                    duration=duration, overwrite=overwrite,
                    resume=None if resume is None else os.fspath(resume),
                    checkpoint_every=checkpoint_every, show=show)
    return Run(path)


def sweep(file, out=None, jobs=0, progress=True):
    """Every case of a sweep file as a run directory (as `bnp sweep FILE`); a second call skips
    finished cases and resumes stopped ones. Returns the report as a dict."""
    show = _progress_bar("bnp sweep") if progress else None
    return _bnp.sweep(os.fspath(file), None if out is None else os.fspath(out), jobs, show)


def analyze(*files, format=None, at=None, lammps_columns=None, step=None, passes=5,
            elongation=1.2):
    """`bnp analyze --json` as a dict: of a bnp snapshot (either of its two files, or both), a
    LAMMPS dump pair (format="lammps", or detected), or a run directory's contact-stream frame
    nearest `at`."""
    if len(files) == 1 and isinstance(files[0], (list, tuple)):
        files = tuple(files[0])
    return _bnp.analyze([os.fspath(f) for f in files], format, at, lammps_columns, step, passes,
                        elongation)


def analyze_arrays(ids, radii, positions, i, j, fn, points, passes=5, elongation=1.2):
    """The force-network analysis of a state given as numpy arrays (a user's own DEM output):
    particle ids (N,), radii (N,), positions (N, 3); contacts as the particle ids i, j (M,), the
    normal force fn (M,) and the contact points (M, 3). Contacts with fn <= 0 are left out."""
    import numpy as np
    as_f = lambda a: np.ascontiguousarray(a, dtype=np.float64)
    as_i = lambda a: np.ascontiguousarray(a, dtype=np.int64)
    return _bnp.analyze_arrays(as_i(ids), as_f(radii), _rows_of_three(as_f(positions), "positions"),
                               as_i(i), as_i(j), as_f(fn), _rows_of_three(as_f(points), "points"),
                               passes, elongation)


def _rows_of_three(array, what):
    """`array` as (N, 3) rows: an empty list is (0, 3); anything else must be (N, 3) already
    (a (3, N) array reshaped would mix the coordinates of different rows)."""
    if array.size == 0:
        return array.reshape(0, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise BnpError(f"{what}: an (N, 3) array is needed, got shape {array.shape}; "
                       "stack the coordinates as columns (numpy.column_stack([x, y, z]))")
    return array


class Picture:
    """A PNG picture; Jupyter shows it inline, `save(path)` writes it."""

    def __init__(self, png):
        self.png = bytes(png)

    def _repr_png_(self):
        return self.png

    def save(self, path):
        with open(path, "wb") as f:
            f.write(self.png)

    def __repr__(self):
        return f"bnp.Picture({len(self.png)} bytes of PNG)"


def render(run, frame=-1, view="side", size=(800, 600), chains=False):
    """Frame `frame` (-1: the last) of a run's frame file (the scene needs run.frames_every) as
    a PNG `Picture`, drawn as `bnp render` draws it: view "side", "cutaway" or "top"."""
    path = run.path if isinstance(run, Run) else os.fspath(run)
    width, height = size
    return Picture(_bnp.render_png(path, frame, view, width, height, chains))
