//! Scenes with a `[[boundary]]` list (design §10) in the dem engine: a sphere on an incline
//! against the analytic rolling and sliding accelerations, contact records that name the
//! boundary, per-facet histories carried through a checkpoint, key paths, the guards, and bad
//! input refused naming the key.

mod common;
use bnp::engine::{ContactKind, DemEngine, Engine, EngineError, Recording};
use bnp::scene::{set_key_path, LoadedScene, PackedParticle, Scene};
use common::*;
use rapier3d_f64::math::Vector;
use std::path::Path;

/// Table I's small sphere.
const MASS: f64 = 1.91 * std::f64::consts::PI / 6.0;

/// A still scene of one small sphere and the boundaries of `boundaries` (TOML).
fn scene_with(boundaries: &str) -> Scene {
    let text = format!(
        "[run]\nduration = 20\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n{boundaries}"
    );
    Scene::from_toml_str(&text, Path::new("incline.toml")).expect("scene parses")
}

/// A plane through the origin tilted by `theta` about y: the slope descends towards +x.
fn incline(theta: f64) -> String {
    format!(
        "[[boundary]]\nname = \"ramp\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [{}, 0, {}]\n",
        theta.sin(),
        theta.cos()
    )
}

/// The sphere at rest on the incline, pressed in by its weight's normal component.
fn resting_sphere(theta: f64, kn: f64) -> PackedParticle {
    let normal = Vector::new(theta.sin(), 0.0, theta.cos());
    let overlap = MASS * theta.cos() / kn;
    particle(1, "small", 0.5, (0.5 - overlap) * normal, Vector::ZERO)
}

/// The sphere's acceleration down the slope: a least-squares fit of s = c0 + c1 t + a t^2 / 2
/// to its distance along the slope over t in [2, 20] t0 (after the start's transients).
fn slope_acceleration(engine: &mut dyn Engine, theta: f64) -> f64 {
    let down = Vector::new(theta.cos(), 0.0, -theta.sin());
    let mut samples = Vec::new();
    while engine.time() < 20.0 {
        engine.step().expect("step");
        if engine.time() >= 2.0 {
            samples.push((engine.time(), engine.particles().position[0].dot(down)));
        }
    }
    quadratic_acceleration(&samples)
}

fn incline_engine(theta: f64, extra: &str) -> DemEngine {
    let scene = scene_with(&format!("{}{extra}", incline(theta)));
    let kn = scene.boundary_law(&scene.boundary[0]).kn;
    engine(scene, vec![resting_sphere(theta, kn)])
}

#[test]
fn a_sphere_rolls_down_a_gentle_incline_at_five_sevenths_g_sin_theta() {
    // tan(20 deg) = 0.36 < (7/2) mu = 1.75: rolling without slipping.
    let theta = 20f64.to_radians();
    let mut e = incline_engine(theta, "");
    let a = slope_acceleration(&mut e, theta);
    let expected = 5.0 / 7.0 * theta.sin();
    println!(
        "rolling: a = {a:.9}, (5/7) g sin(theta) = {expected:.9}, relative error {:.1e}",
        (a - expected) / expected
    );
    // Measured 7.1e-12.
    assert!(
        ((a - expected) / expected).abs() < 1e-10,
        "a = {a}, expected {expected}"
    );
    // Rolling: the contact point does not slip (w a = v).
    let p = e.particles();
    let v = p.velocity[0].length();
    assert!((p.spin[0].y * 0.5 - v).abs() < 1e-6 * v, "w a vs v = {v}");
}

#[test]
fn a_sphere_slides_down_a_steep_incline_at_g_sin_minus_mu_cos() {
    // tan(70 deg) = 2.75 > 1.75: sliding, with kinetic friction mu_wall = 0.5 (Table I).
    let theta = 70f64.to_radians();
    let mut e = incline_engine(theta, "");
    let a = slope_acceleration(&mut e, theta);
    let expected = theta.sin() - 0.5 * theta.cos();
    println!(
        "sliding: a = {a:.9}, g (sin - mu cos) = {expected:.9}, relative error {:.1e}",
        (a - expected) / expected
    );
    // Measured 7.3e-12.
    assert!(
        ((a - expected) / expected).abs() < 1e-10,
        "a = {a}, expected {expected}"
    );
}

