//! Rigid bodies of any shape (design §15) in the dem engine, against analytic results: at rest
//! on a plane, sliding and rolling down an incline, torque-free rotation and the flip of a
//! body spun about its intermediate axis, a ball-shaped body against the same sphere as a
//! particle, and the momentum of a bed a cube falls on.

mod common;
use bnp::engine::{DemEngine, Engine};
use bnp::scene::{LoadedScene, Scene};
use common::*;
use rapier3d_f64::math::Vector;
use std::path::Path;

/// A still scene of bodies alone (the species' counts 0) with boundaries and bodies as TOML.
fn body_scene(extra: &str) -> Scene {
    let text = format!(
        "[run]\nduration = 20\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 0\n{extra}"
    );
    Scene::from_toml_str(&text, Path::new("bodies.toml")).expect("scene parses")
}

fn body_engine(extra: &str) -> DemEngine {
    let scene = body_scene(extra);
    DemEngine::new(&LoadedScene::from_parts(scene, Vec::new()).expect("scene is valid"))
}

/// The same scene in `impulse` mode (rapier's solver).
fn impulse_body_engine(extra: &str) -> bnp::engine::ImpulseEngine {
    let mut scene = body_scene(extra);
    scene.run.mode = bnp::Mode::Impulse;
    let loaded = LoadedScene::from_parts(scene, Vec::new()).expect("scene is valid");
    bnp::engine::ImpulseEngine::new(&loaded)
}

/// A plane through the origin tilted by `theta` about y (down the slope is +x), and its unit
/// normal.
fn incline(theta: f64) -> (String, Vector) {
    let n = Vector::new(theta.sin(), 0.0, theta.cos());
    (
        format!(
            "[[boundary]]\nname = \"ramp\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [{}, 0, {}]\n",
            n.x, n.z
        ),
        n,
    )
}

/// `[[body]]` TOML of a body named `nut`: its shape keys, density 2, centre `at`, turned by
/// `axis_angle` (about y).
fn body(shape: &str, at: Vector, turned: f64) -> String {
    format!(
        "[[body]]\nname = \"nut\"\n{shape}\ndensity = 2.0\nposition = [{}, {}, {}]\naxis_angle = [0, 1, 0, {turned}]\n",
        at.x, at.y, at.z
    )
}

fn nut(e: &dyn Engine) -> (bnp::body::RigidState, Vector) {
    let view = e.bodies().expect("the scene has a body");
    (view.states[0], view.boundary_force[0])
}

/// Steps until `until`, sampling the body's distance along `down` after `from`.
fn slope_samples(e: &mut dyn Engine, down: Vector, (from, until): (f64, f64)) -> Vec<(f64, f64)> {
    let mut samples = Vec::new();
    while e.time() < until {
        e.step().expect("step");
        if e.time() >= from {
            samples.push((e.time(), nut(e).0.position.dot(down)));
        }
    }
    samples
}

#[test]
fn a_cuboid_and_a_cylinder_rest_on_a_plane_under_exactly_their_weight() {
    let (plane, _) = incline(0.0);
    let shapes = [
        (
            "cuboid",
            "shape = \"cuboid\"\nsize = [1.0, 2.0, 3.0]",
            1.5,
            0.0,
        ),
        // On its side: the axis (the body's z) turned to x.
        (
            "cylinder on its side",
            "shape = \"cylinder\"\nradius = 0.5\nlength = 2.0",
            0.5,
            std::f64::consts::FRAC_PI_2,
        ),
        (
            "cylinder on its face",
            "shape = \"cylinder\"\nradius = 0.5\nlength = 2.0",
            1.0,
            0.0,
        ),
    ];
    for (what, keys, half_height, turned) in shapes {
        let mut e = body_engine(&format!(
            "[damping]\nbackground = 0.5\n{plane}{}",
            body(keys, Vector::new(0.0, 0.0, half_height), turned)
        ));
        let weight = e.bodies().unwrap().bodies[0].inertia.mass;
        while e.time() < 20.0 {
            e.step().expect("step");
        }
        let (settled, _) = nut(&e);
        while e.time() < 120.0 {
            e.step().expect("step");
        }
        let (state, force) = nut(&e);
        let creep = (state.position - settled.position).length();
        println!(
            "{what}: plane force {:.12} against weight {weight:.12}, creep over 100 t0 {creep:.1e}",
            force.z
        );
        assert!(
            ((force.z - weight) / weight).abs() < 1e-9,
            "{what}: {force:?} against {weight}"
        );
        assert!(
            force.x.abs() + force.y.abs() < 1e-9 * weight,
            "{what}: {force:?}"
        );
        assert!(creep < 1e-9, "{what} crept {creep}");
    }
}

#[test]
fn a_cuboid_slides_down_a_steep_incline_at_g_sin_minus_mu_cos() {
    // mu_wall = 0.5 (Table I) and tan(40 deg) = 0.84: it slides.
    let theta = 40f64.to_radians();
    let (plane, n) = incline(theta);
    let mut e = body_engine(&format!(
        "{plane}{}",
        body(
            "shape = \"cuboid\"\nsize = [1.0, 1.0, 0.5]",
            0.25 * n,
            theta
        )
    ));
    let down = Vector::new(theta.cos(), 0.0, -theta.sin());
    let a = quadratic_acceleration(&slope_samples(&mut e, down, (2.0, 10.0)));
    let expected = theta.sin() - 0.5 * theta.cos();
    println!("sliding cuboid: a = {a:.10}, expected {expected:.10}");
    assert!(
        ((a - expected) / expected).abs() < 1e-6,
        "a = {a}, expected {expected}"
    );
    // It slides flat: no turn.
    assert!((nut(&e).0.angular_momentum).length() < 1e-6);
}

