//! Physics regression tests of the dem engine: friction and rolling, the Coulomb bound,
//! energy and momentum, static load, the moving wall, skin-independent trajectories, and the
//! contacts each recording level reports.

mod common;
use bnp::contact::law::contact_time;
use bnp::engine::{build_engine, ContactKind, DemEngine, Engine, PushingPair, Recording};
use bnp::scene::{load_scene, LoadedScene};
use common::*;
use rapier3d_f64::math::Vector;
use std::path::Path;

fn small_bed(overrides: &[&str]) -> LoadedScene {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    load_scene(
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/small_bed.toml"
        )),
        &overrides,
    )
    .expect("small bed loads")
}

#[test]
fn sliding_sphere_ends_rolling_at_five_sevenths_of_its_speed() {
    let mut scene = free_scene(vec![small(1)]);
    scene.gravity.g = 1.0;
    let v0 = 2.0;
    let m = 1.91 * std::f64::consts::PI / 6.0;
    // Start at the static overlap under its own weight so the normal force is steady.
    let z = 0.5 - m / scene.wall.kn;
    let mut e = engine(
        scene,
        vec![particle(
            1,
            "small",
            0.5,
            Vector::new(-3.0, 0.0, z),
            Vector::new(v0, 0.0, 0.0),
        )],
    );
    // Sliding lasts 2 v0 / (7 mu g) = 1.14 t0; run well past it.
    for _ in 0..(4.0 / e.dt()) as usize {
        e.step().unwrap();
    }
    let v = e.particles().velocity[0].x;
    let w = e.particles().spin[0].y;
    println!(
        "final v = {v:.6}, 5/7 v0 = {:.6}, w a = {:.6}; (v - 5/7 v0) / v0 = {:.1e}, (w a - v) / v0 = {:.1e}",
        5.0 / 7.0 * v0,
        w * 0.5,
        (v - 5.0 / 7.0 * v0) / v0,
        (w * 0.5 - v) / v0
    );
    // Measured 2.1e-13 and 1.1e-16 of v0.
    assert!((v - 5.0 / 7.0 * v0).abs() < 2e-12 * v0, "final speed {v}");
    assert!(
        (w * 0.5 - v).abs() < 2e-12 * v0,
        "rolling without slip: w a = {} vs v = {v}",
        w * 0.5
    );
}

#[test]
fn tangential_force_never_exceeds_the_coulomb_limit_in_a_shaken_bed() {
    let loaded = small_bed(&[]);
    let mut e = DemEngine::new(&loaded);
    e.set_recording(Recording::Full);
    let (mut checked, mut sliding) = (0usize, 0usize);
    for _ in 0..3000 {
        e.step().unwrap();
        for r in e.contact_records().unwrap() {
            // Table I: mu = mu_wall = 0.5.
            let limit = 0.5 * r.normal_force.abs();
            assert!(
                r.tangential_force <= limit * (1.0 + 1e-12) + 1e-12,
                "{r:?} exceeds mu |F_n| = {limit}"
            );
            checked += 1;
            sliding += (r.tangential_force > limit * (1.0 - 1e-9)) as usize;
        }
    }
    println!("{checked} contact-steps checked, {sliding} at the Coulomb limit");
    assert!(
        sliding > 100,
        "the shaken bed must have sliding contacts for the test to mean anything"
    );
}

