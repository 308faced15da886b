"""The Python package against the library and the command line: the same bits, the same
errors, a stepping that releases the GIL, and a Ctrl-C that leaves a resumable run."""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import bnp

ROOT = Path(__file__).resolve().parents[2]
SMALL_BED = ROOT / "scenes" / "small_bed.toml"
LAMMPS_SAMPLE = ROOT / "tests" / "fixtures" / "lammps-sample"


def bnp_binary():
    """The command line, built by cargo (the tests' build or a release build)."""
    for candidate in [os.environ.get("BNP_BIN"), ROOT / "target" / "release" / "bnp"]:
        if candidate and Path(candidate).is_file():
            return str(candidate)
    pytest.fail("the bnp binary is needed: cargo build --release (bash .ci/run builds it)")


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """`bnp run` of the small bed for 0.02 cycles with a snapshot at its end."""
    out = tmp_path_factory.mktemp("cli") / "run"
    subprocess.run([bnp_binary(), "run", str(SMALL_BED), "--quiet", "--cycles", "0.02",
                    "--set", "run.snapshots=[0.02]", "--out", str(out)], check=True)
    return out


def test_a_simulation_stepped_from_python_is_bitwise_bnp_run(cli_run):
    scene = bnp.Scene.load(SMALL_BED)
    sim = bnp.Simulation(scene)
    sim.run(cycles=0.02)
    rows = read_csv(cli_run / "snapshots" / "particles_0.020.csv")
    assert len(rows) == len(sim.ids) == 1501
    written = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows])
    assert np.array_equal([int(r["id"]) for r in rows], sim.ids)
    assert np.array_equal(written, sim.positions), "positions differ from bnp run's"
    velocities = np.array([[float(r["vx"]), float(r["vy"]), float(r["vz"])] for r in rows])
    assert np.array_equal(velocities, sim.velocities)
    # The series row is the CLI's last row, cell for cell.
    last = read_csv(cli_run / "series.csv")[-1]
    row = sim.series_row()
    assert list(row) == list(last)
    for name, cell in last.items():
        expected = float(cell) if cell != "" else None
        assert row[name] == expected, name


def test_analyze_of_arrays_equals_bnp_analyze_of_the_snapshot(cli_run):
    particles = cli_run / "snapshots" / "particles_0.020.csv"
    contacts = cli_run / "snapshots" / "contacts_0.020.csv"
    cli = subprocess.run([bnp_binary(), "analyze", str(particles), str(contacts), "--json"],
                         check=True, capture_output=True, text=True)
    import json
    expected = json.loads(cli.stdout)
    p, c = read_csv(particles), read_csv(contacts)
    pairs = [r for r in c if r["kind"] == "particle" and float(r["overlap"]) > 0]
    mine = bnp.analyze_arrays(
        ids=[int(r["id"]) for r in p],
        radii=[float(r["radius"]) for r in p],
        positions=[[float(r[k]) for k in ("x", "y", "z")] for r in p],
        i=[int(r["i"]) for r in pairs], j=[int(r["j"]) for r in pairs],
        fn=[float(r["fn"]) for r in pairs],
        points=[[float(r[k]) for k in ("px", "py", "pz")] for r in pairs],
    )
    for key in ("particles", "contacts", "coordination", "length_scale"):
        assert mine[key] == expected[key], key
    assert mine["networks"] == expected["networks"]
    assert mine["strong"] == expected["strong"]
    assert mine["mst"]["passes"] == expected["mst"]["passes"]
    assert bnp.analyze(particles)["networks"] == expected["networks"]