#[test]
fn a_cylinder_rolls_at_two_thirds_and_a_ball_at_five_sevenths_of_g_sin_theta() {
    // Rolling without slip needs tan(theta) below 3 mu (cylinder) and (7/2) mu (ball).
    let theta = 20f64.to_radians();
    let (plane, n) = incline(theta);
    let cases = [
        // The cylinder's axis (its z) along y, across the slope.
        (
            "cylinder",
            "shape = \"cylinder\"\nradius = 0.5\nlength = 2.0",
            2.0 / 3.0,
            ("1, 0, 0", std::f64::consts::FRAC_PI_2),
        ),
        (
            "ball",
            "shape = \"ball\"\nradius = 0.5",
            5.0 / 7.0,
            ("0, 1, 0", 0.0),
        ),
    ];
    for (what, keys, fraction, (axis, angle)) in cases {
        let text = format!(
            "{plane}[[body]]\nname = \"nut\"\n{keys}\ndensity = 2.0\nposition = [{}, 0, {}]\naxis_angle = [{axis}, {angle}]\n",
            0.5 * n.x, 0.5 * n.z
        );
        let mut e = body_engine(&text);
        let down = Vector::new(theta.cos(), 0.0, -theta.sin());
        let a = quadratic_acceleration(&slope_samples(&mut e, down, (2.0, 10.0)));
        let expected = fraction * theta.sin();
        println!("rolling {what}: a = {a:.10}, expected {expected:.10}");
        assert!(
            ((a - expected) / expected).abs() < 1e-6,
            "{what}: a = {a}, expected {expected}"
        );
    }
}

/// A cuboid of edges 1, 2, 3 spinning freely (no gravity, nothing to touch), about its
/// intermediate axis with a small tilt.
fn free_top() -> DemEngine {
    body_engine(
        "[gravity]\ng = 0.0\n[[boundary]]\nname = \"far\"\nshape = \"plane\"\npoint = [0, 0, -100]\nnormal = [0, 0, 1]\n[[body]]\nname = \"nut\"\nshape = \"cuboid\"\nsize = [1.0, 2.0, 3.0]\ndensity = 1.0\nposition = [0, 0, 0]\nomega = [0.01, 2.0, 0.01]\n",
    )
}

/// The body-frame angular momentum (principal axes) of the engine's only body.
fn body_frame_l(e: &DemEngine) -> Vector {
    let s = e.bodies().unwrap().states[0];
    bnp::body::rigid::rotate_inverse(&s.orientation, s.angular_momentum)
}

#[test]
fn a_torque_free_body_keeps_its_energy_and_angular_momentum_over_a_hundred_turns() {
    let mut e = free_top();
    let view = e.bodies().unwrap();
    let inertia = view.bodies[0].inertia;
    let (l0, e0) = (
        view.states[0].angular_momentum,
        inertia.kinetic_energy(&view.states[0]),
    );
    // A turn is 2 pi / 2 t0.
    let end = 100.0 * std::f64::consts::PI;
    let (mut worst_energy, mut worst_l): (f64, f64) = (0.0, 0.0);
    while e.time() < end {
        e.step().expect("step");
        let s = e.bodies().unwrap().states[0];
        worst_energy = worst_energy.max((inertia.kinetic_energy(&s) / e0 - 1.0).abs());
        worst_l = worst_l.max((s.angular_momentum.length() / l0.length() - 1.0).abs());
    }
    println!("over 100 turns: energy within {worst_energy:.1e}, |L| within {worst_l:.1e}");
    assert!(worst_energy < 1e-6, "energy {worst_energy}");
    assert!(worst_l < 1e-6, "|L| {worst_l}");
}

/// Euler's equations for the body-frame angular momentum, dL/dt = L x (L / I), by RK4.
fn euler_rk4(l: Vector, principal: Vector, dt: f64) -> Vector {
    let f = |l: Vector| l.cross(l / principal);
    let k1 = f(l);
    let k2 = f(l + 0.5 * dt * k1);
    let k3 = f(l + 0.5 * dt * k2);
    let k4 = f(l + dt * k3);
    l + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
}

/// The times the component `axis` of `l` changes sign, linearly interpolated.
fn sign_changes(samples: &[(f64, Vector)], axis: usize) -> Vec<f64> {
    samples
        .windows(2)
        .filter_map(|w| {
            let (a, b) = (w[0].1[axis], w[1].1[axis]);
            (a.signum() != b.signum()).then(|| w[0].0 + (w[1].0 - w[0].0) * a / (a - b))
        })
        .collect()
}

#[test]
fn a_cuboid_spun_about_its_intermediate_axis_flips_with_euler_s_period() {
    let mut e = free_top();
    let principal = e.bodies().unwrap().bodies[0].inertia.principal;
    // The intermediate moment's axis.
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| principal[a].total_cmp(&principal[b]));
    let middle = order[1];
    let (mut engine_l, mut reference_l) = (Vec::new(), Vec::new());
    let mut l = body_frame_l(&e);
    let dt = e.dt();
    while e.time() < 60.0 {
        e.step().expect("step");
        engine_l.push((e.time(), body_frame_l(&e)));
        l = euler_rk4(l, principal, dt);
        reference_l.push((e.time(), l));
    }
    let (flips, reference) = (
        sign_changes(&engine_l, middle),
        sign_changes(&reference_l, middle),
    );
    assert!(flips.len() >= 3, "the body flips: {flips:?}");
    let period = |t: &[f64]| (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    let (measured, expected) = (period(&flips), period(&reference));
    println!(
        "flip half-period {measured:.6} t0, Euler's equations {expected:.6} t0 ({} flips)",
        flips.len()
    );
    assert_eq!(flips.len(), reference.len());
    assert!(
        ((measured - expected) / expected).abs() < 0.01,
        "{measured} against {expected}"
    );
}

/// The small bed (1500 small spheres and the large one, shaken) with the large sphere as it
/// is, and with it replaced by a ball-shaped body of the same size and density.
fn small_bed_with_the_large_sphere_as(body: bool) -> DemEngine {
    DemEngine::new(&small_bed_with_the_large_sphere_as_in(body, bnp::Mode::Dem))
}

/// The small bed in `mode`, its large sphere a ball-shaped body when `body`.
fn small_bed_with_the_large_sphere_as_in(body: bool, mode: bnp::Mode) -> LoadedScene {
    let mut loaded = bnp::scene::load_scene(Path::new("scenes/small_bed.toml"), &[]).unwrap();
    if body {
        let large = loaded
            .particles
            .iter()
            .position(|p| &*p.species == "large")
            .unwrap();
        let p = loaded.particles.remove(large);
        let mut scene = loaded.scene.clone();
        scene.species[1].count = 0;
        scene.body.push(bnp::body::BodyParams {
            name: "large".into(),
            shape: bnp::body::BodyShapeKind::Ball,
            radius: Some(p.radius),
            density: Some(scene.species[1].density),
            position: p.position.to_array(),
            ..Default::default()
        });
        loaded = LoadedScene::from_parts(scene, loaded.particles).unwrap();
    }
    loaded.scene.run.mode = mode;
    loaded
}