#[test]
fn in_impulse_mode_the_incline_is_a_rapier_half_space_with_the_boundary_s_law() {
    // rapier's solver: Coulomb friction with no tangential spring, the law's stiffness through
    // the hook. Rolling comes out within 1e-4 of (5/7) g sin(theta); sliding 1.1% fast, as
    // if mu were 0.475 for 0.5 (rapier's friction impulse on a sliding contact), so its bound
    // is 2%.
    for (theta, expected, bound) in [
        (
            20f64.to_radians(),
            5.0 / 7.0 * 20f64.to_radians().sin(),
            1e-3,
        ),
        (
            70f64.to_radians(),
            70f64.to_radians().sin() - 0.5 * 70f64.to_radians().cos(),
            2e-2,
        ),
    ] {
        let scene = scene_with(&incline(theta));
        let kn = scene.boundary_law(&scene.boundary[0]).kn;
        let mut e = impulse_engine(scene, vec![resting_sphere(theta, kn)], 5e-3);
        let a = slope_acceleration(&mut e, theta);
        println!(
            "impulse, {:.0} deg: a = {a:.6} against {expected:.6}, relative error {:.1e}",
            theta.to_degrees(),
            (a - expected) / expected
        );
        assert!(
            ((a - expected) / expected).abs() < bound,
            "a = {a}, expected {expected}"
        );
    }
}

#[test]
fn the_boundary_s_own_friction_overrides_the_wall_law_through_its_key_path() {
    // mu = 0.1 on the ramp: tan(20 deg) = 0.36 > (7/2) 0.1 = 0.35, so the sphere now slides.
    let theta = 20f64.to_radians();
    let mut table: toml::Table = toml::from_str(&format!(
        "[run]\nduration = 20\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n{}",
        incline(theta)
    ))
    .unwrap();
    set_key_path(&mut table, "boundary.ramp.mu", 0.1.into()).unwrap();
    let scene: Scene = toml::Value::Table(table).try_into().unwrap();
    assert_eq!(scene.boundary[0].mu, Some(0.1));
    let kn = scene.boundary_law(&scene.boundary[0]).kn;
    let mut e = engine(scene, vec![resting_sphere(theta, kn)]);
    let a = slope_acceleration(&mut e, theta);
    let expected = theta.sin() - 0.1 * theta.cos();
    assert!(
        ((a - expected) / expected).abs() < 1e-6,
        "a = {a}, expected {expected}"
    );
    let mut plain = toml::Table::new();
    set_key_path(&mut plain, "boundary", 1.into()).unwrap();
    assert_eq!(
        plain.get("boundary"),
        Some(&toml::Value::Integer(1)),
        "a plain key is set as it is"
    );
}

#[test]
fn contact_records_name_the_boundary_by_its_index_and_name() {
    let theta = 20f64.to_radians();
    // Two boundaries: the record's j is -(index + 1) of the one touched.
    let mut e = incline_engine(
        theta,
        "[[boundary]]\nname = \"roof\"\nshape = \"plane\"\npoint = [0, 0, 50]\nnormal = [0, 0, -1]\n",
    );
    e.set_recording(Recording::Full);
    e.step().unwrap();
    let records = e.contact_records().unwrap();
    assert_eq!(records.len(), 1, "{records:?}");
    let r = records[0];
    assert_eq!((r.kind, r.j), (ContactKind::Boundary, -1));
    let names = vec!["ramp".to_string(), "roof".to_string()];
    assert_eq!(r.kind.name(r.j, &names), "ramp");
    assert_eq!(ContactKind::Boundary.name(-2, &names), "roof");
    // The weight's normal component is what presses the sphere in.
    let expected = MASS * theta.cos();
    assert!((r.normal_force - expected).abs() < 1e-3 * expected, "{r:?}");
}