/// A small frictionless, undamped bed bouncing in a still cylinder; returns the largest
/// relative energy error over `time` t0.
fn energy_error(steps_per_contact: f64, time: f64) -> f64 {
    let mut scene = free_scene(vec![small(40)]);
    scene.gravity.g = 1.0;
    scene.container.diameter = 4.0;
    scene.contact.gamma_n = 0.0;
    scene.contact.mu = 0.0;
    scene.wall.gamma_n = 0.0;
    scene.wall.gamma_t = 0.0;
    scene.wall.mu = 0.0;
    scene.run.dt = Some(contact_time(2e5, 0.0, 0.5) / steps_per_contact);
    let particles = bnp::prepare::lattice_bed(&scene, 7).unwrap();
    let mut e = engine(scene, particles);
    let e0 = e.mechanical_energy();
    let mut worst: f64 = 0.0;
    let steps = (time / e.dt()).round() as usize;
    let mut contact_steps = 0;
    for _ in 0..steps {
        e.step().unwrap();
        let s = e.summary();
        contact_steps += s.particle_contacts + s.base_contacts + s.wall_contacts;
        worst = worst.max((e.mechanical_energy() - e0).abs() / e0.abs());
    }
    assert!(
        contact_steps > 500,
        "the bed must collide: {contact_steps} contact-steps"
    );
    worst
}

#[test]
fn undamped_frictionless_bed_conserves_energy_over_1e5_steps() {
    let tc = contact_time(2e5, 0.0, 0.5);
    let error = energy_error(50.0, 1e5 * tc / 50.0);
    println!("relative energy error over 1e5 steps at dt = t_c/50: {error:.3e}");
    assert!(error < 1e-3, "energy error {error}");
}

#[test]
fn energy_error_shrinks_as_dt_squared() {
    // Over one t0 both step sizes follow the same collision sequence; over longer times the
    // bed is chaotic and each run samples different collisions, which hides the order.
    let coarse = energy_error(50.0, 1.0);
    let fine = energy_error(100.0, 1.0);
    let ratio = coarse / fine;
    println!("max relative energy error over 1 t0: t_c/50 {coarse:.3e}, t_c/100 {fine:.3e}, ratio {ratio:.2}");
    // Velocity Verlet is second order: halving dt divides the error by about 4.
    assert!(
        (3.0..5.5).contains(&ratio),
        "error ratio {ratio} for dt halved, expected ~4"
    );
}

#[test]
fn resting_column_puts_its_whole_weight_on_the_base() {
    let mut scene = free_scene(vec![small(8), large(1)]);
    scene.gravity.g = 1.0;
    let mut particles = vec![particle(
        1,
        "large",
        1.58,
        Vector::new(0.0, 0.0, 1.6),
        Vector::ZERO,
    )];
    for k in 0..8 {
        particles.push(particle(
            k + 2,
            "small",
            0.5,
            Vector::new(0.0, 0.0, 3.2 + 0.5 + k as f64 * 1.01),
            Vector::ZERO,
        ));
    }
    let mut e = engine(scene, particles);
    let weight: f64 = e.particles().mass.iter().sum();
    for _ in 0..(30.0 / e.dt()) as usize {
        e.step().unwrap();
    }
    let force = e.summary().base_force_z;
    println!(
        "base force {force:.6}, weight {weight:.6}, relative error {:.1e}",
        (force - weight) / weight
    );
    assert_eq!(e.summary().wall_contacts, 0);
    assert!(
        (force - weight).abs() < 5e-12 * weight, // measured 4.3e-13
        "base force {force} vs weight {weight}"
    );
}

#[test]
fn rising_wall_drags_a_sphere_pressed_against_it_with_mu_times_the_normal_force() {
    let mut scene = free_scene(vec![small(1)]);
    scene.vibration = Some(bnp::scene::VibrationParams {
        amplitude: 7.5,
        frequency: 0.107,
        ..Default::default()
    });
    scene.container.wall_moves = true;
    let radius = scene.container.diameter / 2.0;
    // At t = 0 the container moves up at A 2 pi f = 5.04; the sphere flies into the wall.
    let mut e = engine(
        scene,
        vec![particle(
            1,
            "small",
            0.5,
            Vector::new(radius - 0.51, 0.0, 20.0),
            Vector::new(1.0, 0.0, 0.0),
        )],
    );
    e.set_recording(Recording::Full);
    let mut impulse_z = 0.0;
    let mut contact_steps = 0;
    for _ in 0..200 {
        e.step().unwrap();
        for r in e.contact_records().unwrap() {
            assert_eq!(r.kind, ContactKind::Wall);
            let limit = 0.5 * r.normal_force.abs();
            assert!(
                (r.tangential_force - limit).abs() <= 1e-9 * limit.max(1.0),
                "sliding on the wall: {r:?}"
            );
            assert!(
                r.force.z > 0.0 || limit == 0.0,
                "the rising wall drags the sphere up: {r:?}"
            );
            impulse_z += r.force.z * e.dt();
            contact_steps += 1;
        }
    }
    assert!(contact_steps > 10);
    let m = e.particles().mass[0];
    let vz = e.particles().velocity[0].z;
    println!(
        "vz after the wall contact {vz:.6}, friction impulse / m {:.6}",
        impulse_z / m
    );
    assert!(vz > 0.1, "the sphere was dragged up");
    // Velocity Verlet's kicks add exactly the recorded forces (half from each step's two kicks),
    // so the vertical momentum gained equals the friction impulse up to the last half step.
    assert!((m * vz - impulse_z).abs() < 0.02 * impulse_z);
}

