//! `bnp export lammps`: the same scene as a LAMMPS input deck and data file.
//!
//! The law maps onto `pair_style gran/hooke/history` (or `gran/hertz/history`) and
//! `fix wall/gran` for base and cylinder, which integrate the same Silbert et al. law with
//! `fix nve/sphere`'s velocity Verlet. A vibrating container is exported in its own frame:
//! `fix wall/gran`'s `wiggle` moves a wall by A (1 - cos(omega t)), a quarter period off bnp's
//! z(t) = A sin(omega t), and a quarter period is no whole number of steps. In the frame of the
//! container (base and wall one rigid body) the walls are still and gravity becomes
//! g - A omega^2 sin(omega t), exactly the same dynamics; initial velocities are shifted by
//! -A omega, the printed series are converted back to the lab frame, and dumped positions and
//! velocities are in the container frame (add base_z and its velocity for the lab). The
//! deck prints the series columns it can compute to `series.csv` (columns it cannot are left
//! empty) and writes a `dump custom` + `dump local` pair at each snapshot time for
//! `bnp analyze --format lammps`.

use super::error::ExportError;
use crate::contact::law::LawParams;
use crate::output::SeriesColumn;
use crate::scene::{ForceModel, LoadedScene, Scene};
use rapier3d_f64::math::Vector;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The files of an exported scene.
#[derive(Debug, Clone)]
pub struct ExportedDeck {
    /// `in.bnp`, the input script.
    pub input: PathBuf,
    /// `data.bnp`, the particles.
    pub data: PathBuf,
    /// Features approximated, also written as comments at the top of the deck.
    pub warnings: Vec<String>,
}

/// Unit conversion of the Hertzian stiffness (not the law's factor f): bnp's
/// f = sqrt(delta / d) against LAMMPS' sqrt(delta R_eff), for a pair of radii (a, b):
/// kn_lammps = kn / sqrt(d R_eff). For a wall, d = 2a and R_eff = a.
fn lammps_hertz_stiffness_scale(a: f64, b: Option<f64>) -> f64 {
    match b {
        Some(b) => 1.0 / ((a + b) * a * b / (a + b)).sqrt(),
        None => 1.0 / (2.0 * a * a).sqrt(),
    }
}

/// Whether the deck defines a variable of the column's name (the others stay empty: LAMMPS
/// has no per-wall contact counts, base force or largest overlap to print).
fn lammps_computes(column: SeriesColumn) -> bool {
    match column {
        SeriesColumn::T
        | SeriesColumn::Cycle
        | SeriesColumn::BaseZ
        | SeriesColumn::LargeZ
        | SeriesColumn::LargeVz
        | SeriesColumn::SmallComZ
        | SeriesColumn::SmallComVz
        | SeriesColumn::Coordination
        | SeriesColumn::Contacts
        | SeriesColumn::KineticEnergy => true,
        SeriesColumn::CoordinationRepulsive
        | SeriesColumn::WallContacts
        | SeriesColumn::BaseContacts
        | SeriesColumn::BaseForceZ
        | SeriesColumn::MaxOverlap => false,
    }
}