#[test]
fn a_ball_shaped_body_moves_as_the_same_sphere_does_as_a_particle() {
    let mut as_particle = small_bed_with_the_large_sphere_as(false);
    let mut as_body = small_bed_with_the_large_sphere_as(true);
    for _ in 0..1000 {
        as_particle.step().unwrap();
        as_body.step().unwrap();
    }
    let p = as_particle.particles();
    let large = p.ids.iter().position(|&id| id == 1).unwrap();
    let body = as_body.bodies().unwrap().states[0];
    let (dx, dv) = (
        (body.position - p.position[large]).length(),
        (body.velocity - p.velocity[large]).length(),
    );
    let q = as_body.particles();
    let worst = (0..q.len())
        .map(|k| {
            let i = p.ids.iter().position(|&id| id == q.ids[k]).unwrap();
            (q.position[k] - p.position[i]).length()
        })
        .fold(0.0, f64::max);
    println!("after 1000 steps: the large sphere {dx:.1e} d0 and {dv:.1e} d0/t0 apart, the small ones at most {worst:.1e} d0");
    assert!(dx < 1e-9 && dv < 1e-9 && worst < 1e-9, "{dx} {dv} {worst}");
    // It did touch: the bed presses on it.
    assert!(as_body.bodies().unwrap().force[0].length() > 0.0);
}

/// The small bed in a still container, `adjust`ed, with the body `body` places given the bed's
/// top (its highest sphere's top), d0.
fn still_small_bed_with(
    adjust: impl FnOnce(&mut Scene),
    body: impl FnOnce(f64) -> bnp::body::BodyParams,
) -> LoadedScene {
    let mut loaded = bnp::scene::load_scene(Path::new("scenes/small_bed.toml"), &[]).unwrap();
    let mut scene = loaded.scene.clone();
    scene.vibration = None;
    scene.run.duration = 1.0;
    adjust(&mut scene);
    let top = (loaded.particles.iter())
        .map(|p| p.position.z + p.radius)
        .fold(0.0, f64::max);
    scene.body.push(body(top));
    LoadedScene::from_parts(scene, std::mem::take(&mut loaded.particles)).unwrap()
}

#[test]
fn a_cube_dropped_on_the_bed_changes_the_momentum_only_by_the_base_s_and_gravity_s_impulse() {
    // A still container with a frictionless wall: the only vertical forces from outside the
    // bed and the cube are the base's and gravity.
    let loaded = still_small_bed_with(
        |scene| scene.wall.mu = 0.0,
        |top| bnp::body::BodyParams {
            velocity: [0.0, 0.0, -20.0],
            ..bnp::body::BodyParams::cuboid("cube", [2.0, 2.0, 2.0], 2.0, [1.0, 0.5, top + 1.2])
        },
    );
    let mut e = DemEngine::new(&loaded);
    let momentum_z = |e: &DemEngine| {
        let p = e.particles();
        let b = e.bodies().unwrap();
        (0..p.len())
            .map(|i| p.mass[i] * p.velocity[i].z)
            .sum::<f64>()
            + b.bodies[0].inertia.mass * b.states[0].velocity.z
    };
    let external_z = |e: &DemEngine| {
        let p = e.particles();
        let b = e.bodies().unwrap();
        let weight: f64 = p.mass.iter().sum::<f64>() + b.bodies[0].inertia.mass;
        e.summary().base_force_z + b.boundary_force[0].z - weight
    };
    let dt = e.dt();
    let scale = e.particles().mass.iter().sum::<f64>() * dt;
    let (mut worst, mut hit): (f64, f64) = (0.0, 0.0);
    for _ in 0..4000 {
        let (before, force_before) = (momentum_z(&e), external_z(&e));
        e.step().unwrap();
        let impulse = 0.5 * dt * (force_before + external_z(&e));
        worst = worst.max((momentum_z(&e) - before - impulse).abs() / scale);
        hit = hit.max(e.bodies().unwrap().force[0].z);
    }
    println!("momentum balance within {worst:.1e} of the weight's impulse per step; the bed pushed the cube with up to {hit:.1} m0 g");
    assert!(hit > 10.0, "the cube hit the bed: {hit}");
    assert!(worst < 1e-9, "{worst}");
}

/// Two bodies on a vibrating floor: a cube and a capsule that collide and tumble.
fn tumbling() -> String {
    "[damping]\nbackground = 0.1\n[[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n[boundary.motion]\nkind = \"sine\"\nfrequency = 0.5\namplitude = 0.5\n[[body]]\nname = \"cube\"\nshape = \"cuboid\"\nsize = [1.0, 1.0, 1.0]\ndensity = 2.0\nposition = [0, 0, 0.6]\nvelocity = [1.0, 0, 0]\nomega = [0, 0, 3.0]\n[[body]]\nname = \"rod\"\nshape = \"capsule\"\nradius = 0.3\nlength = 2.0\ndensity = 2.0\nposition = [2.5, 0, 0.9]\naxis_angle = [1, 1, 0, 1.2]\nvelocity = [-1.0, 0, 0]\n".into()
}

