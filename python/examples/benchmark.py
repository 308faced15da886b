"""What the Python layer costs (issue 31's numbers): `sim.step(1000)` from Python against the
same steps done in Rust in one call, alternated; `sim.contacts()` and `sim.positions` on the
packed 7601 bed at rest.

    python python/examples/benchmark.py [REPEATS]
"""

import statistics
import sys
import time
from pathlib import Path

import bnp

ROOT = Path(__file__).resolve().parents[2]


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    scene = bnp.Scene.load(ROOT / "scenes" / "bnp_7601.toml")
    sim = bnp.Simulation(scene)
    sim.step(200)
    ratios, pythons, rusts = [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        sim.step(1000)
        python = time.perf_counter() - start
        rust = sim._time_steps_in_rust(1000)
        ratios.append(python / rust)
        pythons.append(python)
        rusts.append(rust)
        print(f"step(1000): Python {python:.3f} s, Rust {rust:.3f} s, ratio {python / rust:.4f}")
    print(f"median ratio {statistics.median(ratios):.4f}, best over best {min(pythons) / min(rusts):.4f} "
          "(Python over Rust, same steps; the machine's noise is the spread)")
    # The bed at rest: the state of a still container after its first steps.
    still = bnp.Scene.load(ROOT / "scenes" / "bnp_7601.toml")
    still.set("vibration.amplitude", 0.0)
    rest = bnp.Simulation(still)
    rest.step(50)
    for name, call in [("contacts()", rest.contacts), ("positions", lambda: rest.positions)]:
        times = []
        for _ in range(20):
            start = time.perf_counter()
            value = call()
            times.append(time.perf_counter() - start)
        size = len(value["i"]) if isinstance(value, dict) else value.shape[0]
        print(f"{name}: {1e3 * min(times):.3f} ms best of 20 ({size} rows)")


if __name__ == "__main__":
    main()