/// Checks what LAMMPS can express and returns the warnings for what it approximates.
fn check(scene: &Scene) -> Result<Vec<String>, ExportError> {
    let mut warnings = Vec::new();
    if let Some(b) = scene.body.first() {
        return Err(ExportError::Unsupported {
            feature: format!("rigid body `{}`", b.name),
            why: "the export does not yet write a body as a fix rigid/small clump".into(),
            key: format!("body.{}", b.name),
        });
    }
    if scene.damping.air > 0.0 {
        return Err(ExportError::Unsupported {
            feature: "air (slip-velocity) damping".into(),
            why: "fix viscous damps the absolute velocity, not the velocity relative to air moving with the base".into(),
            key: "damping.air".into(),
        });
    }
    if scene.contact.clip_attractive {
        return Err(ExportError::Unsupported {
            feature: "contact.clip_attractive".into(),
            why: "this LAMMPS release's gran pair styles have no limit_damping keyword".into(),
            key: "contact.clip_attractive".into(),
        });
    }
    if !scene.container.wall_moves && scene.vibration.is_some() {
        return Err(ExportError::Unsupported {
            feature: "a still wall around a vibrating base".into(),
            why: "the deck runs in the container's frame, where such a wall would move with a velocity fix wall/gran wiggle cannot phase-match to A omega cos(omega t)".into(),
            key: "container.wall_moves".into(),
        });
    }
    if scene
        .vibration
        .as_ref()
        .is_some_and(|v| !v.changes.is_empty())
    {
        return Err(ExportError::Unsupported {
            feature: "drive changes during the run".into(),
            why: "the deck's frame gravity is one sine A omega^2 sin(omega t) for the whole run"
                .into(),
            key: "vibration.changes".into(),
        });
    }
    if scene.sink.is_some() {
        if scene.boundary.is_empty() {
            return Err(ExportError::Unsupported {
                feature: "a [sink] under the paper's container".into(),
                why: "the deck runs the paper's container in its own frame, where the box floor that removes particles would move".into(),
                key: "sink".into(),
            });
        }
        warnings.push("particles past the [sink] leave the box and are lost (thermo_modify lost ignore), at the next reneighbouring rather than the step they cross it; series.csv has no particles column".into());
    }
    let friction = scene.particle_law().has_friction() || scene.wall_law().has_friction();
    if friction && !scene.contact.lammps_zero_history {
        warnings.push("LAMMPS' setup gives a contact that slides at t = 0 with no history no tangential force for the first half step, where bnp gives it mu |F_n|; to compare contact by contact, run bnp with contact.lammps_zero_history = true and run.contact_forces = \"end_of_step\" (docs/comparing.md)".into());
    }
    let moving_region = (scene.boundaries().unwrap_or_default().iter())
        .any(|b| !matches!(b.motion, crate::boundary::Motion::Still));
    if moving_region {
        warnings.push("LAMMPS infers a moving region's velocity by a backward difference of its displacement (zero at step 0), where bnp uses the motion's own: contact damping at a moving [[boundary]] differs at step 0 by its whole velocity, then by about half its acceleration times dt (docs/comparing.md)".into());
    }
    if scene.vibration.is_some() {
        warnings.push("run in the container's frame (gravity g - A omega^2 sin(omega t), walls still); dumps hold container-frame z and vz, series.csv the lab frame".into());
    }
    if scene.contact.model == ForceModel::Hertz {
        let radii: Vec<f64> = scene.species.iter().map(|s| s.diameter / 2.0).collect();
        if radii.len() > 1 || scene.species.iter().any(|s| s.polydispersity > 0.0) {
            warnings.push(format!(
                "Hertzian stiffness converted for {}-{} pairs (kn_lammps = kn / sqrt(d R_eff)); LAMMPS' single coefficient set makes other pairs differ by their own sqrt(d R_eff)",
                scene.species[0].name, scene.species[0].name
            ));
        }
    }
    if scene.boundary.is_empty() {
        warnings.push(format!(
            "the cylinder is infinite in LAMMPS (zcylinder); bnp's is {} d0 tall",
            scene.container.height
        ));
    } else {
        warnings.push("the [[boundary]] walls are fix wall/gran/region, in the lab frame: dumps hold lab-frame positions".into());
    }
    Ok(warnings)
}

/// Writes `in.bnp` and `data.bnp` into `out`.
pub fn export_lammps(loaded: &LoadedScene, out: &Path) -> Result<ExportedDeck, ExportError> {
    let scene = &loaded.scene;
    let warnings = check(scene)?;
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| ExportError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let data = out.join("data.bnp");
    std::fs::write(&data, data_file(loaded)).map_err(io(&data))?;
    let input = out.join("in.bnp");
    std::fs::write(&input, input_deck(loaded, &warnings)?).map_err(io(&input))?;
    // The resolved scene, so `bnp import lammps` can turn the outputs into a bnp run directory.
    let scene_path = out.join("scene.toml");
    std::fs::write(&scene_path, loaded.scene.to_resolved_toml()).map_err(io(&scene_path))?;
    Ok(ExportedDeck {
        input,
        data,
        warnings,
    })
}

