//! The analysis on beds bnp makes, and `bnp analyze` through the binary.

mod common;
use assert_cmd::Command;
use bnp::engine::{DemEngine, Engine, Recording};
use bnp::output::analysis_snapshot;
use bnp::scene::LoadedScene;
use bnp_analysis::mst::multipass;
use bnp_analysis::network::components;
use common::*;
use std::collections::HashMap;
use std::path::Path;

/// Whether two labelings (usize::MAX = unlabelled) describe the same partition.
fn same_partition(a: &[usize], b: &[usize]) -> bool {
    let mut ab = HashMap::new();
    let mut ba = HashMap::new();
    a.iter().zip(b).all(|(&x, &y)| {
        (x == usize::MAX) == (y == usize::MAX)
            && *ab.entry(x).or_insert(y) == y
            && *ba.entry(y).or_insert(x) == x
    })
}

#[test]
fn pass_one_tcps_partition_a_monodisperse_bed_exactly_as_its_force_networks() {
    let mut scene = free_scene(vec![small(400)]);
    scene.gravity.g = 1.0;
    scene.container.diameter = 6.0;
    let lattice = bnp::prepare::lattice_bed(&scene, 3).unwrap();
    let bed = bnp::prepare::settle(
        &scene,
        lattice,
        bnp::prepare::SettleParams {
            kinetic_energy_per_particle: 1e-6,
            max_time: 60.0,
        },
    )
    .unwrap();
    for s in scene.species.iter_mut() {
        s.count = bed.particles.len();
    }
    // The settled bed, then the bed shaken: through its second cycle it lands and takes off,
    // breaking into many networks, a sharper test.
    scene.vibration = Some(bnp::scene::VibrationParams::default());
    let mut engine = DemEngine::new(&LoadedScene::from_parts(scene, bed.particles).unwrap());
    let steps_per_cycle = (1.0 / 0.107 / engine.dt()) as usize;
    engine.set_recording(Recording::Full);
    let mut most_networks = 0;
    let mut largest_network = 0;
    for snapshot_index in 0..41 {
        let steps = match snapshot_index {
            0 => 1,
            1 => steps_per_cycle,
            _ => steps_per_cycle / 40,
        };
        for _ in 0..steps {
            engine.step().unwrap();
        }
        let snapshot = analysis_snapshot(engine.particles(), engine.contact_records().unwrap());
        let n = snapshot.particles.len();
        let edges: Vec<(usize, usize)> = snapshot.contacts.iter().map(|c| (c.i, c.j)).collect();
        let centres: Vec<[f64; 3]> = snapshot.particles.iter().map(|p| p.position).collect();
        let result = multipass(&centres, &edges, 5, 1.2);
        let pass1: Vec<(usize, usize)> = result.passes[0]
            .recovered_contacts
            .iter()
            .map(|&c| edges[c])
            .collect();
        let networks = components(n, &edges);
        let tcps = components(n, &pass1);
        println!(
            "snapshot {snapshot_index}: {} contacts, {} networks (largest {}), {} pass-1 TCPs; recovered per pass {:?}",
            edges.len(), networks.count, networks.largest.particles, tcps.count,
            result.passes.iter().map(|p| p.recovered).collect::<Vec<_>>()
        );
        assert_eq!(result.missed_particles, 0);
        assert!(
            same_partition(&networks.labels, &tcps.labels),
            "pass-1 TCPs must partition the particles as the networks do"
        );
        most_networks = most_networks.max(networks.count);
        largest_network = largest_network.max(networks.largest.particles);
    }
    assert!(
        most_networks >= 10,
        "the shaken bed must break into several networks ({most_networks})"
    );
    assert!(
        largest_network >= 300,
        "the packed bed is one large network ({largest_network})"
    );
}

#[test]
fn pass_one_misses_a_contact_that_shorter_non_contacts_bypass() {
    // A large sphere A (radius 1.58) touches a small one B (radius 0.5) at distance 2.0
    // (< 2.08). A tiny sphere C (radius 0.1) sits 1.799 from A (> 1.68: not touching) and
    // 1.279 from B (> 0.6: not touching). Kruskal takes B-C (1.279), then A-C (1.799); A-B
    // (2.0) would close a cycle. Pass 1's tree holds no contact, so both particles of the
    // contact A-B are missed: 2. Pass 2 lengthens B-C and A-C by 1.2 (1.535, 2.159), so A-B
    // is taken and the contact recovered.
    let points = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.4, 1.13, 0.0]];
    let distance = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    assert!(distance(points[0], points[1]) < 1.58 + 0.5);
    assert!(distance(points[0], points[2]) > 1.58 + 0.1);
    assert!(distance(points[1], points[2]) > 0.5 + 0.1);
    let result = multipass(&points, &[(0, 1)], 2, 1.2);
    assert_eq!(result.missed_particles, 2);
    assert_eq!(result.passes[0].recovered, 0);
    assert_eq!(result.passes[1].recovered, 1);
}

fn bnp() -> Command {
    Command::cargo_bin("bnp").unwrap()
}

fn lammps_sample(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/lammps-sample")
        .join(name)
}

