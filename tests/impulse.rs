//! `impulse` mode: rapier's solver with the law's material, checked against the statics it
//! must reproduce exactly (weight on the base, overlaps under load), the pair restitution of
//! Eq. 9, and the Coulomb bound on the wall.

mod common;

use bnp::contact::law::restitution;
use bnp::engine::{ContactKind, Engine, ImpulseEngine, Recording};
use bnp::scene::Scene;
use common::*;
use rapier3d_f64::math::Vector;

/// A still container with gravity, Table I contact parameters.
fn still_scene(species: Vec<bnp::scene::SpeciesParams>) -> Scene {
    let mut scene = free_scene(species);
    scene.gravity.g = 1.0;
    scene
}

/// A column of small spheres standing on the base, and the large sphere beside it.
fn resting_column(count: usize) -> ImpulseEngine {
    let mut particles: Vec<_> = (0..count)
        .map(|k| {
            particle(
                k as i64 + 1,
                "small",
                0.5,
                Vector::new(0.0, 0.0, 0.5 + k as f64),
                Vector::ZERO,
            )
        })
        .collect();
    particles.push(particle(
        100,
        "large",
        1.58,
        Vector::new(3.0, 0.0, 1.58),
        Vector::ZERO,
    ));
    impulse_engine(still_scene(vec![small(0), large(0)]), particles, 1e-3)
}

#[test]
fn resting_column_presses_on_the_base_with_its_weight_and_the_law_s_overlaps() {
    let mut engine = resting_column(10);
    let weight: f64 = engine.particles().mass.iter().sum();
    let (mut force, mut samples) = (0.0, 0);
    for step in 0..4000 {
        engine.step().expect("resting column stays physical");
        if step >= 3000 {
            force += engine.summary().base_force_z;
            samples += 1;
        }
    }
    let mean = force / samples as f64;
    println!(
        "base force {mean:.6} against weight {weight:.6}, relative error {:.1e}",
        (mean - weight) / weight
    );
    assert!(
        ((mean - weight) / weight).abs() < 1e-12, // measured 2.2e-14
        "base force {mean} != weight {weight}"
    );

    // Each contact of the column rests at the overlap where kn delta carries the spheres
    // above it: the contact below sphere k (ids 1..=10, bottom up) carries 11 - k of them.
    engine.set_recording(Recording::Full);
    engine.step().unwrap();
    let m_small = engine.particles().mass[0];
    let records = engine.contact_records().unwrap();
    let column: Vec<_> = records.iter().filter(|r| r.i != 100).collect();
    assert_eq!(column.len(), 10, "every column contact carries load");
    for record in column {
        let upper = if record.kind == ContactKind::Base {
            1
        } else {
            record.i.max(record.j)
        };
        let expected = (11 - upper) as f64 * m_small / 2e5;
        println!(
            "{:?} {}-{}: overlap {:.5e}, kn delta = weight above gives {:.5e}, relative error {:.1e}",
            record.kind, record.i, record.j, record.overlap, expected, (record.overlap - expected) / expected
        );
        // Measured up to 1.8e-10 (the column's top pair, the smallest overlap).
        assert!(((record.overlap - expected) / expected).abs() < 2e-9);
    }
}

#[test]
fn heavy_sphere_settles_to_the_law_s_overlap_on_the_base() {
    // The large sphere's pair is 447 times off the solver's reference mass, so its
    // penetration is rescaled the most; it relaxes to kn delta = m g on a time scale of ~1 t0.
    let mut scene = still_scene(vec![large(0)]);
    scene.run.substeps = 1;
    let mut engine = impulse_engine(
        scene,
        vec![particle(
            1,
            "large",
            1.58,
            Vector::new(0.0, 0.0, 1.58),
            Vector::ZERO,
        )],
        1e-3,
    );
    let expected = engine.particles().mass[0] / 2e5;
    let mut relaxed_at = None;
    for _ in 0..12000 {
        engine.step().unwrap();
        let overlap = 1.58 - engine.particles().position[0].z;
        if relaxed_at.is_none() && overlap > (1.0 - (-1.0f64).exp()) * expected {
            relaxed_at = Some(engine.time());
        }
    }
    let overlap = 1.58 - engine.particles().position[0].z;
    println!(
        "large on base: overlap {overlap:.5e}, m g / kn = {expected:.5e}, relative error {:.1e}, 1/e relaxation time {:.2} t0",
        (overlap - expected) / expected,
        relaxed_at.unwrap_or(f64::NAN)
    );
    assert!(
        ((overlap - expected) / expected).abs() < 4e-4,
        "measured 3.4e-5"
    );
}