/// `atom_style sphere` data: id type diameter density x y z, and velocities with spins.
fn data_file(loaded: &LoadedScene) -> String {
    let scene = &loaded.scene;
    let r = scene.container.diameter / 2.0;
    let amplitude = scene.vibration.as_ref().map_or(0.0, |v| v.amplitude);
    let top = loaded
        .particles
        .iter()
        .map(|p| p.position.z)
        .fold(scene.container.height, f64::max);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "LAMMPS data file written by bnp {} for scene {}\n",
        env!("CARGO_PKG_VERSION"),
        scene.name
    );
    let _ = writeln!(
        s,
        "{} atoms\n{} atom types\n",
        loaded.particles.len(),
        scene.species.len()
    );
    let (lo, hi) = if scene.boundary.is_empty() {
        (
            Vector::new(-r - 1.0, -r - 1.0, -amplitude - 1.0),
            Vector::new(r + 1.0, r + 1.0, top + amplitude + 10.0),
        )
    } else {
        let positions: Vec<Vector> = loaded.particles.iter().map(|p| p.position).collect();
        super::regions::deck_box(scene, &positions)
    };
    let _ = writeln!(
        s,
        "{:e} {:e} xlo xhi\n{:e} {:e} ylo yhi\n{:e} {:e} zlo zhi\n",
        lo.x, hi.x, lo.y, hi.y, lo.z, hi.z
    );
    let _ = writeln!(s, "Atoms # sphere\n");
    for p in &loaded.particles {
        let k = scene
            .species
            .iter()
            .position(|sp| *sp.name == *p.species)
            .expect("validated species");
        let x = p.position;
        let _ = writeln!(
            s,
            "{} {} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
            p.id,
            k + 1,
            2.0 * p.radius,
            scene.species[k].density,
            x.x,
            x.y,
            x.z
        );
    }
    // Container-frame velocities: the base moves at A omega at t = 0.
    let frame_vz = scene.vibration.as_ref().map_or(0.0, |v| {
        v.amplitude * 2.0 * std::f64::consts::PI * v.frequency
    });
    let _ = writeln!(s, "\nVelocities\n");
    for p in &loaded.particles {
        let (v, w) = (p.velocity, p.spin);
        let _ = writeln!(
            s,
            "{} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
            p.id,
            v.x,
            v.y,
            v.z - frame_vz,
            w.x,
            w.y,
            w.z
        );
    }
    s
}

