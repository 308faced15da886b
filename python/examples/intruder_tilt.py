"""The intruder-shape study's table (docs/results.md): for each case of a sweep whose scene has
one [[body]], the body's rise and its tilt on the way up, from the case's series.csv alone
(the standard library only; run after `bnp sweep`).

    python3 python/examples/intruder_tilt.py runs/sweeps/intruder_shapes_3801

Per case: its shape (a cylinder of length below its diameter is a disc, above a rod), seed,
the bed height (the small spheres' centre of mass above the base at the start, times 2), the
cycle the body's mean height above the base first reaches 80% of it ("rise", the metric of
`bnp metrics`), and the body's axis from the vertical (0 to 90 degrees: the tilt folded so
that the axis's sign does not count) at the start, in the cycle its mean height first passes
half the bed, in its rise cycle and in the last cycle.
"""

import csv
import math
import pathlib
import sys
import tomllib


def shape_of(scene):
    body = scene["body"][0]
    shape = body["shape"]
    if shape == "cylinder":
        return "disc" if body["length"] < 2 * body["radius"] else "rod"
    return {"ball": "sphere", "cuboid": "cube", "convex": "nut"}.get(shape, shape)


def case_rows(case):
    scene = tomllib.loads((case / "scene.toml").read_text())
    name = scene["body"][0]["name"]
    with open(case / "series.csv") as f:
        rows = list(csv.DictReader(f))
    cycle = [float(r["cycle"]) for r in rows]
    height = [float(r[f"body_{name}_z"]) - float(r["base_z"]) for r in rows]
    tilt = [float(r[f"body_{name}_tilt"]) for r in rows]
    axis = [min(t, 180.0 - t) for t in tilt]
    com = float(rows[0]["small_com_z"]) - float(rows[0]["base_z"])
    bed = 2.0 * com
    cycles = int(cycle[-1])
    # As `bnp metrics`: heights only while the bed is on the base (in flight the base has
    # gone down by up to 2A).
    on_base = [float(r["base_contacts"]) > 0 for r in rows]
    per_cycle = []
    for c in range(cycles):
        ks = [k for k in range(len(rows)) if c <= cycle[k] < c + 1 and on_base[k]]
        per_cycle.append(
            (sum(height[k] for k in ks) / len(ks), sum(axis[k] for k in ks) / len(ks))
        )
    rise = next((c for c, (h, _) in enumerate(per_cycle) if h >= 0.8 * bed), None)
    half = next((c for c, (h, _) in enumerate(per_cycle) if h >= 0.5 * bed), None)
    seed = scene["run"]["seed"]
    return {
        "shape": shape_of(scene),
        "seed": seed,
        "bed": bed,
        "rise": rise,
        "start": axis[0],
        "half": per_cycle[half][1] if half is not None else None,
        "at_rise": per_cycle[rise][1] if rise is not None else None,
        "last": per_cycle[-1][1],
        "half_cycle": half,
    }


def fmt(v, digits=0):
    return "—" if v is None else f"{v:.{digits}f}"


def main(sweep):
    cases = sorted(p for p in pathlib.Path(sweep).iterdir() if (p / "series.csv").exists())
    print("| shape | seed | bed (d0) | half-bed cycle | rise cycle | axis from vertical (deg): start | at half bed | in rise cycle | last cycle |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case in cases:
        r = case_rows(case)
        print(
            f"| {r['shape']} | {r['seed']} | {r['bed']:.1f} | {fmt(r['half_cycle'])} | {fmt(r['rise'])} | "
            f"{r['start']:.0f} | {fmt(r['half'])} | {fmt(r['at_rise'])} | {r['last']:.0f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1])