#[test]
fn skin_refresh_gives_the_same_trajectory_as_refreshing_every_step() {
    let mut with_skin = DemEngine::new(&small_bed(&["run.skin=0.3"]));
    let mut every_step = DemEngine::new(&small_bed(&["run.skin=0"]));
    with_skin.set_recording(Recording::Full);
    every_step.set_recording(Recording::Full);
    for step in 0..500 {
        with_skin.step().unwrap();
        every_step.step().unwrap();
        let contacts = |e: &DemEngine| {
            e.contact_records()
                .unwrap()
                .iter()
                .map(|r| (r.i, r.j))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            contacts(&with_skin),
            contacts(&every_step),
            "contact sets differ at step {step}"
        );
    }
    let worst = (0..with_skin.particles().len())
        .map(|i| (with_skin.particles().position[i] - every_step.particles().position[i]).length())
        .fold(0.0, f64::max);
    println!(
        "refreshes: skin {} vs every step {}; largest position difference {worst:e}",
        with_skin.refreshes(),
        every_step.refreshes()
    );
    assert!(with_skin.refreshes() < 100, "the skin must save refreshes");
    assert!(worst < 1e-9, "trajectories differ by {worst}");
}

#[test]
fn the_pair_finder_returns_exactly_the_pairs_within_the_skin() {
    // The candidate set equals the brute-force set of pairs closer than the skin, at the start
    // and right after refreshes once the shaken bed has moved (the list is rebuilt from the
    // positions of that step). Pairs within 1e-9 of the skin are left out of the comparison.
    let skin = 0.3;
    let loaded = small_bed(&["run.skin=0.3"]);
    let mut e = DemEngine::new(&loaded);
    let compare = |e: &DemEngine, when: &str| {
        let p = e.particles();
        let (mut brute, mut borderline) = (Vec::new(), Vec::new());
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let gap = (p.position[i] - p.position[j]).length() - p.radius[i] - p.radius[j];
                let pair = (i as u32, j as u32);
                if (gap - skin).abs() < 1e-9 {
                    borderline.push(pair);
                } else if gap < skin {
                    brute.push(pair);
                }
            }
        }
        let found: Vec<(u32, u32)> = e
            .candidate_pair_indices()
            .into_iter()
            .filter(|p| !borderline.contains(p))
            .collect();
        let missing: Vec<_> = brute
            .iter()
            .filter(|p| found.binary_search(p).is_err())
            .collect();
        let extra: Vec<_> = found
            .iter()
            .filter(|p| brute.binary_search(p).is_err())
            .collect();
        assert!(
            missing.is_empty() && extra.is_empty(),
            "{when}: the pair finder missed {} pairs within the skin (e.g. {:?}) and found {} beyond it (e.g. {:?})",
            missing.len(),
            missing.first(),
            extra.len(),
            extra.first()
        );
        println!(
            "{when}: {} candidate pairs, equal to brute force",
            found.len()
        );
    };
    compare(&e, "t = 0");
    // The tree of the first refresh is refitted at the next ones and built afresh after 25
    // refits: the list is checked on both sides of that rebuild.
    let checked_refreshes = [2, 3, 4, 27, 28];
    let mut checked = 0;
    for _ in 0..200_000 {
        let before = e.refreshes();
        e.step().unwrap();
        if e.refreshes() > before && checked_refreshes.contains(&e.refreshes()) {
            compare(
                &e,
                &format!("refresh {} at t = {:.4}", e.refreshes(), e.time()),
            );
            checked += 1;
            if checked == checked_refreshes.len() {
                break;
            }
        }
    }
    assert_eq!(
        checked,
        checked_refreshes.len(),
        "the shaken bed moved enough to refresh the list 28 times"
    );
}