/// The input deck. `lmp -in in.bnp -var dry 1` stops after setting up (run 0).
fn input_deck(loaded: &LoadedScene, warnings: &[String]) -> Result<String, ExportError> {
    let scene = &loaded.scene;
    let dt = loaded.dt();
    let c = &scene.contact;
    let w = &scene.wall;
    let hertz = c.model == ForceModel::Hertz;
    let small_radius = scene.species[0].diameter / 2.0;
    let (pair_factor, wall_factor) = if hertz {
        (
            lammps_hertz_stiffness_scale(small_radius, Some(small_radius)),
            lammps_hertz_stiffness_scale(small_radius, None),
        )
    } else {
        (1.0, 1.0)
    };
    let style = if hertz {
        "hertz/history"
    } else {
        "hooke/history"
    };
    let total_steps = loaded.total_steps();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# LAMMPS deck written by bnp {} for scene `{}` (reduced units: d0 = m0 = g = 1).",
        env!("CARGO_PKG_VERSION"),
        scene.name
    );
    let _ = writeln!(s, "# Run: lmp -in in.bnp   (or mpirun -np N lmp -in in.bnp); dry run: lmp -in in.bnp -var dry 1; the first N steps: -var steps N");
    for warning in warnings {
        let _ = writeln!(s, "# NOTE: {warning}");
    }
    let _ = writeln!(s, "variable dry index 0\nvariable steps index {total_steps}\nunits lj\natom_style sphere\ndimension 3\nboundary f f f\nnewton off\ncomm_modify vel yes");
    let _ = writeln!(s, "read_data data.bnp");
    let _ = writeln!(
        s,
        "neighbor {} bin\nneigh_modify delay 0 every 1 check yes",
        scene.run.skin.max(0.1)
    );
    // The five coefficients of a gran style, and dampflag 1 (tangential damping on).
    let coefficients = |kn: f64, kt: f64, gamma_n: f64, gamma_t: f64, mu: f64, factor: f64| {
        format!(
            "{style} {:e} {:e} {:e} {:e} {mu:e} 1",
            kn * factor,
            kt * factor,
            gamma_n * factor,
            gamma_t * factor
        )
    };
    let _ = writeln!(
        s,
        "pair_style gran/{}\npair_coeff * *",
        coefficients(
            c.kn,
            scene.contact_kt(),
            c.gamma_n,
            c.gamma_t,
            c.mu,
            pair_factor
        )
    );
    let (amplitude, omega) = scene.vibration.as_ref().map_or((0.0, 0.0), |v| {
        (v.amplitude, 2.0 * std::f64::consts::PI * v.frequency)
    });
    if scene.boundary.is_empty() {
        let wall_args = coefficients(
            w.kn,
            scene.wall_kt(),
            w.gamma_n,
            w.gamma_t,
            w.mu,
            wall_factor,
        );
        let _ = writeln!(s, "fix base all wall/gran {wall_args} zplane 0.0 NULL");
        let _ = writeln!(
            s,
            "fix wall all wall/gran {wall_args} zcylinder {:e}",
            scene.container.diameter / 2.0
        );
        let _ = writeln!(s, "variable base_z equal {amplitude:e}*sin({omega:e}*time)\nvariable base_vz equal {:e}*cos({omega:e}*time)", amplitude * omega);
        // The deck runs in the container's frame, which moves with the base.
        let _ = writeln!(
            s,
            "variable frame_z equal v_base_z\nvariable frame_vz equal v_base_vz"
        );
        let _ = writeln!(
            s,
            "variable gravity equal {:e}-{:e}*sin({omega:e}*time)",
            scene.gravity.g,
            amplitude * omega * omega
        );
        let _ = writeln!(s, "fix gravity all gravity v_gravity vector 0 0 -1");
    } else {
        let walls = super::regions::boundary_walls(scene, |law: &LawParams| {
            coefficients(
                law.kn,
                law.kt,
                law.gamma_n,
                law.gamma_t,
                law.mu,
                wall_factor,
            )
        })?;
        s.push_str(&walls);
        // The lab frame; the series' base is the scene's vertical sine, if it has one.
        let drive = scene.drive();
        let segment = drive.segments()[0];
        let (a, w) = (segment.amplitude, segment.omega);
        let _ = writeln!(s, "variable base_z equal {a:e}*sin({w:e}*time)\nvariable base_vz equal {:e}*cos({w:e}*time)", a * w);
        let _ = writeln!(s, "variable frame_z equal 0\nvariable frame_vz equal 0");
        let _ = writeln!(
            s,
            "fix gravity all gravity {:e} vector 0 0 -1",
            scene.gravity.g
        );
    }
    if scene.damping.background > 0.0 {
        let _ = writeln!(
            s,
            "fix background all viscous {:e}",
            scene.damping.background
        );
    }
    let _ = writeln!(s, "fix integrate all nve/sphere\ntimestep {dt:e}");

    write_series_section(&mut s, loaded);
    write_snapshot_section(&mut s, loaded);
    let _ = writeln!(s, "if \"${{dry}} == 1\" then \"run 0\" \"quit\"");
    let _ = writeln!(s, "run ${{steps}}");
    Ok(s)
}

