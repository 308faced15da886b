"""Your own DEM code's state beside a bnp state, through the same force-network analysis.

The "foreign" state here is the LAMMPS sample shipped with the tests (a `dump custom` of the
atoms and a `dump local` of the pair forces): it is read into numpy arrays by hand, as you would
read your own code's output, and analysed with `bnp.analyze_arrays`; bnp's reader of the same
files gives the same numbers, which the script checks. The small bed resting on a still base
in a bnp simulation is then analysed the same way, and the two are printed side by side.

    python python/examples/compare_with_my_dem.py [STEPS]
"""

import sys
from pathlib import Path

import numpy as np

import bnp

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "tests" / "fixtures" / "lammps-sample"


def read_dump(path):
    """The last ITEM block of a LAMMPS dump as {column: numpy array}."""
    lines = path.read_text().splitlines()
    start = max(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")
                or line.startswith("ITEM: ENTRIES"))
    names = lines[start].split()[2:]
    rows = np.array([line.split() for line in lines[start + 1:] if line.strip()], dtype=float)
    return {name: rows[:, k] for k, name in enumerate(names)}


def analyse_foreign():
    atoms = read_dump(SAMPLE / "particles.dump")
    pairs = read_dump(SAMPLE / "contacts.dump")
    ids = atoms["id"].astype(np.int64)
    positions = np.column_stack([atoms["x"], atoms["y"], atoms["z"]])
    by_id = dict(zip(ids, positions))
    i, j = pairs["c_pl[1]"].astype(np.int64), pairs["c_pl[2]"].astype(np.int64)
    radius = dict(zip(ids, atoms["radius"]))
    xi, xj = np.array([by_id[a] for a in i]), np.array([by_id[b] for b in j])
    branch = xi - xj
    gap = np.sqrt(branch[:, 0] ** 2 + branch[:, 1] ** 2 + branch[:, 2] ** 2)
    ri = np.array([radius[a] for a in i])
    rj = np.array([radius[b] for b in j])
    overlap = ri + rj - gap
    # The normal force: the pair force (fx, fy, fz) along the branch vector; a contact is a
    # touching pair that pushes; its point sits in the middle of the overlap.
    force = np.column_stack([pairs["c_pf[3]"], pairs["c_pf[4]"], pairs["c_pf[5]"]])
    fn = (force[:, 0] * branch[:, 0] + force[:, 1] * branch[:, 1] + force[:, 2] * branch[:, 2]) / gap
    touching = overlap > 0
    points = xj + branch / gap[:, None] * (rj - overlap / 2)[:, None]
    i, j, fn, points = i[touching], j[touching], fn[touching], points[touching]
    return bnp.analyze_arrays(ids, atoms["radius"], positions, i, j, fn, points)


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    foreign = analyse_foreign()
    reader = bnp.analyze(SAMPLE / "particles.dump", SAMPLE / "contacts.dump", format="lammps")
    for key in ("particles", "contacts", "coordination"):
        assert foreign[key] == reader[key], (key, foreign[key], reader[key])
    assert foreign["networks"]["count"] == reader["networks"]["count"]
    resting = bnp.Scene.load(ROOT / "scenes" / "small_bed.toml")
    resting.set("vibration.amplitude", 0.0)
    sim = bnp.Simulation(resting)
    sim.step(steps)
    ours = sim.analyze()
    print(f"{'':28} {'your code (LAMMPS sample)':>26} {'bnp small bed at rest':>26}")
    rows = [
        ("particles", lambda a: a["particles"]),
        ("contacts (F_n > 0)", lambda a: a["contacts"]),
        ("coordination", lambda a: round(a["coordination"], 3)),
        ("networks", lambda a: a["networks"]["count"]),
        ("largest network", lambda a: a["networks"]["largest"]["particles"]),
        ("strong subnetwork", lambda a: a["strong"]["largest"]["particles"]),
        ("Eq. 11 beta", lambda a: round(a["pdf"]["fit"]["beta"], 3) if a["pdf"]["fit"] else None),
        ("length scale / d0", lambda a: round(a["length_scale"], 2)),
    ]
    for name, value in rows:
        print(f"{name:28} {str(value(foreign)):>26} {str(value(ours)):>26}")
    print("the hand-read arrays give bnp's LAMMPS reader's numbers: ok")


if __name__ == "__main__":
    main()