def test_every_error_is_the_command_lines_message(tmp_path):
    cases = [("contact.nonsense", 1), ("contact.mu", -0.5), ("run.dt", 0.01),
             ("species.huge.count", 3), ("vibration.frequency", "fast")]
    for key, value in cases:
        # A Python str is a TOML string, as --set key="text" writes it.
        text = f'"{value}"' if isinstance(value, str) else repr(value)
        cli = subprocess.run([bnp_binary(), "run", str(SMALL_BED), "--quiet",
                              "--set", f"{key}={text}", "--out", str(tmp_path / key)],
                             capture_output=True, text=True)
        assert cli.returncode != 0
        message = cli.stderr.strip().removeprefix("error: ")
        scene = bnp.Scene.load(SMALL_BED)
        with pytest.raises(bnp.BnpError) as raised:
            scene.set(key, value)
            bnp.Simulation(scene)
        assert str(raised.value) == message, key
    with pytest.raises(bnp.BnpError, match="cannot read scene file"):
        bnp.Scene.load(tmp_path / "missing.toml")
    overlapping = tmp_path / "overlap.toml"
    (tmp_path / "overlap.csv").write_text("id,species,x,y,z,radius\n1,small,0,0,1,0.5\n2,small,0.2,0,1,0.5\n")
    overlapping.write_text(textwrap.dedent("""
        [[species]]
        name = "small"
        diameter = 1.0
        density = 1.91
        count = 2
        [packing]
        file = "overlap.csv"
    """))
    with pytest.raises(bnp.BnpError, match="overlap"):
        bnp.Simulation(bnp.Scene.load(overlapping))


def test_arrays_are_copies_and_the_state_setter_is_checked():
    sim = bnp.Simulation(bnp.Scene.load(SMALL_BED))
    sim.step(5)
    x = sim.positions
    x[:] = 0.0
    assert not np.array_equal(sim.positions, x), "writing to a copy changed the engine"
    with pytest.raises(bnp.BnpError, match="overlap"):
        sim.set_state(np.tile([0.0, 0.0, 5.0], (len(sim.ids), 1)), sim.velocities)
    with pytest.raises(bnp.BnpError, match="particle index 0: .*outside the container"):
        sim.set_state(np.zeros((len(sim.ids), 3)), sim.velocities)
    kicked = sim.velocities
    kicked[:, 2] += 0.5
    sim.set_state(sim.positions, kicked)
    assert np.array_equal(sim.velocities, kicked)
    contacts = sim.contacts()
    assert set(contacts) == {"i", "j", "kind", "overlap", "fn", "ft", "normal", "point", "force"}
    sim.step(1)
    contacts = sim.contacts()
    assert contacts["normal"].shape == (len(contacts["i"]), 3) and len(contacts["i"]) > 1000
    assert "base" in contacts["kind"] and "particle" in contacts["kind"]
    assert "Simulation(\"small_bed\": 1501 particles" in repr(sim)
    assert sim.scene.get("species.large.diameter") == 3.16
    # The scene taken back is as given: a stiffer spring re-derives kt and dt.
    stiffer = sim.scene
    stiffer.set("contact.kn", 2e6)
    assert stiffer.get("contact.kt") == pytest.approx(2e6 * 2 / 7)
    assert stiffer.get("run.dt") < sim.dt / 3
    stiffer.set("vibration.gamma", 6)
    assert stiffer.get("vibration.gamma") == pytest.approx(6.0)
    stiffer.set("name", "2024")
    assert stiffer.name == "2024"
    with pytest.raises(bnp.BnpError, match=r"\(N, 3\)"):
        bnp.analyze_arrays([1, 2, 3], [0.5] * 3, np.zeros((3, 3)).T.reshape(3, 3)[:, :2], [1], [2], [1.0], [[0, 0, 0]])


def test_stepping_releases_the_gil():
    sim = bnp.Simulation(bnp.Scene.load(SMALL_BED))
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    thread = threading.Thread(target=count)
    thread.start()
    start = time.perf_counter()
    sim.step(3000)
    end = time.perf_counter()
    done.set()
    thread.join()
    during = [t for t in ticks if start < t < end]
    # A thread locked out for the whole call would tick at most at the chunk boundaries.
    assert len(during) > 3000 // 200 + 5, f"{len(during)} ticks in {end - start:.2f} s"


def test_ctrl_c_in_run_leaves_a_resumable_run(tmp_path):
    out = tmp_path / "run"
    # A shell's background job starts with SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler: the child restores it, as a terminal's Python has it.
    script = textwrap.dedent(f"""
        import signal, sys, bnp
        signal.signal(signal.SIGINT, signal.default_int_handler)
        scene = bnp.Scene.load({str(SMALL_BED)!r})
        scene.set("run.checkpoint_every", 0.01)
        try:
            bnp.run(scene, out={str(out)!r}, cycles=1.0, progress=False)
        except KeyboardInterrupt:
            sys.exit(130)
        sys.exit(0)
    """)
    child = subprocess.Popen([sys.executable, "-c", script])
    series = out / "series.csv"
    deadline = time.monotonic() + 600
    while not (series.exists() and len(series.read_text().splitlines()) > 3):
        assert child.poll() is None, "the run ended before the interrupt"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    assert child.wait() == 130
    rows = read_csv(series)
    assert rows and all(r["t"] != "" for r in rows), "the series is whole"
    assert (out / "checkpoint.bin").exists()
    resumed = bnp.run(resume=out, cycles=1.0, progress=False)
    after = resumed.series
    assert abs(after["cycle"].iloc[-1] - 1.0) < 1e-3
    assert np.all(np.diff(after["t"]) > 0), "no gap or duplicate after the resume"