#[test]
fn a_checkpointed_state_carries_every_facet_history_bitwise() {
    // A sphere rolling in a box's corner region: several facets hold histories at once.
    let scene = scene_with(
        "[[boundary]]\nname = \"tray\"\nshape = \"box\"\ncenter = [0, 0, 2]\nsize = [4, 4, 4]\n",
    );
    let kn = scene.wall.kn;
    let overlap = MASS / kn;
    let start = particle(
        1,
        "small",
        0.5,
        Vector::new(1.2, 1.2, 0.5 - overlap),
        Vector::new(1.0, 0.7, 0.0),
    );
    let loaded = loaded(scene, vec![start]);
    let mut a = DemEngine::new(&loaded);
    let held = |e: &DemEngine| {
        let state = e.state();
        assert_eq!(state.boundary_slots, 6, "a closed box has six faces");
        state
            .boundary_shear
            .iter()
            .filter(|s| **s != Vector::ZERO)
            .count()
    };
    // Until it touches the floor and a side wall at once.
    for _ in 0..50_000 {
        a.step().unwrap();
        if held(&a) >= 2 {
            break;
        }
    }
    assert!(held(&a) >= 2, "the sphere rolls into a side wall");
    let state = a.state();
    let mut b = DemEngine::from_state(&loaded, &state);
    for _ in 0..5_000 {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(a.particles().position, b.particles().position);
    assert_eq!(a.particles().spin, b.particles().spin);
}

#[test]
fn a_sphere_through_a_boundary_is_caught_naming_it() {
    // Shot at a soft floor faster than one step's overlap can hold it.
    let mut scene = scene_with(
        "[[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\nkn = 10\n",
    );
    scene.run.dt = Some(9e-4);
    scene.run.on_guard = bnp::scene::GuardAction::Stop;
    let mut e = engine(
        scene,
        vec![particle(
            1,
            "small",
            0.5,
            Vector::new(0.0, 0.0, 0.6),
            Vector::new(0.0, 0.0, -2000.0),
        )],
    );
    let err = (0..100)
        .find_map(|_| e.step().err())
        .expect("the guard stops the run");
    assert!(
        matches!(&err, EngineError::WentThrough { boundary, .. } if boundary == "floor"),
        "{err}"
    );
    assert!(err.to_string().contains("boundary.floor.kn"), "{err}");
}

fn refused(scene: Scene, particles: Vec<PackedParticle>) -> String {
    match LoadedScene::from_parts(scene, particles) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_boundary_scenes_are_refused_naming_the_key_and_the_fix() {
    let theta = 20f64.to_radians();
    let sphere = || vec![resting_sphere(theta, 2e5)];
    let cases: Vec<(Scene, &str)> = vec![
        (
            {
                let mut s = scene_with(&incline(theta));
                s.vibration = Some(Default::default());
                s
            },
            "remove [vibration]",
        ),
        (
            scene_with(&format!("{}{}", incline(theta), incline(theta))),
            "boundary.ramp.name",
        ),
        (
            scene_with(&incline(theta).replace("ramp", "my ramp")),
            "boundary[0].name",
        ),
        (
            scene_with(&format!("{}mu = -1\n", incline(theta))),
            "boundary.ramp.mu",
        ),
        (
            scene_with(
                "[[boundary]]\nname = \"a\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\ngroup = \"g\"\n[[boundary]]\nname = \"b\"\nshape = \"plane\"\npoint = [0, 0, 9]\nnormal = [0, 0, -1]\ngroup = \"g\"\n[boundary.motion]\nkind = \"sine\"\nfrequency = 1\namplitude = 0.1\n",
            ),
            "boundary.b.motion",
        ),
    ];
    for (scene, expected) in cases {
        let message = refused(scene, sphere());
        assert!(message.contains(expected), "{expected}: {message}");
    }
    // A packing outside a boundary, and a boundary cutting through the packing.
    let below = particle(1, "small", 0.5, Vector::new(0.0, 0.0, -1.0), Vector::ZERO);
    let message = refused(scene_with(&incline(0.0)), vec![below]);
    assert!(message.contains("outside boundary `ramp`"), "{message}");
    let cut = particle(1, "small", 0.5, Vector::new(0.0, 0.0, 0.2), Vector::ZERO);
    let message = refused(scene_with(&incline(0.0)), vec![cut]);
    assert!(message.contains("cuts through the packing"), "{message}");
    // LAMMPS regions lie along x, y or z: an oblique tube is refused, naming the boundary.
    let tube = "[[boundary]]\nname = \"pipe\"\nshape = \"cylinder\"\ncenter = [0, 0, 0]\naxis = [0, 0.6, 0.8]\nradius = 3\n";
    let loaded = loaded(
        scene_with(tube),
        vec![particle(1, "small", 0.5, Vector::ZERO, Vector::ZERO)],
    );
    let err = bnp::lammps::deck::export_lammps(&loaded, &std::env::temp_dir().join("bnp-no-deck"))
        .map(|_| ())
        .expect_err("refused");
    assert!(
        err.to_string().contains("boundary.pipe") && err.to_string().contains("along x, y or z"),
        "{err}"
    );
}

/// A box of `size` on the floor z = 0 holding `counts` of species a (d 1) and b (d 1.5).
fn box_scene(size: [f64; 3], counts: [usize; 2], extra: &str) -> Scene {
    let text = format!(
        "[run]\nduration = 1\nsnapshots = []\n[[species]]\nname = \"a\"\ndiameter = 1.0\ndensity = 1.91\ncount = {}\n[[species]]\nname = \"b\"\ndiameter = 1.5\ndensity = 1.91\ncount = {}\n[[boundary]]\nname = \"tray\"\nshape = \"box\"\ncenter = [0, 0, {}]\nsize = [{}, {}, {}]\n{extra}",
        counts[0],
        counts[1],
        0.5 * size[2],
        size[0],
        size[1],
        size[2]
    );
    Scene::from_toml_str(&text, Path::new("box.toml")).expect("scene parses")
}

#[test]
fn prepare_fills_any_container_in_each_layout_with_the_placed_bodies() {
    use bnp::prepare::{lattice_bed_with, Layout};
    let mean_z = |bed: &[PackedParticle], species: &str| {
        let z: Vec<f64> = bed
            .iter()
            .filter(|p| *p.species == *species)
            .map(|p| p.position.z)
            .collect();
        z.iter().sum::<f64>() / z.len() as f64
    };
    let scene = box_scene([6.0, 6.0, 80.0], [150, 50], "");
    let layered = lattice_bed_with(&scene, 1, Layout::Layered).unwrap();
    // Every site is inside the box and clear of it: the scene's own check accepts the bed.
    let layered_bed = loaded(scene.clone(), layered.clone());
    assert_eq!(layered_bed.particles.len(), 200);
    let (a_top, b_bottom) = (
        layered
            .iter()
            .filter(|p| &*p.species == "a")
            .map(|p| p.position.z)
            .fold(0.0, f64::max),
        layered
            .iter()
            .filter(|p| &*p.species == "b")
            .map(|p| p.position.z)
            .fold(f64::INFINITY, f64::min),
    );
    assert!(
        a_top <= b_bottom,
        "layered: a below b ({a_top} vs {b_bottom})"
    );
    let mixed = lattice_bed_with(&scene, 1, Layout::Mixed).unwrap();
    loaded(scene.clone(), mixed.clone());
    let spread = (mean_z(&mixed, "a") - mean_z(&mixed, "b")).abs();
    let layered_spread = mean_z(&layered, "b") - mean_z(&layered, "a");
    assert!(
        spread < 0.25 * layered_spread,
        "mixed: {spread} vs layered {layered_spread}"
    );

    // A placed impactor keeps its position and gets its velocity in the settled packing.
    let with_place = box_scene(
        [6.0, 6.0, 80.0],
        [150, 50],
        "[[place]]\nspecies = \"b\"\nposition = [0, 0, 70]\nvelocity = [0, 0, -3]\n",
    );
    let bed = bnp::prepare::settle(
        &with_place,
        lattice_bed_with(&with_place, 2, Layout::Mixed).unwrap(),
        bnp::prepare::SettleParams {
            kinetic_energy_per_particle: 1e-3,
            max_time: 5.0,
        },
    )
    .unwrap();
    assert_eq!(
        bed.particles.len(),
        200,
        "the placed body counts in its species"
    );
    let impactor = &bed.particles[0];
    assert_eq!(impactor.position, Vector::new(0.0, 0.0, 70.0));
    assert_eq!(impactor.velocity, Vector::new(0.0, 0.0, -3.0));
    assert!(
        bed.particles[1..].iter().all(|p| p.position.z < 40.0),
        "the bed settled below it"
    );

    // More than the box holds, and a scene without sides, are refused naming the key.
    let full = lattice_bed_with(&box_scene([3.0, 3.0, 5.0], [150, 50], ""), 1, Layout::Mixed);
    assert!(full
        .unwrap_err()
        .to_string()
        .contains("the boundaries hold"));
    let open = lattice_bed_with(&scene_with(&incline(0.0)), 1, Layout::Mixed);
    assert!(open.unwrap_err().to_string().contains("do not enclose"));
}

/// A drum of radius 6 along x, 4 long, closed by disks, turning at `omega`; its spheres
/// dropped from the lattice (200 spheres); the free-surface angle after 20 t0.
fn drum_angle_after(omega: f64) -> f64 {
    drum_angle_in(omega, bnp::scene::Mode::Dem)
}

/// The same, in `mode`.
fn drum_angle_in(omega: f64, mode: bnp::scene::Mode) -> f64 {
    let motion = format!(
        "group = \"drum\"\n[boundary.motion]\nkind = \"rotate\"\naxis = [1, 0, 0]\nomega = {omega}\nramp = 2\n"
    );
    let mut scene = scene_with(&format!(
        "[[boundary]]\nname = \"drum\"\nshape = \"cylinder\"\ncenter = [0, 0, 0]\naxis = [1, 0, 0]\nradius = 6\nlength = 4\n{motion}\
         [[boundary]]\nname = \"front\"\nshape = \"disk\"\ncenter = [-2, 0, 0]\nnormal = [1, 0, 0]\nradius = 6\n{motion}\
         [[boundary]]\nname = \"back\"\nshape = \"disk\"\ncenter = [2, 0, 0]\nnormal = [-1, 0, 0]\nradius = 6\n{motion}"
    ));
    scene.species[0].count = 200;
    let bed = bnp::prepare::lattice_bed_with(&scene, 1, bnp::prepare::Layout::Mixed).unwrap();
    let mut e: Box<dyn Engine> = match mode {
        bnp::scene::Mode::Dem => Box::new(engine(scene, bed)),
        bnp::scene::Mode::Impulse => Box::new(impulse_engine(scene, bed, 2e-3)),
    };
    while e.time() < 20.0 {
        e.step().unwrap();
    }
    let p = e.particles();
    let angle = bnp::post::free_surface::free_surface_angle(&p.position, &p.radius, Vector::X, 1.0)
        .expect("a surface");
    angle.degrees * angle.up_direction.y.signum()
}

#[test]
fn a_turning_drum_tilts_its_free_surface_and_a_still_one_does_not() {
    // The turning drum carries its bed up one side until the surface slopes (a dynamic angle
    // of repose); the still drum's surface stays about level.
    let still = drum_angle_after(0.0);
    let turning = drum_angle_after(0.4);
    println!("free-surface angle: still {still:.1} deg, turning {turning:.1} deg");
    assert!(still.abs() < 8.0, "still drum: {still}");
    assert!(turning.abs() > 15.0, "turning drum: {turning}");
    // In impulse mode the drum is a kinematic rapier body turning with the same motion. Its
    // surface tilts less (10.5 degrees against 27.4): the rigid-tangent solver lets the bed
    // slip on the tube (docs/scenes.md). It tilts beyond the still drum's bound all the same.
    let impulse = drum_angle_in(0.4, bnp::scene::Mode::Impulse);
    println!("impulse mode: turning {impulse:.1} deg");
    assert!(
        impulse.abs() > 8.0,
        "turning drum in impulse mode: {impulse}"
    );
}

#[test]
fn a_shaken_boundary_scene_counts_cycles_of_its_sine_and_its_base_follows_it() {
    let scene = box_scene(
        [6.0, 6.0, 80.0],
        [150, 50],
        "group = \"c\"\n[boundary.motion]\nkind = \"sine\"\nfrequency = 0.107\ngamma = 3.39\n",
    );
    assert!(scene.counts_cycles());
    assert!((scene.time_unit() - 1.0 / 0.107).abs() < 1e-12);
    assert_eq!(scene.duration_t0(), scene.run.cycles / 0.107);
    // The series' base is the box's floor: A sin(omega t) with A from Gamma.
    let c = scene.container();
    let omega = 2.0 * std::f64::consts::PI * 0.107;
    let amplitude = 3.39 / (omega * omega);
    let t = 1.7;
    assert!((c.base_z(t) - amplitude * (omega * t).sin()).abs() < 1e-12);
    // A still or only rotating scene counts t0.
    let still = box_scene([6.0, 6.0, 80.0], [150, 50], "");
    assert!(!still.counts_cycles());
    assert_eq!(still.duration_t0(), still.run.duration);
    assert_eq!(still.container().base_z(t), 0.0);
}

#[test]
fn the_floor_of_a_gently_shaken_box_carries_the_bed_s_weight_as_base_contacts() {
    // Gamma = 0.1: the bed never leaves the floor; after it settles the floor carries its weight.
    let scene = box_scene(
        [6.0, 6.0, 80.0],
        [150, 50],
        "group = \"c\"\n[boundary.motion]\nkind = \"sine\"\nfrequency = 0.5\ngamma = 0.1\n",
    );
    let bed = bnp::prepare::lattice_bed_with(&scene, 1, bnp::prepare::Layout::Mixed).unwrap();
    let mut e = engine(scene, bed);
    while e.time() < 30.0 {
        e.step().unwrap();
    }
    let weight: f64 = e.particles().mass.iter().sum();
    let s = e.summary();
    println!(
        "base contacts {}, wall contacts {}, base force {:.2} against weight {weight:.2}",
        s.base_contacts, s.wall_contacts, s.base_force_z
    );
    assert!(s.base_contacts > 10 && s.wall_contacts > 10, "{s:?}");
    // The floor's acceleration is at most 0.1 g, and the walls' friction holds some weight.
    assert!(
        (s.base_force_z / weight - 1.0).abs() < 0.25,
        "{} vs {weight}",
        s.base_force_z
    );
}

/// Issue 29 item 2: `bnp metrics` gives what a scene's contents define. A bidisperse drum
/// (150 d = 1, 15 d = 1.5) turning at 0.4 rad/t0: its surface angle is the mean of the
/// snapshots' angles half a turn after it is up to speed, and tilted; its mixing index is in every snapshot, and
/// a freshly mixed bed is mixed. The same bed settled in a still box is at rest at the end:
/// its packing fraction is what `bnp prepare` computes of it, its coordination the series'.
#[test]
fn metrics_give_a_drum_its_surface_angle_a_mixture_its_mixing_and_a_bed_at_rest_its_packing() {
    let motion = "group = \"drum\"\n[boundary.motion]\nkind = \"rotate\"\naxis = [1, 0, 0]\nomega = 0.4\nramp = 2\n";
    let mut drum = box_scene([1.0, 1.0, 1.0], [150, 15], "");
    drum.boundary.clear();
    let walls = Scene::from_toml_str(
        &format!(
            "[[species]]\nname = \"a\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n\
             [[boundary]]\nname = \"drum\"\nshape = \"cylinder\"\ncenter = [0, 0, 0]\naxis = [1, 0, 0]\nradius = 6\nlength = 4\n{motion}\
             [[boundary]]\nname = \"front\"\nshape = \"disk\"\ncenter = [-2, 0, 0]\nnormal = [1, 0, 0]\nradius = 6\n{motion}\
             [[boundary]]\nname = \"back\"\nshape = \"disk\"\ncenter = [2, 0, 0]\nnormal = [-1, 0, 0]\nradius = 6\n{motion}"
        ),
        Path::new("drum.toml"),
    )
    .unwrap();
    drum.boundary = walls.boundary;
    drum.run.duration = 16.0;
    drum.run.snapshots = vec![0.0, 4.0, 8.0, 12.0, 16.0];
    let bed = bnp::prepare::lattice_bed_with(&drum, 1, bnp::prepare::Layout::Mixed).unwrap();
    let loaded = LoadedScene::from_parts(drum.clone(), bed).unwrap();
    let (_dir, out) = run_in_tempdir(&loaded);
    let metrics = bnp::post::metrics::metrics_of_run(
        &bnp::output::RunDirectory::open(&out),
        bnp::post::metrics::DEFAULT_RISE_FRACTION,
    )
    .unwrap();
    let run = bnp::output::RunDirectory::open(&out);
    let snapshot_angle = |stem: &str| {
        let p = bnp::scene::read_packing(&run.particles_csv(stem)).unwrap();
        let (x, a): (Vec<_>, Vec<_>) = p.iter().map(|p| (p.position, p.radius)).unzip();
        bnp::post::free_surface::free_surface_angle(&x, &a, Vector::X, 1.0)
            .unwrap()
            .degrees
            .abs()
    };
    // The snapshots half a turn or more after the ramp (2 + pi / 0.4 = 9.85 t0): 12 and 16.
    let expected = ["12.000", "16.000"].map(snapshot_angle).iter().sum::<f64>() / 2.0;
    let angle = metrics.surface_angle.expect("a drum's surface angle");
    println!(
        "drum: surface angle {angle:.1} deg, mixing {:?}",
        metrics.mixing_through_time
    );
    assert!(
        (angle - expected).abs() < 1e-9 && angle > 10.0,
        "{angle} against {expected}"
    );
    assert_eq!(metrics.mixing_through_time.len(), 5);
    let start = metrics.mixing_index_start.unwrap();
    assert!(
        start > 0.6 && start < 1.3,
        "a shuffled lattice is mixed: {start}"
    );
    assert_eq!(
        metrics.mixing_index_end,
        Some(metrics.mixing_through_time[4][1])
    );
    // The same drum's layered bed (the large spheres above the small) reads as segregated,
    // its cells two large diameters wide as the metric's (a single grid of three read 0.98
    // for a layered drum bed: its cells straddled the layers).
    let index_of = |layout| {
        let bed = bnp::prepare::lattice_bed_with(&drum, 1, layout).unwrap();
        let (x, a): (Vec<_>, Vec<_>) = bed.iter().map(|p| (p.position, p.radius)).unzip();
        let big: Vec<bool> = bed.iter().map(|p| &*p.species == "b").collect();
        bnp::post::mixing::lacey_index(&x, &a, &big, 3.0).unwrap()
    };
    let (layered, mixed) = (
        index_of(bnp::prepare::Layout::Layered),
        index_of(bnp::prepare::Layout::Mixed),
    );
    println!("lattice beds' mixing index: layered {layered:.2}, mixed {mixed:.2}");
    assert!(
        layered < 0.5 && mixed > 0.6 && mixed - layered > 0.25,
        "layered {layered}, mixed {mixed}"
    );
    assert_eq!(
        metrics.packing_fraction_at_rest, None,
        "a turning bed is not at rest"
    );

    // The mixture settled in a still box, run for 1 t0 with a snapshot at its end.
    let mut still = box_scene([8.0, 8.0, 20.0], [200, 20], "");
    still.run.snapshots = vec![1.0];
    let lattice = bnp::prepare::lattice_bed_with(&still, 1, bnp::prepare::Layout::Mixed).unwrap();
    let params = bnp::prepare::SettleParams {
        kinetic_energy_per_particle: 1e-6,
        max_time: 60.0,
    };
    let settled = bnp::prepare::settle(&still, lattice, params).unwrap();
    let (_dir, out) = run_in_tempdir(&LoadedScene::from_parts(still, settled.particles).unwrap());
    let run = bnp::output::RunDirectory::open(&out);
    let metrics =
        bnp::post::metrics::metrics_of_run(&run, bnp::post::metrics::DEFAULT_RISE_FRACTION)
            .unwrap();
    let fraction = metrics.packing_fraction_at_rest.expect("at rest");
    let prepared = settled.packing_fraction.unwrap();
    println!("box at rest: packing fraction {fraction:.4} (prepare {prepared:.4})");
    assert!(
        (fraction / prepared - 1.0).abs() < 2e-3,
        "{fraction} against {prepared}"
    );
    let series = run.read_series().unwrap();
    let coordination = series.column(bnp::output::SeriesColumn::Coordination);
    assert_eq!(metrics.coordination_at_rest, coordination.last().copied());
    assert!(
        metrics.surface_angle.is_none()
            && metrics.notes.iter().any(|n| n.contains("horizontal axis"))
    );
}
