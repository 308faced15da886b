//! Restitution (Eq. 9) and contact time (Eq. 10) of single collisions, linear law, and the
//! Hertzian contact-time scaling.

mod common;
use bnp::engine::Engine;
use bnp::scene::ForceModel;
use common::*;
use rapier3d_f64::math::Vector;

/// Eq. 10 as the paper writes it, the oracle of these tests (bnp's own `contact::law` is
/// checked against it, not used by it): t_c = pi (kn / m_eff - gamma_n^2 / 4)^(-1/2).
fn eq10_contact_time(kn: f64, gamma_n: f64, m_eff: f64) -> f64 {
    std::f64::consts::PI / (kn / m_eff - gamma_n * gamma_n / 4.0).sqrt()
}

/// Eq. 9 as the paper writes it: e_n = exp(-gamma_n t_c / 2).
fn eq9_restitution(kn: f64, gamma_n: f64, m_eff: f64) -> f64 {
    (-gamma_n * eq10_contact_time(kn, gamma_n, m_eff) / 2.0).exp()
}

/// Table I's values (the paper's and the brief's reference numbers: small-small t_c =
/// 4.970e-3, e_n = 0.9054; small-wall t_c = 7.032e-3, e_n = 0.8688) to their last digit, and
/// bnp's Eqs. 9-10 equal to the oracle's on the bounded-damping range the engine uses.
#[test]
fn eqs_9_and_10_give_table_i_and_bnp_s_law_gives_them() {
    let m_small = 1.91 * std::f64::consts::PI / 6.0;
    let half = |last_digit: f64| 0.5 * last_digit;
    assert!((eq10_contact_time(2e5, 40.0, 0.5 * m_small) - 4.970e-3).abs() <= half(1e-6));
    assert!((eq9_restitution(2e5, 40.0, 0.5 * m_small) - 0.9054).abs() <= half(1e-4));
    assert!((eq10_contact_time(2e5, 40.0, m_small) - 7.032e-3).abs() <= half(1e-6));
    assert!((eq9_restitution(2e5, 40.0, m_small) - 0.8688).abs() <= half(1e-4));
    for kn in [1e4, 2e5, 2e6] {
        for gamma_n in [0.0, 25.0, 40.0, 80.0] {
            // Underdamped pairs only: Eqs. 9-10 hold there (bnp returns the undamped half
            // period of an overdamped pair, which the time-step check uses).
            for m_eff in [0.25, 0.5, 1.0, 223.7]
                .into_iter()
                .filter(|m| kn / m > gamma_n * gamma_n / 4.0)
            {
                let (tc, e) = (
                    bnp::contact::law::contact_time(kn, gamma_n, m_eff),
                    bnp::contact::law::restitution(kn, gamma_n, m_eff),
                );
                let (tc_oracle, e_oracle) = (
                    eq10_contact_time(kn, gamma_n, m_eff),
                    eq9_restitution(kn, gamma_n, m_eff),
                );
                assert!(
                    (tc / tc_oracle - 1.0).abs() < 1e-14,
                    "kn {kn} gamma {gamma_n} m {m_eff}"
                );
                assert!(
                    (e / e_oracle - 1.0).abs() < 1e-14,
                    "kn {kn} gamma {gamma_n} m {m_eff}"
                );
            }
        }
    }
}

/// Step that resolves a contact of duration t_c with 50 steps.
fn set_dt(scene: &mut bnp::scene::Scene, tc: f64) {
    scene.run.dt = Some(tc / 50.0);
}

fn assert_close(what: &str, measured: f64, expected: f64, relative: f64) {
    let error = (measured - expected).abs() / expected;
    println!(
        "{what}: measured {measured:.6e}, expected {expected:.6e}, error {:.3}% ({error:.1e})",
        error * 100.0
    );
    assert!(
        error < relative,
        "{what}: measured {measured}, expected {expected} (error {error:.2e} > {relative})"
    );
}