/// The particle-particle records of `e`'s last step that push, as the pushing pairs they stand
/// for.
fn pushing_records(e: &dyn Engine) -> Vec<PushingPair> {
    let index = e.particles().index_by_id();
    e.contact_records()
        .unwrap()
        .iter()
        .filter(|r| r.kind == ContactKind::Particle && r.normal_force > 0.0)
        .map(|r| PushingPair {
            i: index.of(r.i) as u32,
            j: index.of(r.j) as u32,
            normal_force: r.normal_force,
        })
        .collect()
}

#[test]
fn pushing_pairs_are_the_records_that_push_at_either_recording_level() {
    for mode in ["dem", "impulse"] {
        let loaded = small_bed(&[&format!("run.mode=\"{mode}\"")]);
        let (mut full, mut pairs_only) = (build_engine(&loaded), build_engine(&loaded));
        full.set_recording(Recording::Full);
        pairs_only.set_recording(Recording::PushingPairs);
        let mut pushing = 0;
        for _ in 0..200 {
            full.step().unwrap();
            pairs_only.step().unwrap();
            let expected = pushing_records(full.as_ref());
            assert_eq!(full.pushing_pairs().unwrap(), &expected[..], "{mode}");
            assert_eq!(pairs_only.pushing_pairs().unwrap(), &expected[..], "{mode}");
            assert!(pairs_only.contact_records().is_none());
            pushing += expected.len();
        }
        println!("{mode}: {pushing} pushing pairs over 200 steps");
        assert!(pushing > 1000, "{mode}: the resting bed pushes");
        full.set_recording(Recording::Off);
        full.step().unwrap();
        assert!(full.pushing_pairs().is_none() && full.contact_records().is_none());
    }
}

#[test]
fn a_still_wall_reaches_below_the_lowest_base_and_holds_the_bed_through_a_cycle() {
    for mode in ["dem", "impulse"] {
        let loaded = small_bed(&[
            "container.wall_moves=false",
            &format!("run.mode=\"{mode}\""),
        ]);
        let (radius, amplitude) = (
            loaded.scene.container.diameter / 2.0,
            loaded.scene.vibration.as_ref().unwrap().amplitude,
        );
        let mut e = build_engine(&loaded);
        let steps = (loaded.scene.time_unit() / e.dt()).round() as u64;
        let mut lowest = f64::INFINITY;
        for _ in 0..steps {
            // The guards stop a run whose grains leave the container: none may.
            e.step().unwrap_or_else(|err| panic!("{mode}: {err}"));
            let p = e.particles();
            lowest = p.position.iter().map(|x| x.z).fold(lowest, f64::min);
            let widest = p
                .position
                .iter()
                .zip(&p.radius)
                .map(|(x, a)| x.x.hypot(x.y) + a)
                .fold(0.0, f64::max);
            assert!(
                widest < radius + 0.05,
                "{mode}: a grain at r + a = {widest}"
            );
        }
        println!("{mode}: lowest centre {lowest:.2} d0 with the base down to -{amplitude}");
        // The old still wall ended at z = 0: a grain whose centre is below -a was wholly
        // under it there.
        assert!(
            lowest < -0.5,
            "{mode}: the bed went down with the base, below where the wall used to end"
        );
    }
}