/// Drops one sphere of `species` on the base from 1 d0 up and returns the rebound speed over
/// the impact speed.
fn drop_restitution(dt: f64, substeps: usize) -> f64 {
    let mut scene = still_scene(vec![small(0)]);
    scene.run.substeps = substeps;
    let mut engine = impulse_engine(
        scene,
        vec![particle(
            1,
            "small",
            0.5,
            Vector::new(0.0, 0.0, 1.5),
            Vector::ZERO,
        )],
        dt,
    );
    let (mut impact, mut rebound) = (0.0f64, 0.0f64);
    for _ in 0..(3.0 / dt) as usize {
        engine.step().unwrap();
        let vz = engine.particles().velocity[0].z;
        if rebound == 0.0 {
            impact = impact.min(vz);
        }
        if vz > 0.0 {
            rebound = rebound.max(vz);
        }
    }
    rebound / -impact
}

#[test]
fn dropped_sphere_rebounds_with_the_pair_restitution() {
    let m = small(1).mass_of(1.0);
    let expected = restitution(2e5, 40.0, m);
    for substeps in [1, 4] {
        let e = drop_restitution(1e-3, substeps);
        println!(
            "substeps {substeps}: e = {e:.5}, Eq. 9 gives {expected:.5}, relative error {:.1e}",
            (e - expected) / expected
        );
        assert!(
            ((e - expected) / expected).abs() < 1e-12,
            "measured 2.6e-16"
        );
    }
}

#[test]
fn two_spheres_collide_with_the_pair_restitution() {
    let scene = free_scene(vec![small(0)]);
    let v = 1.0;
    let mut engine = impulse_engine(
        scene,
        vec![
            particle(
                1,
                "small",
                0.5,
                Vector::new(-0.6, 0.0, 5.0),
                Vector::new(v, 0.0, 0.0),
            ),
            particle(
                2,
                "small",
                0.5,
                Vector::new(0.6, 0.0, 5.0),
                Vector::new(-v, 0.0, 0.0),
            ),
        ],
        1e-3,
    );
    for _ in 0..500 {
        engine.step().unwrap();
    }
    let p = engine.particles();
    let e = (p.velocity[1].x - p.velocity[0].x) / (2.0 * v);
    let m = p.mass[0];
    let expected = restitution(2e5, 40.0, 0.5 * m);
    println!(
        "small-small e = {e:.5}, Eq. 9 gives {expected:.5}, relative error {:.1e}",
        (e - expected) / expected
    );
    assert!(
        ((e - expected) / expected).abs() < 1e-12,
        "measured 2.5e-16"
    );
    let momentum = p.momentum();
    assert!(momentum.length() < 1e-12, "momentum {momentum:?}");
}

/// Peak Ft/Fn of a small sphere thrown spinning at the wall (no gravity: one bounce).
fn wall_bounce_peak_ratio(mu_wall: f64, substeps: usize) -> f64 {
    let mut scene = free_scene(vec![small(0)]);
    scene.wall.mu = mu_wall;
    scene.run.substeps = substeps;
    let mut p = particle(
        1,
        "small",
        0.5,
        Vector::new(5.0, 0.0, 5.0),
        Vector::new(2.0, 0.5, 0.0),
    );
    p.spin = Vector::new(0.0, 0.0, 20.0);
    let mut engine = impulse_engine(scene, vec![p], 1e-3);
    engine.set_recording(Recording::Full);
    let mut ratios = Vec::new();
    for _ in 0..1000 {
        engine.step().unwrap();
        for r in engine.contact_records().unwrap() {
            assert_eq!(r.kind, ContactKind::Wall);
            ratios.push(r.tangential_force / r.normal_force);
        }
    }
    assert!(!ratios.is_empty(), "the sphere never reached the wall");
    ratios.into_iter().fold(0.0, f64::max)
}