#[test]
fn small_pair_head_on_matches_eqs_9_and_10() {
    let mut scene = free_scene(vec![small(2)]);
    let tc = eq10_contact_time(2e5, 40.0, 0.5);
    set_dt(&mut scene, tc);
    let v = 0.5;
    let mut e = engine(
        scene,
        vec![
            particle(
                1,
                "small",
                0.5,
                Vector::new(-0.51, 0.0, 5.0),
                Vector::new(v, 0.0, 0.0),
            ),
            particle(
                2,
                "small",
                0.5,
                Vector::new(0.51, 0.0, 5.0),
                Vector::new(-v, 0.0, 0.0),
            ),
        ],
    );
    let measured = measure_contact(
        &mut e,
        |e| 1.0 - (e.particles().position[0] - e.particles().position[1]).length(),
        10_000,
    );
    for _ in 0..20 {
        e.step().unwrap();
    }
    let after = e.particles().velocity[1].x - e.particles().velocity[0].x;
    // Bounds about 10x the measured errors (1.1e-3 and 3.8e-4, dt = t_c/50).
    assert_close("small-small t_c", measured, tc, 0.011);
    assert_close(
        "small-small e_n",
        after / (2.0 * v),
        eq9_restitution(2e5, 40.0, 0.5),
        0.004,
    );
    assert!((tc - 4.970e-3).abs() < 1e-6, "Table I small-small t_c");
}

#[test]
fn large_small_pair_matches_eqs_9_and_10() {
    let mut scene = free_scene(vec![small(1), large(1)]);
    let m_small = 1.91 * std::f64::consts::PI / 6.0;
    let m_large = 13.54 * std::f64::consts::PI * 3.16f64.powi(3) / 6.0;
    let m_eff = m_small * m_large / (m_small + m_large);
    let tc = eq10_contact_time(2e5, 40.0, m_eff);
    set_dt(&mut scene, tc);
    let mut e = engine(
        scene,
        vec![
            particle(1, "large", 1.58, Vector::new(0.0, 0.0, 5.0), Vector::ZERO),
            particle(
                2,
                "small",
                0.5,
                Vector::new(2.1, 0.0, 5.0),
                Vector::new(-1.0, 0.0, 0.0),
            ),
        ],
    );
    let measured = measure_contact(
        &mut e,
        |e| 2.08 - (e.particles().position[0] - e.particles().position[1]).length(),
        10_000,
    );
    for _ in 0..20 {
        e.step().unwrap();
    }
    let after = e.particles().velocity[1].x - e.particles().velocity[0].x;
    let expected_e = eq9_restitution(2e5, 40.0, m_eff);
    // Bounds about 10x the measured errors (1.6e-3 and 6.2e-4).
    assert_close("large-small t_c", measured, tc, 0.016);
    assert_close("large-small e_n", after / 1.0, expected_e, 0.006);
    assert!(
        (expected_e - 0.869).abs() < 1e-3,
        "Table I: large-small e_n = 0.869, got {expected_e}"
    );
    assert!((m_large - 223.7).abs() < 0.1, "Table I large mass");
}

#[test]
fn small_sphere_on_the_base_uses_wall_parameters() {
    let mut scene = free_scene(vec![small(1)]);
    // Wall values unlike the particle ones, so a base that used the particle law would fail.
    scene.wall.kn = 1.2e5;
    scene.wall.gamma_n = 25.0;
    scene.contact.kn = 5e5;
    scene.contact.gamma_n = 80.0;
    let m = 1.91 * std::f64::consts::PI / 6.0;
    let tc = eq10_contact_time(1.2e5, 25.0, m);
    let particle_tc = eq10_contact_time(5e5, 80.0, m);
    assert!(
        (tc - particle_tc).abs() > 0.2 * tc,
        "the two laws are told apart"
    );
    let tc_min = tc.min(scene.time_step_limits().tc_min);
    set_dt(&mut scene, tc_min);
    let mut e = engine(
        scene,
        vec![particle(
            1,
            "small",
            0.5,
            Vector::new(0.0, 0.0, 0.52),
            Vector::new(0.0, 0.0, -1.0),
        )],
    );
    let measured = measure_contact(&mut e, |e| 0.5 - e.particles().position[0].z, 10_000);
    for _ in 0..20 {
        e.step().unwrap();
    }
    // Bounds about 10x the measured errors (4.1e-4 and 4.0e-4).
    assert_close("small-base t_c", measured, tc, 0.004);
    assert_close(
        "small-base e_n",
        e.particles().velocity[0].z,
        eq9_restitution(1.2e5, 25.0, m),
        0.004,
    );
    // Eqs. 9-10 give Table I's small-wall numbers.
    let table_tc = eq10_contact_time(2e5, 40.0, m);
    assert!(
        (table_tc - 7.032e-3).abs() < 1e-5 && (eq9_restitution(2e5, 40.0, m) - 0.8688).abs() < 1e-3
    );
}