#[test]
fn analyze_json_has_the_design_keys() {
    let output = bnp()
        .arg("analyze")
        .arg("--json")
        .arg(lammps_sample("particles.dump"))
        .arg(lammps_sample("contacts.dump"))
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    for pointer in [
        "/particles",
        "/coordination",
        "/networks/count",
        "/networks/largest/particles",
        "/networks/largest/edges",
        "/networks/largest/coordination",
        "/networks/rest/count",
        "/networks/rest/edges",
        "/strong/mean_fn",
        "/strong/count",
        "/strong/largest/particles",
        "/strong/largest/edges",
        "/pdf/f",
        "/pdf/density",
        "/pdf/fit/a",
        "/pdf/fit/b",
        "/pdf/fit/beta",
        "/pdf/fit/a_err",
        "/pdf/fit/b_err",
        "/pdf/fit/beta_err",
        "/correlation/r",
        "/correlation/value",
        "/mst/elongation",
        "/mst/passes/0/pass",
        "/mst/passes/0/largest/particles",
        "/mst/passes/0/largest/edges",
        "/mst/passes/0/rest/count",
        "/mst/passes/0/rest/edges",
        "/length_scale",
    ] {
        assert!(json.pointer(pointer).is_some(), "missing {pointer}");
    }
    assert_eq!(json["particles"], 501);
    assert_eq!(json["mst"]["passes"][4]["largest"]["edges"], 1024);
}

#[test]
fn analyze_writes_tables_and_plots_of_a_bnp_run_and_never_half_an_output() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml");
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            "0.01",
            "--set",
            "run.snapshots=[0.0]",
            "--out",
        ])
        .arg(&run)
        .arg(&scene)
        .assert()
        .success();
    let particles = run.join("snapshots/particles_0.000.csv");
    let out = dir.path().join("analysis");
    let assert = bnp()
        .arg("analyze")
        .arg(&particles)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let summary = String::from_utf8_lossy(&assert.get_output().stdout).to_string();
    assert!(
        summary.contains("force networks") && summary.contains("multipass MST"),
        "{summary}"
    );
    // The tables hold what `--json` reports of the same snapshot, row for row.
    let json = common::json_of(bnp().arg("analyze").arg("--json").arg(&particles));
    let table = |file: &str| -> Vec<std::collections::HashMap<String, String>> {
        let mut reader = csv::Reader::from_path(out.join(file)).unwrap();
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        (reader.records())
            .map(|r| {
                header
                    .iter()
                    .cloned()
                    .zip(r.unwrap().iter().map(String::from))
                    .collect()
            })
            .collect()
    };
    let number = |text: &str| -> f64 { text.parse().unwrap() };
    let networks = table("networks.csv");
    let force = networks.iter().find(|r| r["kind"] == "force").unwrap();
    assert_eq!(
        number(&force["count"]),
        json["networks"]["count"].as_f64().unwrap()
    );
    assert_eq!(
        number(&force["largest_edges"]),
        json["networks"]["largest"]["edges"].as_f64().unwrap()
    );
    // A row per pass, then the force network's own (what the passes converge to).
    let passes = table("mst_passes.csv");
    let json_passes = json["mst"]["passes"].as_array().unwrap();
    assert_eq!(passes.len(), json_passes.len() + 1);
    let last = passes.last().unwrap();
    assert_eq!(last["pass"], "networks");
    assert_eq!(
        number(&last["largest_edges"]),
        json["networks"]["largest"]["edges"].as_f64().unwrap()
    );
    for (row, pass) in passes.iter().zip(json_passes) {
        assert_eq!(
            number(&row["recovered"]),
            pass["recovered"].as_f64().unwrap()
        );
    }
    let pdf = table("pdf.csv");
    let density = json["pdf"]["density"].as_array().unwrap();
    assert_eq!(pdf.len(), density.len());
    for (row, d) in pdf.iter().zip(density) {
        assert!((number(&row["density_all"]) - d.as_f64().unwrap()).abs() < 1e-12);
    }
    let fit = table("fits.csv")
        .into_iter()
        .find(|r| r["sample"] == "all" && r["model"] == "Eq11")
        .unwrap();
    assert!((number(&fit["beta"]) - json["pdf"]["fit"]["beta"].as_f64().unwrap()).abs() < 1e-12);
    assert_eq!(
        table("correlation.csv").len(),
        json["correlation"]["r"].as_array().unwrap().len()
    );
    for plot in ["pdf.svg", "correlation.svg"] {
        let svg = std::fs::read_to_string(out.join(plot)).unwrap();
        assert!(
            svg.contains("<svg") && (svg.contains("<polyline") || svg.contains("<circle")),
            "{plot} has curves"
        );
    }
    // An existing --out is refused, and a failed read creates nothing.
    bnp()
        .arg("analyze")
        .arg(&particles)
        .arg("--out")
        .arg(&out)
        .assert()
        .failure();
    let bad = dir.path().join("bad");
    bnp()
        .arg("analyze")
        .arg(lammps_sample("particles.dump"))
        .arg(&particles)
        .arg("--out")
        .arg(&bad)
        .assert()
        .failure();
    assert!(!bad.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}