#[test]
fn a_run_of_bodies_resumed_from_its_checkpoint_is_bitwise_the_uninterrupted_one() {
    let scene = body_scene(&tumbling());
    let loaded = LoadedScene::from_parts(scene, Vec::new()).unwrap();
    let mut whole = DemEngine::new(&loaded);
    for _ in 0..20_000 {
        whole.step().unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("checkpoint.bin");
    let saved = bnp::output::checkpoint::Checkpoint {
        state: whole.state(),
        output: Default::default(),
    };
    bnp::output::checkpoint::write_checkpoint(&path, &saved).unwrap();
    let read = bnp::output::checkpoint::read_checkpoint(&path, 0).unwrap();
    assert_eq!(
        read.state, saved.state,
        "the checkpoint reads back as written"
    );
    let mut resumed = DemEngine::from_state(&loaded, &read.state);
    let touched = whole.bodies().unwrap().force[0];
    for _ in 0..20_000 {
        whole.step().unwrap();
        resumed.step().unwrap();
    }
    let (a, b) = (whole.bodies().unwrap(), resumed.bodies().unwrap());
    assert_eq!(a.states, b.states, "bitwise the same states");
    assert!(touched.length() > 0.0);
    // The two met: the pair's contact histories went through the checkpoint too.
    println!(
        "cube at {:?}, rod at {:?}",
        a.states[0].position, a.states[1].position
    );
}

#[test]
fn the_series_gives_each_body_s_pose_velocities_and_tilt() {
    let scene = body_scene(&tumbling());
    let loaded = LoadedScene::from_parts(scene, Vec::new()).unwrap();
    let mut sim = bnp::Simulation::of_loaded(loaded);
    sim.run_duration(1.0).unwrap();
    let row = sim.series_row();
    let e = sim.engine();
    let view = e.bodies().unwrap();
    let s = view.states[1];
    assert_eq!(row.get("body_rod_z"), Some(s.position.z));
    assert_eq!(row.get("body_cube_vx"), Some(view.states[0].velocity.x));
    let q = view.bodies[1].orientation(&s);
    assert_eq!(row.get("body_rod_qw"), Some(q[0]));
    let z = bnp::body::rigid::rotate(&q, Vector::Z);
    let tilt = row.get("body_rod_tilt").unwrap();
    assert!((tilt - z.z.acos().to_degrees()).abs() < 1e-12);
    // The rod started turned by 1.2 rad about (1, 1, 0): its z axis 1.2 rad from the lab's.
    assert!(tilt > 0.0 && tilt < 180.0);
}

#[test]
fn a_bad_body_is_refused_naming_its_key() {
    let floor = "[[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n";
    let cases = [
        ("shape = \"cuboid\"\nsize = [1, -1, 1]\ndensity = 1.0\nposition = [0, 0, 2]", "body.nut.size"),
        ("shape = \"ball\"\nradius = 0.5\ndensity = 1.0\nmass = 2.0\nposition = [0, 0, 2]", "body.nut.mass"),
        ("shape = \"ball\"\nradius = 0.5\nposition = [0, 0, 2]", "body.nut.density"),
        ("shape = \"convex\"\npoints = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\ndensity = 1.0\nposition = [0, 0, 2]", "body.nut.points"),
        ("shape = \"mesh\"\nfile = \"no_such.obj\"\ndensity = 1.0\nposition = [0, 0, 2]", "body.nut.file"),
        // Its lower half is under the floor.
        ("shape = \"cuboid\"\nsize = [1, 1, 1]\ndensity = 1.0\nposition = [0, 0, 0.2]", "body.nut.position"),
        ("shape = \"ball\"\nradius = 0.5\ndensity = 1.0\nposition = [0, 0, 2]\ncolour = \"red\"", "colour"),
        ("shape = \"ball\"\nradius = 0.5\ndensity = 1.0\nposition = [0, 0, 2]\nfixed = true\n[body.motion]\nkind = \"rotate\"\nomega = 1.0", "body.nut.motion"),
        ("shape = \"ball\"\nradius = 0.5\ndensity = 1.0\nposition = [0, 0, 2]\n[body.motion]\nkind = \"sine\"\namplitude = 0.1", "body.nut.motion.frequency"),
    ];
    for (keys, named) in cases {
        let text = format!("[run]\nduration = 1\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 0\n{floor}[[body]]\nname = \"nut\"\n{keys}\n");
        let error = Scene::from_toml_str(&text, Path::new("bad.toml"))
            .and_then(|s| LoadedScene::from_parts(s, Vec::new()))
            .expect_err(keys)
            .to_string();
        assert!(error.contains(named), "{keys}: {error}");
    }
    // A body handed to the LAMMPS export is refused rather than dropped.
    let scene = body_scene(&format!(
        "{floor}{}",
        body(
            "shape = \"ball\"\nradius = 0.5",
            Vector::new(0.0, 0.0, 2.0),
            0.0
        )
    ));
    let loaded = LoadedScene::from_parts(scene, Vec::new()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let error = bnp::lammps::deck::export_lammps(&loaded, out.path())
        .unwrap_err()
        .to_string();
    assert!(error.contains("body.nut"), "{error}");
    // A quaternion that is not a unit one is normalised, with a warning.
    let text = format!("{floor}[[body]]\nname = \"nut\"\nshape = \"ball\"\nradius = 0.5\ndensity = 1.0\nposition = [0, 0, 2]\norientation = [2, 0, 0, 0]\n");
    let (_, warnings) = body_scene(&text).bodies().unwrap();
    assert!(warnings[0].contains("body.nut.orientation"), "{warnings:?}");
}

/// The last step's contact records, asserting that body 0's (the force on it: i = body,
/// and minus the force on j = body) add up, with its weight, to the force on it.
fn records_adding_up_to_the_force_on_body_0(e: &dyn Engine) -> Vec<bnp::ContactRecord> {
    let id = bnp::engine::body_id(0);
    let records = e.contact_records().unwrap();
    let on_body: Vector = (records.iter())
        .map(|r| match (r.i == id, r.j == id) {
            (true, _) => r.force,
            (_, true) => -r.force,
            _ => Vector::ZERO,
        })
        .sum();
    let view = e.bodies().unwrap();
    let weight = Vector::new(0.0, 0.0, -view.bodies[0].inertia.mass);
    let expected = view.force[0];
    assert!((on_body + weight - expected).length() < 1e-9 * (1.0 + expected.length()));
    records.to_vec()
}

#[test]
fn the_contact_records_of_a_body_add_up_to_the_force_on_it() {
    // Its corner 0.01 d0 from the wall, moving into it, and falling onto the bed.
    let loaded = still_small_bed_with(
        |_| {},
        |top| bnp::body::BodyParams {
            velocity: [0.5, 0.0, -2.0],
            axis_angle: Some([0.0, 0.0, 1.0, std::f64::consts::FRAC_PI_4]),
            ..bnp::body::BodyParams::cuboid("cube", [2.0, 2.0, 2.0], 2.0, [4.7, 0.0, top + 1.05])
        },
    );
    let mut e = DemEngine::new(&loaded);
    e.set_recording(bnp::engine::Recording::Full);
    let id = bnp::engine::body_id(0);
    // Steps with sphere contacts, and with boundary contacts.
    let mut checked = (0, 0);
    for _ in 0..3000 {
        e.step().unwrap();
        let records = records_adding_up_to_the_force_on_body_0(&e);
        let spheres = records
            .iter()
            .filter(|r| r.j == id && r.kind == bnp::ContactKind::Body)
            .count();
        let walls = records.iter().filter(|r| r.i == id).count();
        checked.0 += usize::from(spheres > 0);
        checked.1 += usize::from(walls > 0);
    }
    assert!(
        checked.0 > 100 && checked.1 > 10,
        "steps with sphere and with wall contacts: {checked:?}"
    );
}

#[test]
fn bnp_run_writes_each_body_s_snapshot_beside_the_particles() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tumbling.toml");
    std::fs::write(
        &scene,
        format!("name = \"tumbling\"\n[run]\ncycles = 1.0\nsnapshots = [0.5, 1.0]\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 0\n{}", tumbling()),
    )
    .unwrap();
    let out = dir.path().join("run");
    assert_cmd::Command::cargo_bin("bnp")
        .unwrap()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .assert()
        .success();
    // The run's plots show each body's height and tilt.
    let svg = std::fs::read_to_string(out.join("plots/bodies.svg")).unwrap();
    assert!(svg.contains("tilt") && svg.contains("rod") && svg.contains("cube"));
    // ParaView's files of the bodies' surfaces, listed in their collection.
    let pvd = std::fs::read_to_string(out.join("snapshots/bodies.pvd")).unwrap();
    assert!(pvd.contains("bodies_1.000.vtp"), "{pvd}");
    assert!(out.join("snapshots/bodies_1.000.vtp").is_file());
    let text = std::fs::read_to_string(out.join("snapshots/bodies_1.000.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "name,x,y,z,vx,vy,vz,qw,qx,qy,qz,wx,wy,wz,tilt,fx,fy,fz,tx,ty,tz"
    );
    assert_eq!(lines.len(), 3, "{text}");
    // The last series row (cycle 1, the floor's sine being the scene's drive) is the same state.
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = series.lines().last().unwrap().split(',').collect();
    let rod_z = header.iter().position(|&h| h == "body_rod_z").unwrap();
    let rod: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(rod[0], "rod");
    let (a, b): (f64, f64) = (rod[3].parse().unwrap(), last[rod_z].parse().unwrap());
    assert!((a - b).abs() < 1e-12, "{a} against {b}");
}

#[test]
fn prepare_settles_a_bed_around_a_held_body_that_then_validates() {
    // 300 small spheres in an 8 d0 box, a rod lying across its floor's middle.
    let text = "[run]\nduration = 1\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 300\n[[boundary]]\nname = \"bin\"\nshape = \"box\"\ncenter = [0, 0, 20]\nsize = [8, 8, 40]\n[[body]]\nname = \"rod\"\nshape = \"cylinder\"\nradius = 0.6\nlength = 6.0\ndensity = 13.54\nposition = [0, 0, 0.601]\naxis_angle = [0, 1, 0, 1.5707963267948966]\n";
    let scene = Scene::from_toml_str(text, Path::new("rod_bed.toml")).unwrap();
    let lattice = bnp::prepare::lattice_bed(&scene, 1).unwrap();
    let (bodies, _) = scene.bodies().unwrap();
    let rod = &bodies[0];
    let pose = rod.shape_pose(&rod.initial);
    assert!(
        lattice
            .iter()
            .all(|p| rod.touch_sphere(&pose, p.position, p.radius).is_none()),
        "no lattice site overlaps the body"
    );
    let bed = bnp::prepare::settle(
        &scene,
        lattice,
        bnp::prepare::SettleParams {
            kinetic_energy_per_particle: 1e-4,
            max_time: 10.0,
        },
    )
    .unwrap();
    // The spheres settled around the held rod, some resting on it.
    let resting = bed
        .particles
        .iter()
        .filter(|p| {
            rod.touch_sphere(&pose, p.position, p.radius * 1.01)
                .is_some()
        })
        .count();
    assert!(resting > 10, "{resting} spheres touch the rod");
    let loaded = LoadedScene::from_parts(scene, bed.particles)
        .expect("the prepared bed validates with its body");
    let mut e = DemEngine::new(&loaded);
    for _ in 0..200 {
        e.step().unwrap();
    }
    // Released, it stays where it was held: the bed was settled on it.
    let moved = (e.bodies().unwrap().states[0].position - rod.initial.position).length();
    assert!(moved < 1e-2, "moved {moved}");
}

#[test]
fn each_shape_s_drawn_surface_lies_on_the_body_at_its_pose() {
    use bnp::body::{BodyParams, BodyShapeKind as S};
    let shapes = [
        (S::Ball, Some(0.7), None, None),
        (S::Cuboid, None, None, Some([1.0, 2.0, 0.5])),
        (S::Cylinder, Some(0.5), Some(2.0), None),
        (S::Cone, Some(0.5), Some(2.0), None),
        (S::Capsule, Some(0.3), Some(1.5), None),
    ];
    for (shape, radius, length, size) in shapes {
        let params = BodyParams {
            name: "b".into(),
            shape,
            radius,
            length,
            size,
            density: Some(1.0),
            position: [1.0, -2.0, 3.0],
            axis_angle: Some([1.0, 2.0, 0.5, 0.7]),
            ..Default::default()
        };
        let (body, _) = params.checked(Path::new("."), 1.0).unwrap();
        let surface = body.surface(&body.initial);
        assert!(surface.triangles.len() >= 12, "{shape:?}");
        let pose = body.shape_pose(&body.initial);
        for &v in &surface.vertices {
            let local = pose.inverse_transform_point(v);
            let on = body.shape.project_local_point(local, false).point;
            assert!(
                (on - local).length() < 1e-9,
                "{shape:?}: {v:?} is off the surface"
            );
        }
        // The centre of mass is where the scene put it.
        assert!((body.initial.position - Vector::new(1.0, -2.0, 3.0)).length() < 1e-12);
    }
}

#[test]
fn the_analysis_counts_a_body_as_a_node_of_the_force_networks_from_memory_and_from_files() {
    let loaded = still_small_bed_with(
        |_| {},
        |top| bnp::body::BodyParams::cuboid("cube", [2.0, 2.0, 2.0], 2.0, [0.0, 0.0, top + 1.01]),
    );
    let mut e = DemEngine::new(&loaded);
    // It falls onto the bed and comes to rest there.
    while e.time() < 5.0 {
        e.step().unwrap();
    }
    e.set_recording(bnp::engine::Recording::Full);
    e.step().unwrap();
    let records = e.contact_records().unwrap();
    let pushing = records
        .iter()
        .filter(|r| r.kind == bnp::ContactKind::Body && r.normal_force > 0.0)
        .count();
    assert!(
        pushing >= 1,
        "the cube rests on the bed: {pushing} contacts"
    );
    let memory = bnp::output::analysis_snapshot(e.particles(), records);
    let analysis = bnp::analysis::report::analyze(&memory, &Default::default());
    let bodies = analysis.bodies.expect("the body is a node");
    assert_eq!(bodies.coordination, vec![pushing]);
    assert_eq!(
        bodies.largest_bodies, 1,
        "the cube rests on the bed's largest network"
    );
    // The snapshot files read back to the same networks.
    let dir = tempfile::tempdir().unwrap();
    let (pp, cp) = (
        dir.path().join("particles_1.csv"),
        dir.path().join("contacts_1.csv"),
    );
    bnp::output::write_particles(&pp, &loaded.scene, e.particles()).unwrap();
    bnp::output::write_contacts(&cp, records, &[]).unwrap();
    let read = bnp::analysis::read::read_bnp(&pp, &cp).unwrap();
    let again = bnp::analysis::report::analyze(&read, &Default::default())
        .bodies
        .unwrap();
    assert_eq!(
        (again.coordination, again.count, again.largest_particles),
        (bodies.coordination, bodies.count, bodies.largest_particles)
    );
}

#[test]
fn a_body_too_stiff_for_the_step_or_pierced_by_a_sphere_is_caught_naming_it() {
    let floor = "[[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n";
    // A stiff body's contacts last less than the default step can resolve.
    let stiff = body_scene(&format!("{floor}[[body]]\nname = \"nut\"\nshape = \"ball\"\nradius = 0.5\ndensity = 1.0\nposition = [0, 0, 2]\nkn = 1e9\n"));
    let mut fixed_dt = stiff.clone();
    fixed_dt.run.dt = Some(1e-4);
    let error = LoadedScene::from_parts(fixed_dt, Vec::new())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("run.dt") && error.contains("body.nut"),
        "{error}"
    );
    // Without a dt the default follows the stiffest contact.
    let loaded = LoadedScene::from_parts(stiff, Vec::new()).unwrap();
    assert!(loaded.dt() < 1e-5, "{}", loaded.dt());
    // A sphere shot into a fixed body goes past the overlap guard: the run stops naming the
    // body's id.
    let mut scene = body_scene(&format!("{floor}[[body]]\nname = \"wall\"\nshape = \"cuboid\"\nsize = [1, 4, 4]\ndensity = 1.0\nposition = [0, 0, 3]\nfixed = true\n"));
    scene.species[0].count = 1;
    scene.gravity.g = 0.0;
    let sphere = particle(
        7,
        "small",
        0.5,
        Vector::new(-2.0, 0.0, 3.0),
        Vector::new(400.0, 0.0, 0.0),
    );
    let mut e = DemEngine::new(&LoadedScene::from_parts(scene, vec![sphere]).unwrap());
    let error = (0..20_000)
        .find_map(|_| e.step().err())
        .expect("the guard stops the run");
    let text = error.to_string();
    assert!(
        text.contains("7-") && text.contains(&bnp::engine::body_id(0).to_string()),
        "{text}"
    );
}

#[test]
fn recording_end_of_step_forces_leaves_the_bodies_motion_bitwise_alone() {
    let mut plain =
        DemEngine::new(&LoadedScene::from_parts(body_scene(&tumbling()), Vec::new()).unwrap());
    let mut scene = body_scene(&tumbling());
    scene.run.contact_forces = bnp::scene::ContactForces::EndOfStep;
    let mut recorded = DemEngine::new(&LoadedScene::from_parts(scene, Vec::new()).unwrap());
    recorded.set_recording(bnp::engine::Recording::Full);
    let mut contacts = 0;
    for _ in 0..20_000 {
        plain.step().unwrap();
        recorded.step().unwrap();
        contacts += recorded.contact_records().unwrap().len();
    }
    assert!(contacts > 100, "{contacts} records");
    assert_eq!(
        plain.bodies().unwrap().states,
        recorded.bodies().unwrap().states
    );
}

#[test]
fn two_bodies_colliding_in_free_space_keep_their_momentum_and_angular_momentum() {
    // No gravity, nothing else to touch: a spinning cube meets a capsule off-centre.
    let text = "[gravity]\ng = 0.0\n[[boundary]]\nname = \"far\"\nshape = \"plane\"\npoint = [0, 0, -100]\nnormal = [0, 0, 1]\n\
        [[body]]\nname = \"cube\"\nshape = \"cuboid\"\nsize = [1.0, 1.0, 1.0]\ndensity = 2.0\nposition = [0, 0, 0]\nvelocity = [1.0, 0, 0]\nomega = [0, 0.5, 2.0]\n\
        [[body]]\nname = \"rod\"\nshape = \"capsule\"\nradius = 0.3\nlength = 2.0\ndensity = 3.0\nposition = [2.0, 0.3, 0.2]\naxis_angle = [1, 1, 0, 1.2]\nvelocity = [-1.0, 0, 0]\n";
    let mut e = body_engine(text);
    let totals = |e: &DemEngine| {
        let v = e.bodies().unwrap();
        let (mut p, mut l) = (Vector::ZERO, Vector::ZERO);
        for k in 0..2 {
            let (m, s) = (v.bodies[k].inertia.mass, v.states[k]);
            p += m * s.velocity;
            l += s.angular_momentum + s.position.cross(m * s.velocity);
        }
        (p, l)
    };
    let (p0, l0) = totals(&e);
    let cube_p0 =
        e.bodies().unwrap().states[0].velocity * e.bodies().unwrap().bodies[0].inertia.mass;
    let (mut touched, mut deepest): (usize, f64) = (0, 0.0);
    while e.time() < 3.0 {
        e.step().unwrap();
        touched += usize::from(e.bodies().unwrap().force[0].length() > 0.0);
        deepest = deepest.max(e.summary().max_overlap);
    }
    let (p, l) = totals(&e);
    let view = e.bodies().unwrap();
    let impulse = (view.states[0].velocity * view.bodies[0].inertia.mass - cube_p0).length();
    println!(
        "{touched} steps in contact, deepest {deepest:.1e} d0; momentum off by {:.1e}, angular momentum by {:.1e} (bound {:.1e})",
        (p - p0).length(),
        (l - l0).length(),
        deepest * impulse
    );
    assert!(
        touched > 5 && impulse > 0.1,
        "they met: {touched} steps, impulse {impulse}"
    );
    assert!((p - p0).length() < 1e-12 * p0.length().max(1.0));
    // Each body's torque is r x F about its centre, r to its own undeformed surface (as a
    // sphere's radius in LAMMPS' pair styles): the two lever arms end the overlap apart, so
    // the pair's moment about any point is off by at most overlap x tangential impulse.
    assert!(
        (l - l0).length() <= deepest * impulse,
        "{l:?} against {l0:?}"
    );
}

/// A driven turntable (a cylinder body spun about z at `spin` rad/t0 from rest over 0.5 t0,
/// in the paper's container, clear of its base) and a free ball body resting on it `r` d0
/// from the axis.
fn turntable(spin: f64, r: f64) -> DemEngine {
    body_engine(&format!(
        "[[body]]\nname = \"table\"\nshape = \"cylinder\"\nradius = 5.0\nlength = 1.0\ndensity = 1.0\nposition = [0, 0, 0.6]\n[body.motion]\nkind = \"rotate\"\naxis = [0, 0, 1]\npoint = [0, 0, 0]\nomega = {spin}\nramp = 0.5\n\
         [[body]]\nname = \"ball\"\nshape = \"ball\"\nradius = 0.5\ndensity = 1.0\nmu = 0.8\nposition = [{r}, 0, 1.5999]\n"
    ))
}

#[test]
fn a_driven_body_follows_its_motion_exactly() {
    let mut e = turntable(1.0, 2.5);
    while e.time() < 2.0 {
        e.step().unwrap();
    }
    let t = e.time();
    let view = e.bodies().unwrap();
    let (table, s) = (&view.bodies[0], view.states[0]);
    // The ramp's angle: 0.5 omega ramp, then omega (t - ramp / 2).
    let angle = t - 0.25;
    let q = table.orientation(&s);
    assert!((q[0] - (0.5 * angle).cos()).abs() < 1e-12, "{q:?} at {t}");
    assert!((q[3] - (0.5 * angle).sin()).abs() < 1e-12, "{q:?} at {t}");
    assert_eq!(s.position, Vector::new(0.0, 0.0, 0.6));
    let w = table.inertia.omega(&s.orientation, s.angular_momentum);
    assert!((w - Vector::Z).length() < 1e-12, "{w:?}");
    // It feels the ball's weight without answering it.
    assert!((view.force[0].z + table.inertia.mass + view.bodies[1].inertia.mass).abs() < 1e-3);
}

#[test]
fn a_ball_rolling_on_a_driven_turntable_circles_at_two_sevenths_of_its_spin() {
    // Rolling without slipping on a table turning at Omega, a uniform ball's centre moves on a
    // circle at 2 Omega / 7 (its velocity turns at that rate), whatever it started with.
    let spin = 1.0;
    let mut e = turntable(spin, 2.5);
    let mut samples = Vec::new();
    while e.time() < 12.0 {
        e.step().unwrap();
        if e.time() > 4.0 {
            let v = e.bodies().unwrap().states[1].velocity;
            samples.push((e.time(), v.y.atan2(v.x)));
        }
    }
    // The velocity's direction, unwrapped, against time.
    let mut unwrapped = vec![samples[0]];
    for w in samples.windows(2) {
        let mut d = w[1].1 - w[0].1;
        d -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        let last = unwrapped.last().unwrap().1;
        unwrapped.push((w[1].0, last + d));
    }
    let (t0, a0) = unwrapped[0];
    let (t1, a1) = *unwrapped.last().unwrap();
    let rate = (a1 - a0) / (t1 - t0);
    let expected = 2.0 / 7.0 * spin;
    println!("velocity turns at {rate} rad/t0 against 2/7 Omega = {expected}");
    assert!((rate - expected).abs() < 1e-3 * expected, "{rate}");
    // It stays on the table, on its circle's scale.
    let x = e.bodies().unwrap().states[1].position;
    assert!(
        (x.z - 1.6).abs() < 1e-3 && x.truncate().length() < 5.0,
        "{x:?}"
    );
}

#[test]
fn in_impulse_mode_a_body_rests_under_its_weight_and_a_ball_rolls_at_five_sevenths() {
    let (plane, _) = incline(0.0);
    let mut e = impulse_body_engine(&format!(
        "[damping]\nbackground = 0.5\n{plane}{}",
        body(
            "shape = \"cuboid\"\nsize = [1.0, 2.0, 3.0]",
            Vector::new(0.0, 0.0, 1.5),
            0.0
        )
    ));
    let weight = e.bodies().unwrap().bodies[0].inertia.mass;
    while e.time() < 20.0 {
        e.step().expect("step");
    }
    let (settled, _) = nut(&e);
    while e.time() < 40.0 {
        e.step().expect("step");
    }
    let (state, force) = nut(&e);
    let creep = (state.position - settled.position).length();
    println!("impulse cuboid at rest: plane force {:.12} against weight {weight:.12}, creep over 20 t0 {creep:.1e}", force.z);
    assert!(((force.z - weight) / weight).abs() < 1e-9, "{force:?}");
    assert!(creep < 1e-9, "crept {creep}");
    let theta = 20f64.to_radians();
    let (plane, n) = incline(theta);
    let mut e = impulse_body_engine(&format!(
        "{plane}[[body]]\nname = \"nut\"\nshape = \"ball\"\nradius = 0.5\ndensity = 2.0\nposition = [{}, 0, {}]\n",
        0.5 * n.x,
        0.5 * n.z
    ));
    let down = Vector::new(theta.cos(), 0.0, -theta.sin());
    let a = quadratic_acceleration(&slope_samples(&mut e, down, (2.0, 10.0)));
    let expected = 5.0 / 7.0 * theta.sin();
    println!("impulse rolling ball: a = {a:.10}, expected {expected:.10}");
    assert!(((a - expected) / expected).abs() < 1e-4, "a = {a}");
}

#[test]
fn in_impulse_mode_a_sliding_cuboid_s_friction_is_mu_n_at_each_point_but_splayed() {
    // rapier's solver caps each point's friction at mu times its normal impulse, but its
    // coupled 2x2 solve lets the points' friction splay about the slip: a flat cuboid sliding
    // on four corners is held back by less than mu N (docs/modes.md). `dem` is exact.
    let theta = 40f64.to_radians();
    let (plane, n) = incline(theta);
    let mut e = impulse_body_engine(&format!(
        "{plane}{}",
        body(
            "shape = \"cuboid\"\nsize = [1.0, 1.0, 0.5]",
            0.25 * n,
            theta
        )
    ));
    e.set_recording(bnp::engine::Recording::Full);
    let down = Vector::new(theta.cos(), 0.0, -theta.sin());
    let a = quadratic_acceleration(&slope_samples(&mut e, down, (2.0, 10.0)));
    let records = e.contact_records().unwrap();
    assert_eq!(records.len(), 4, "a face on a plane: four points");
    let normal: f64 = records.iter().map(|r| r.normal_force).sum();
    let friction: f64 = records.iter().map(|r| r.tangential_force).sum();
    let along: f64 = records.iter().map(|r| -r.force.dot(down)).sum();
    let mass = e.bodies().unwrap().bodies[0].inertia.mass;
    let exact = theta.sin() - 0.5 * theta.cos();
    println!(
        "impulse sliding cuboid: a = {a:.6} against g (sin - mu cos) = {exact:.6}; friction {friction:.6} = {:.6} N, of it {:.6} N against the slip",
        friction / normal,
        along / normal
    );
    assert!((normal - mass * theta.cos()).abs() < 1e-9 * mass);
    assert!((friction - 0.5 * normal).abs() < 1e-9 * normal);
    // The records are the motion's: a = g sin - (friction against the slip) / m.
    assert!((a - (theta.sin() - along / mass)).abs() < 1e-6, "{a}");
    assert!(a > exact && a < theta.sin(), "{a}");
}

#[test]
fn in_impulse_mode_bodies_bounce_with_the_restitution_of_their_own_mass() {
    use bnp::contact::law::restitution;
    // A ball body dropped on the base: the wall law's e_n for m_eff = its mass.
    let mut e = impulse_body_engine(
        "[[body]]\nname = \"nut\"\nshape = \"ball\"\nradius = 0.5\ndensity = 2.0\nposition = [0, 0, 1.5]\n",
    );
    let (mut impact, mut rebound) = (0.0f64, 0.0f64);
    while e.time() < 3.0 {
        e.step().unwrap();
        let vz = nut(&e).0.velocity.z;
        if rebound == 0.0 {
            impact = impact.min(vz);
        }
        if vz > 0.0 {
            rebound = rebound.max(vz);
        }
    }
    let mass = e.bodies().unwrap().bodies[0].inertia.mass;
    let wall = body_scene("").wall_law();
    let expected = restitution(wall.kn, wall.gamma_n, mass);
    let measured = rebound / -impact;
    println!("ball body on the base: e = {measured:.12}, Eq. 9 gives {expected:.12}");
    assert!(((measured - expected) / expected).abs() < 1e-9);
    // Two ball bodies of unequal mass head on, in free space: the particle law's e_n of
    // their reduced mass, and momentum kept.
    let mut e = impulse_body_engine(
        "[gravity]\ng = 0.0\n[[body]]\nname = \"light\"\nshape = \"ball\"\nradius = 0.5\ndensity = 1.0\nposition = [-0.6, 0, 5]\nvelocity = [1, 0, 0]\n\
         [[body]]\nname = \"heavy\"\nshape = \"ball\"\nradius = 0.5\ndensity = 3.0\nposition = [0.6, 0, 5]\nvelocity = [-1, 0, 0]\n",
    );
    // Apart again before the light one reaches the container's wall.
    while e.time() < 1.0 {
        e.step().unwrap();
    }
    let view = e.bodies().unwrap();
    let (m1, m2) = (view.bodies[0].inertia.mass, view.bodies[1].inertia.mass);
    let (v1, v2) = (view.states[0].velocity, view.states[1].velocity);
    let measured = (v2.x - v1.x) / 2.0;
    let law = body_scene("").particle_law();
    let expected = restitution(law.kn, law.gamma_n, m1 * m2 / (m1 + m2));
    println!("two ball bodies: e = {measured:.12}, Eq. 9 gives {expected:.12}");
    assert!(((measured - expected) / expected).abs() < 1e-9);
    let momentum = m1 * v1 + m2 * v2 - (m2 - m1) * Vector::new(-1.0, 0.0, 0.0);
    assert!(momentum.length() < 1e-12 * m2, "{momentum:?}");
}

#[test]
fn in_impulse_mode_a_cube_falls_on_the_bed_and_its_records_add_up_to_the_force_on_it() {
    let mut loaded = still_small_bed_with(
        |_| {},
        |top| bnp::body::BodyParams {
            velocity: [0.0, 0.0, -3.0],
            ..bnp::body::BodyParams::cuboid("cube", [2.0, 2.0, 2.0], 2.0, [0.0, 0.0, top + 1.01])
        },
    );
    loaded.scene.run.mode = bnp::Mode::Impulse;
    let mut e = bnp::engine::ImpulseEngine::new(&loaded);
    e.set_recording(bnp::engine::Recording::Full);
    let id = bnp::engine::body_id(0);
    let mut touched = 0;
    for _ in 0..3000 {
        e.step().unwrap();
        let records = records_adding_up_to_the_force_on_body_0(&e);
        touched += usize::from(
            records
                .iter()
                .any(|r| r.j == id && r.kind == bnp::ContactKind::Body),
        );
    }
    let view = e.bodies().unwrap();
    let s = view.states[0];
    println!(
        "cube after 3000 steps at {:?}, {touched} steps touching the bed",
        s.position
    );
    assert!(touched > 1000, "{touched}");
    // The bed stopped it.
    assert!(s.velocity.length() < 0.5, "{:?}", s.velocity);
    // A checkpoint's state puts it back where it was.
    let resumed = bnp::engine::ImpulseEngine::from_state(&loaded, &e.state());
    assert_eq!(resumed.bodies().unwrap().states[0].position, s.position);
}