#[test]
fn small_sphere_on_the_cylinder_wall_uses_wall_parameters() {
    let mut scene = free_scene(vec![small(1)]);
    // Different wall values from the particle ones, so using the wrong set would show.
    scene.wall.kn = 1e5;
    scene.wall.gamma_n = 30.0;
    scene.contact.kn = 4e5;
    let m = 1.91 * std::f64::consts::PI / 6.0;
    let tc = eq10_contact_time(1e5, 30.0, m);
    let tc_min = tc.min(scene.time_step_limits().tc_min);
    set_dt(&mut scene, tc_min);
    let radius = scene.container.diameter / 2.0;
    let mut e = engine(
        scene,
        vec![particle(
            1,
            "small",
            0.5,
            Vector::new(radius - 0.52, 0.0, 5.0),
            Vector::new(1.0, 0.0, 0.0),
        )],
    );
    let measured = measure_contact(
        &mut e,
        |e| e.particles().position[0].x + 0.5 - radius,
        20_000,
    );
    for _ in 0..20 {
        e.step().unwrap();
    }
    // Bounds about 10x the measured errors (5.5e-4 and 1.2e-3).
    assert_close("small-wall t_c", measured, tc, 0.006);
    assert_close(
        "small-wall e_n",
        -e.particles().velocity[0].x,
        eq9_restitution(1e5, 30.0, m),
        0.012,
    );
}

#[test]
fn free_pair_collision_conserves_momentum_to_round_off() {
    let mut scene = free_scene(vec![small(1), large(1)]);
    scene.run.dt = Some(1e-4);
    let mut e = engine(
        scene,
        vec![
            particle(
                1,
                "large",
                1.58,
                Vector::new(0.0, 0.0, 5.0),
                Vector::new(0.1, 0.0, 0.0),
            ),
            particle(
                2,
                "small",
                0.5,
                Vector::new(2.1, 0.3, 5.2),
                Vector::new(-1.0, 0.05, 0.0),
            ),
        ],
    );
    let before = e.particles().momentum();
    let mut touched = false;
    for _ in 0..2000 {
        e.step().unwrap();
        touched |= e.summary().particle_contacts > 0;
    }
    assert!(touched, "the spheres must collide");
    let drift = (e.particles().momentum() - before).length() / before.length();
    println!("relative momentum drift {drift:e}");
    assert!(drift < 1e-13, "momentum drift {drift}");
}

#[test]
fn hertzian_contact_time_scales_as_speed_to_the_minus_one_fifth() {
    let speeds = [0.25, 1.0, 4.0];
    let mut times = Vec::new();
    for v in speeds {
        let mut scene = free_scene(vec![small(2)]);
        scene.contact.model = ForceModel::Hertz;
        scene.contact.gamma_n = 0.0;
        scene.contact.mu = 0.0;
        scene.run.dt = Some(eq10_contact_time(2e5, 0.0, 0.5) / 200.0);
        let mut e = engine(
            scene,
            vec![
                particle(
                    1,
                    "small",
                    0.5,
                    Vector::new(-0.51, 0.0, 5.0),
                    Vector::new(v / 2.0, 0.0, 0.0),
                ),
                particle(
                    2,
                    "small",
                    0.5,
                    Vector::new(0.51, 0.0, 5.0),
                    Vector::new(-v / 2.0, 0.0, 0.0),
                ),
            ],
        );
        times.push(measure_contact(
            &mut e,
            |e| 1.0 - (e.particles().position[0] - e.particles().position[1]).length(),
            100_000,
        ));
        // Undamped: the pair separates at the speed it met.
        let after = e.particles().velocity[1].x - e.particles().velocity[0].x;
        assert!(
            (after - v).abs() < 1e-3 * v,
            "elastic Hertz collision: {after} vs {v}"
        );
    }
    // Least-squares slope of ln t_c against ln v.
    let (xs, ys): (Vec<f64>, Vec<f64>) = speeds
        .iter()
        .zip(&times)
        .map(|(v, t)| (v.ln(), t.ln()))
        .unzip();
    let (mx, my) = (xs.iter().sum::<f64>() / 3.0, ys.iter().sum::<f64>() / 3.0);
    let slope = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    println!("Hertz contact times {times:?}, slope {slope:.5}");
    assert!((slope + 0.2).abs() < 0.005, "slope {slope}, expected -1/5");
}

