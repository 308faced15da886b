//! `impulse` mode: rapier's solver with the law's material, checked against the statics it
//! must reproduce exactly (weight on the base, overlaps under load), the pair restitution of
//! Eq. 9, and the Coulomb bound on the wall.

mod common;

use bnp::engine::{ContactKind, Engine, ImpulseEngine};
use bnp::scene::{restitution, Scene};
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
    println!("base force {mean:.6} against weight {weight:.6}");
    assert!(((mean - weight) / weight).abs() < 0.01, "base force {mean} != weight {weight}");

    // Each contact rests at the overlap where kn delta carries the weight above it: the
    // hook's rescaling gives the small-small, small-base and large-base pairs their own stiffness.
    engine.set_recording(true);
    engine.step().unwrap();
    let p = engine.particles();
    let m_small = p.mass[0];
    let m_large = p.mass[10];
    let kn = 2e5;
    for record in engine.contact_records().unwrap() {
        let expected = if record.kind == ContactKind::Base && record.i == 100 {
            m_large / kn
        } else {
            // Contact below sphere k carries the spheres from k up: ids k..=10.
            let above = 10 - record.i.max(record.j).min(10) + if record.kind == ContactKind::Base { 0 } else { 0 };
            let carried = if record.kind == ContactKind::Base { 10 } else { 11 - record.i.max(record.j) };
            let _ = above;
            carried as f64 * m_small / kn
        };
        println!(
            "{:?} {}-{}: overlap {:.4e}, expected {:.4e}, force {:.4e}",
            record.kind, record.i, record.j, record.overlap, expected, record.normal_force
        );
        assert!(
            ((record.overlap - expected) / expected).abs() < 0.02,
            "{:?} {}-{} overlap {} != {}",
            record.kind,
            record.i,
            record.j,
            record.overlap,
            expected
        );
    }
}

/// Drops one sphere of `species` on the base from 1 d0 up and returns the rebound speed over
/// the impact speed.
fn drop_restitution(dt: f64, substeps: usize) -> f64 {
    let mut scene = still_scene(vec![small(0)]);
    scene.run.substeps = substeps;
    let mut engine = impulse_engine(
        scene,
        vec![particle(1, "small", 0.5, Vector::new(0.0, 0.0, 1.5), Vector::ZERO)],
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
        println!("substeps {substeps}: e = {e:.5}, Eq. 9 gives {expected:.5}");
        assert!(((e - expected) / expected).abs() < 0.02);
    }
}

#[test]
fn two_spheres_collide_with_the_pair_restitution() {
    let scene = free_scene(vec![small(0)]);
    let v = 1.0;
    let mut engine = impulse_engine(
        scene,
        vec![
            particle(1, "small", 0.5, Vector::new(-0.6, 0.0, 5.0), Vector::new(v, 0.0, 0.0)),
            particle(2, "small", 0.5, Vector::new(0.6, 0.0, 5.0), Vector::new(-v, 0.0, 0.0)),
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
    println!("small-small e = {e:.5}, Eq. 9 gives {expected:.5}");
    assert!(((e - expected) / expected).abs() < 0.02);
    let momentum = p.momentum();
    assert!(momentum.length() < 1e-12, "momentum {momentum:?}");
}

#[test]
fn wall_friction_is_bounded_by_mu_wall_and_acts() {
    for mu_wall in [0.5, 0.1] {
        let mut scene = free_scene(vec![small(0)]);
        scene.wall.mu = mu_wall;
        // Thrown at the wall (+x) with backspin about z: the contact slides.
        let mut p = particle(1, "small", 0.5, Vector::new(5.0, 0.0, 5.0), Vector::new(2.0, 0.5, 0.0));
        p.spin = Vector::new(0.0, 0.0, 20.0);
        let mut engine = impulse_engine(scene, vec![p], 1e-3);
        engine.set_recording(true);
        let (mut touched, mut max_ratio) = (0, 0.0f64);
        for _ in 0..1000 {
            engine.step().unwrap();
            for r in engine.contact_records().unwrap() {
                assert_eq!(r.kind, ContactKind::Wall);
                touched += 1;
                let ratio = r.tangential_force / r.normal_force;
                println!("mu_wall {mu_wall}: Ft/Fn = {ratio:.6} (Fn {:.3})", r.normal_force);
                assert!(ratio <= mu_wall * (1.0 + 1e-9), "Ft/Fn {ratio} > mu_wall {mu_wall}");
                max_ratio = max_ratio.max(ratio);
            }
        }
        assert!(touched > 0, "the sphere never reached the wall");
        assert!(max_ratio > 0.99 * mu_wall, "friction never reached mu_wall: {max_ratio}");
    }
}