#[test]
fn wall_friction_is_bounded_by_mu_wall_and_acts() {
    for mu_wall in [0.5, 0.1, 0.0] {
        // rapier solves friction against each substep's normal impulse, and the restitution
        // impulse after the substeps carries none: with 4 substeps a sliding bounce reaches
        // mu_wall / (1 + e) of the whole normal impulse, with 1 substep about half of that.
        let e = restitution(2e5, 40.0, small(1).mass_of(1.0));
        for substeps in [1, 4] {
            let peak = wall_bounce_peak_ratio(mu_wall, substeps);
            println!(
                "bounce, mu_wall {mu_wall}, {substeps} substeps: peak Ft/Fn {peak:.5}, mu_wall/(1+e) = {:.5}",
                mu_wall / (1.0 + e)
            );
            assert!(peak <= mu_wall * (1.0 + 1e-9));
            let reached = if substeps == 4 { 0.9 } else { 0.3 };
            assert!(peak >= reached * mu_wall / (1.0 + e));
        }

        // Sliding on the base (wall material) with gravity: Ft = mu_wall Fn while it slides.
        let mut scene = still_scene(vec![small(0)]);
        scene.wall.mu = mu_wall;
        let slider = particle(
            1,
            "small",
            0.5,
            Vector::new(0.0, 0.0, 0.5 - 5e-6),
            Vector::new(1.0, 0.0, 0.0),
        );
        let mut engine = impulse_engine(scene, vec![slider], 1e-3);
        engine.set_recording(Recording::Full);
        for _ in 0..20 {
            engine.step().unwrap();
        }
        let r = engine.contact_records().unwrap()[0];
        let p = engine.particles();
        let slip = p.velocity[0].x - 0.5 * p.spin[0].y;
        println!(
            "sliding, mu_wall {mu_wall}: Ft/Fn {:.6}, slip speed {slip:.4}",
            r.tangential_force / r.normal_force
        );
        assert!(slip > 0.1, "still sliding");
        assert!((r.tangential_force - mu_wall * r.normal_force).abs() <= 1e-9 * r.normal_force);
    }
}

#[test]
fn an_impulse_run_writes_contacts_that_bnp_analyze_reads() {
    let out = tempfile::tempdir().unwrap();
    let run = out.path().join("run");
    let root = env!("CARGO_MANIFEST_DIR");
    assert_cmd::Command::cargo_bin("bnp")
        .unwrap()
        .current_dir(root)
        .args([
            "run",
            "scenes/small_bed.toml",
            "--quiet",
            "--set",
            "run.mode=impulse",
        ])
        .args([
            "--set",
            "run.cycles=0.005",
            "--set",
            "run.snapshots=[0.005]",
            "--out",
        ])
        .arg(&run)
        .assert()
        .success();
    let snapshot = run.join("snapshots/particles_0.005.csv");
    let output = assert_cmd::Command::cargo_bin("bnp")
        .unwrap()
        .args(["analyze", "--json"])
        .arg(&snapshot)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let coordination = report["coordination"].as_f64().unwrap();
    println!("impulse snapshot: coordination {coordination}");
    // The resting bed's contacts (about 4 per particle) all carry impulse.
    assert!(coordination > 3.0 && coordination < 6.0, "{coordination}");
}

/// The packed small bed at rest for 1 t0: impulse mode's contacts settle to the law's
/// overlaps, as `dem`'s do. (Leaving common-sphere pairs to rapier's own material and contact
/// recycling, without the hook, once doubled them: +115% instead of +3%.)
#[test]
fn the_resting_bed_s_overlaps_in_impulse_mode_are_the_law_s() {
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml");
    let mean_overlap = |mode: &str, dt: &str| {
        let overrides = [format!("run.mode=\"{mode}\""), format!("run.dt={dt}")];
        let loaded = bnp::scene::load_scene(&scene, &overrides).unwrap();
        bnp::bench::tradeoff::resting_bed(&loaded, 1.0).1
    };
    let (dem, impulse) = (mean_overlap("dem", "2e-4"), mean_overlap("impulse", "5e-3"));
    println!("mean overlap: dem {dem:.4e}, impulse {impulse:.4e}");
    assert!(
        ((impulse - dem) / dem).abs() < 0.1,
        "impulse {impulse:e} against dem {dem:e}"
    );
}