def test_a_run_and_its_directory_from_python(tmp_path):
    scene = bnp.Scene.load(SMALL_BED)
    scene.set("run.frames_every", 0.01)
    run = bnp.run(scene, out=tmp_path / "r", cycles=0.02, progress=False)
    assert isinstance(run, bnp.Run)
    series = run.series
    assert list(series.columns)[:3] == ["t", "cycle", "base_z"]
    assert abs(series["cycle"].iloc[-1] - 0.02) < 1e-3
    assert run.scene.name == "small_bed"
    metrics = run.metrics()
    assert "rise_rate" in metrics
    picture = bnp.render(run, frame=-1, view="side", size=(320, 240))
    assert picture.png[:8] == b"\x89PNG\r\n\x1a\n" and len(picture.png) > 1000
    with pytest.raises(bnp.BnpError, match="frames"):
        bnp.render(run, frame=99)


def test_a_foreign_codes_dump_is_analysed_as_the_lammps_reader_reads_it():
    particles = LAMMPS_SAMPLE / "particles.dump"
    contacts = LAMMPS_SAMPLE / "contacts.dump"
    if not particles.exists():
        names = sorted(p.name for p in LAMMPS_SAMPLE.iterdir())
        pytest.fail(f"the LAMMPS sample is expected in {LAMMPS_SAMPLE}: {names}")
    result = bnp.analyze(particles, contacts, format="lammps")
    assert result["particles"] == 501 and result["networks"]["count"] >= 1
    assert result["options"]["format"] == "lammps"


def test_a_sweep_from_python_runs_each_case_once(tmp_path):
    sweep_file = tmp_path / "mu.toml"
    text = SMALL_BED.read_text().replace('file = "packings/small_bed.csv"',
                                         f'file = "{ROOT / "scenes" / "packings" / "small_bed.csv"}"')
    sweep_file.write_text(text + '\n[sweep]\n"wall.mu" = [0.1, 0.5]\n"run.cycles" = [0.01]\n')
    heard = []
    first = bnp._bnp.sweep(str(sweep_file), str(tmp_path / "out"), 2,
                           lambda done, total, finished: heard.append(done / total))
    assert (first["finished"], first["failed"]) == (2, 0)
    assert heard and heard[-1] == 1.0, heard
    again = bnp.sweep(sweep_file, out=tmp_path / "out", progress=False)
    assert (again["finished"], again["skipped"]) == (0, 2)
    mus = sorted(bnp.Run(d).scene.get("wall.mu") for d in (tmp_path / "out").iterdir()
                 if (d / "series.csv").exists())
    assert mus == [0.1, 0.5]


def test_a_scripts_bodies_are_the_series_own_values():
    scene = bnp.Scene.from_toml(textwrap.dedent("""
        [run]
        duration = 1.0
        snapshots = []
        [[species]]
        name = "small"
        diameter = 1.0
        density = 1.91
        count = 0
        [[boundary]]
        name = "floor"
        shape = "plane"
        point = [0, 0, 0]
        normal = [0, 0, 1]
        [[body]]
        name = "nut"
        shape = "cuboid"
        size = [1.0, 2.0, 3.0]
        density = 2.0
        position = [0, 0, 3]
        omega = [0, 0, 1.0]
    """))
    sim = bnp.Simulation(scene)
    sim.step(2000)
    nut = sim.bodies["nut"]
    row = sim.series_row()
    for q in ["x", "z", "vz", "qw", "wz", "tilt"]:
        assert nut[q] == row[f"body_nut_{q}"]
    # Falling freely: its weight is the only force (12 m0 g), no torque.
    assert np.allclose(nut["force"], [0, 0, -12.0]) and np.allclose(nut["torque"], 0)
    assert nut["z"] < 3.0 and abs(nut["wz"] - 1.0) < 1e-12