/// The deck's series: a variable per column of bnp's `series.csv` it can compute (lab frame),
/// printed every series interval under the same header; the others are left empty.
fn write_series_section(s: &mut String, loaded: &LoadedScene) {
    let scene = &loaded.scene;
    let unit = scene.time_unit();
    let series_every = ((scene.run.series_every * unit / loaded.dt()).round() as u64).max(1);
    let large_type = scene.large_species().map(|k| k + 1);
    let _ = writeln!(
        s,
        "compute contacts all contact/atom\ncompute contact_sum all reduce sum c_contacts"
    );
    let _ = writeln!(
        s,
        "compute translational all ke\ncompute rotational all erotate/sphere"
    );
    let _ = writeln!(
        s,
        "variable t equal time\nvariable cycle equal time/{unit:e}"
    );
    let small_group = match large_type {
        Some(t) => {
            let _ = writeln!(s, "group large type {t}\ngroup small subtract all large");
            let _ = writeln!(s, "variable large_z equal xcm(large,z)+v_frame_z\nvariable large_vz equal vcm(large,z)+v_frame_vz");
            "small"
        }
        None => {
            let _ = writeln!(
                s,
                "variable large_z string \"\"\nvariable large_vz string \"\""
            );
            "all"
        }
    };
    let _ = writeln!(s, "variable small_com_z equal xcm({small_group},z)+v_frame_z\nvariable small_com_vz equal vcm({small_group},z)+v_frame_vz");
    let _ = writeln!(s, "variable coordination equal c_contact_sum/count(all)\nvariable contacts equal round(c_contact_sum/2)");
    // Lab-frame kinetic energy from the container-frame one: + V P_z + M V^2 / 2.
    let _ = writeln!(s, "variable kinetic_energy equal c_translational+c_rotational+v_frame_vz*mass(all)*vcm(all,z)+0.5*mass(all)*v_frame_vz^2");
    // (thermo_style resets thermo_modify's settings, so they follow it.) Particles past a
    // sink leave the box and are lost, which is no error.
    let lost = if scene.sink.is_some() {
        " lost ignore"
    } else {
        ""
    };
    let _ = writeln!(
        s,
        "thermo {series_every}\nthermo_style custom step time c_contact_sum\nthermo_modify norm no{lost}"
    );
    let row: Vec<String> = SeriesColumn::ALL
        .map(|c| {
            if lammps_computes(c) {
                format!("${{{}}}", c.name())
            } else {
                String::new()
            }
        })
        .to_vec();
    let _ = writeln!(
        s,
        "fix series all print {series_every} \"{}\" file series.csv screen no title \"{}\"",
        row.join(","),
        SeriesColumn::header()
    );
}

/// The deck's snapshots: the particle + contact dump pair `bnp analyze` reads, at the snapshot
/// steps of one run, chosen by a variable that returns the next snapshot step (LAMMPS replaces
/// * by the step).
fn write_snapshot_section(s: &mut String, loaded: &LoadedScene) {
    let scene = &loaded.scene;
    let (unit, dt, total_steps) = (scene.time_unit(), loaded.dt(), loaded.total_steps());
    let _ = writeln!(s, "compute pl all property/local patom1 patom2\ncompute pf all pair/local dist force fx fy fz p1 p2 p3");
    let mut steps: Vec<u64> = scene
        .run
        .snapshots
        .iter()
        .map(|t| (t * unit / dt).round() as u64)
        .filter(|&k| k > 0 && k <= total_steps)
        .collect();
    steps.sort_unstable();
    steps.dedup();
    if !steps.is_empty() {
        let mut next = String::new();
        let mut previous: Option<u64> = None;
        for &k in &steps {
            let lower = previous.map_or(String::new(), |p| format!("(step>={p})*"));
            let _ = write!(next, "{lower}(step<{k})*{k}+");
            previous = Some(k);
        }
        let _ = write!(
            next,
            "(step>={})*{}",
            steps.last().expect("non-empty"),
            u64::MAX / 4
        );
        let _ = writeln!(s, "variable next_snapshot equal \"{next}\"");
        let _ = writeln!(s, "dump particles all custom 1 particles_*.dump id type radius mass x y z vx vy vz omegax omegay omegaz fx fy fz tqx tqy tqz\ndump_modify particles every v_next_snapshot first no format float %.17g");
        let _ = writeln!(
            s,
            "dump contacts all local 1 contacts_*.dump c_pl[1] c_pl[2] c_pf[1] c_pf[2] c_pf[3] c_pf[4] c_pf[5] c_pf[6] c_pf[7] c_pf[8]\ndump_modify contacts every v_next_snapshot first no format float %.17g"
        );
    }
}