/// Undamped Hertzian contact time: m_eff delta'' = -(kn / sqrt(d)) delta^(3/2) gives
/// delta_max = (5 m_eff v^2 sqrt(d) / (4 kn))^(2/5) and t_c = 2 (delta_max / v) I with
/// I = int_0^1 (1 - x^(5/2))^(-1/2) dx, computed here by Simpson's rule after x = 1 - s^2
/// (which removes the end-point singularity); I = 1.4716.
fn hertz_contact_time(kn: f64, m_eff: f64, d: f64, v: f64) -> f64 {
    let integrand = |s: f64| {
        if s == 0.0 {
            2.0 / 2.5f64.sqrt()
        } else {
            2.0 * s / (1.0 - (1.0 - s * s).powf(2.5)).sqrt()
        }
    };
    let n = 20_000;
    let h = 1.0 / n as f64;
    let integral = (0..=n)
        .map(|k| {
            let weight = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            weight * integrand(k as f64 * h)
        })
        .sum::<f64>()
        * h
        / 3.0;
    assert!((integral - 1.4716).abs() < 1e-4, "I = {integral}");
    let delta_max = (5.0 * m_eff * v * v * d.sqrt() / (4.0 * kn)).powf(0.4);
    2.0 * delta_max / v * integral
}

#[test]
fn hertzian_contact_times_match_the_analytic_value_for_every_contact_length() {
    // Each kind of contact has its own Hertz length d (a_i + a_j, or 2 a_i against a wall)
    // and mass; the wall law its own kn. A wrong length or stiffness moves t_c by > 5%.
    let (m_small, m_large) = (1.91 * std::f64::consts::PI / 6.0, large(1).mass_of(3.16));
    let (kn, kn_wall, v) = (2e5, 5e4, 1.0);
    let scene = |species| {
        let mut scene = free_scene(species);
        scene.contact.model = ForceModel::Hertz;
        scene.contact.gamma_n = 0.0;
        scene.contact.mu = 0.0;
        scene.contact.kn = kn;
        scene.wall.kn = kn_wall;
        scene.wall.gamma_n = 0.0;
        scene.wall.mu = 0.0;
        scene.run.dt = Some(eq10_contact_time(2e5, 0.0, 0.5) / 400.0);
        scene
    };
    let at = |x: f64, z: f64| Vector::new(x, 0.0, z);
    // small-large pair, head on at relative speed v.
    let mut e = engine(
        scene(vec![small(1), large(1)]),
        vec![
            particle(1, "small", 0.5, at(-2.09, 5.0), Vector::new(v, 0.0, 0.0)),
            particle(2, "large", 1.58, at(0.0, 5.0), Vector::ZERO),
        ],
    );
    let measured = measure_contact(
        &mut e,
        |e| 2.08 - (e.particles().position[0] - e.particles().position[1]).length(),
        200_000,
    );
    let m_eff = m_small * m_large / (m_small + m_large);
    assert_close(
        "Hertz small-large t_c",
        measured,
        hertz_contact_time(kn, m_eff, 2.08, v),
        1e-6, // measured 9.9e-8
    );
    // small and large spheres against the base (wall law, d = 2a, m_eff = m).
    for (name, radius, mass, species) in [
        ("small", 0.5, m_small, small(1)),
        ("large", 1.58, m_large, large(1)),
    ] {
        let mut e = engine(
            scene(vec![species]),
            vec![particle(
                1,
                name,
                radius,
                at(0.0, radius + 0.01),
                Vector::new(0.0, 0.0, -v),
            )],
        );
        let measured = measure_contact(&mut e, |e| radius - e.particles().position[0].z, 200_000);
        let expected = hertz_contact_time(kn_wall, mass, 2.0 * radius, v);
        // Measured 4.4e-8 (small) and 3.6e-10 (large).
        assert_close(&format!("Hertz {name}-base t_c"), measured, expected, 1e-6);
    }
}
