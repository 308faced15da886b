//! `bnp bench stability`: the extremes matrix of issue 5. Every cell (stiffness, time step,
//! damping, friction, mass ratio, mode) runs one small purpose-made scene in a still
//! container: a heavy sphere dropped on a small one resting on the base, and a spinning
//! sphere thrown at the wall. A cell must end one of three ways, never in silent garbage:
//! refused before the first step (time-step limits), stopped by a runtime guard with its
//! cause, or finished with bounded energy, small overlaps and every particle inside.

use crate::engine::build_engine;
use crate::scene::{LoadedScene, Mode, PackedParticle, Scene, SpeciesParams};
use rapier3d_f64::math::Vector;
use rayon::prelude::*;

/// One cell of the matrix.
#[derive(Debug, Clone)]
pub struct Cell {
    /// Normal stiffness, m0 g / d0.
    pub kn: f64,
    /// `dem` or `impulse`.
    pub mode: Mode,
    /// The step as written in the table: "t_c/25" or "5e-3".
    pub dt_label: String,
    /// Time step, t0.
    pub dt: f64,
    /// "0", "table" (Table I's 40) or "overdamped" (3x critical).
    pub damping_label: &'static str,
    /// Normal damping, 1/t0.
    pub gamma_n: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// Large-to-small mass ratio.
    pub mass_ratio: f64,
}

/// How a cell ended.
#[derive(Debug, Clone)]
pub struct CellOutcome {
    /// The cell.
    pub cell: Cell,
    /// "stable", "stopped" or "refused".
    pub outcome: &'static str,
    /// The error for refused and stopped cells; for stable ones the largest overlap over the
    /// smaller radius and the final over the initial energy.
    pub detail: String,
    /// What the guards do when a refused cell is forced with `--unsafe-dt` ("stable" or
    /// "stopped: cause"); empty for cells that were not refused.
    pub forced: String,
}

/// Simulated time of each cell, t0: the heavy sphere lands and rolls off, the thrown one
/// bounces off the wall.
const CELL_DURATION: f64 = 0.5;

/// The matrix of issue 5: kn 2e4 ... 1e10, dt t_c/100 ... t_c/2 (dem) and the impulse ladder,
/// gamma_n 0 / Table I / overdamped, mu 0 / 0.5 / 1, mass ratio 1 / 223.7.
pub fn matrix() -> Vec<Cell> {
    let mut cells = Vec::new();
    for kn in [2e4, 2e5, 2e7, 1e10] {
        for (damping_label, gamma_of) in [
            ("0", None),
            ("table", Some(40.0)),
            ("overdamped", None::<f64>),
        ] {
            for mu in [0.0, 0.5, 1.0] {
                for mass_ratio in [1.0, 223.7] {
                    // Overdamped for every pair: 3x the critical gamma_n = 2 sqrt(kn / m_eff) of
                    // the lightest pair (two small spheres, m_eff = m/2).
                    let m_small = small_species().mass_of(1.0);
                    let gamma_n = match (damping_label, gamma_of) {
                        ("overdamped", _) => 3.0 * 2.0 * (kn / (0.5 * m_small)).sqrt(),
                        (_, Some(g)) => g,
                        _ => 0.0,
                    };
                    let tc = cell_scene(kn, gamma_n, mu, mass_ratio, Mode::Dem, 1.0)
                        .time_step_limits()
                        .tc_min;
                    let mut push = |mode, dt_label: String, dt| {
                        cells.push(Cell {
                            kn,
                            mode,
                            dt_label,
                            dt,
                            damping_label,
                            gamma_n,
                            mu,
                            mass_ratio,
                        })
                    };
                    for divisor in [100.0, 25.0, 5.0, 2.0] {
                        push(Mode::Dem, format!("t_c/{divisor}"), tc / divisor);
                    }
                    for dt in [2e-4, 5e-3, 5e-2] {
                        push(Mode::Impulse, format!("{dt:e}"), dt);
                    }
                }
            }
        }
    }
    cells
}

fn small_species() -> SpeciesParams {
    SpeciesParams {
        name: "small".into(),
        diameter: 1.0,
        density: 1.91,
        count: 2,
        polydispersity: 0.0,
    }
}

/// Table I everywhere except the cell's parameters (particle and wall alike); the heavy
/// sphere has the small one's size and `mass_ratio` times its density.
fn cell_scene(kn: f64, gamma_n: f64, mu: f64, mass_ratio: f64, mode: Mode, dt: f64) -> Scene {
    let mut scene = Scene {
        name: "stability-cell".into(),
        vibration: None,
        ..Scene::default()
    };
    scene.run.mode = mode;
    // The cells run side by side on rayon's pool: each engine on one thread of its own.
    scene.run.threads = 1;
    scene.run.dt = Some(dt);
    scene.run.duration = CELL_DURATION;
    scene.run.snapshots.clear();
    scene.container.height = 20.0;
    scene.contact.kn = kn;
    scene.contact.gamma_n = gamma_n;
    scene.contact.mu = mu;
    scene.wall.kn = kn;
    scene.wall.gamma_n = gamma_n;
    scene.wall.mu = mu;
    let mut heavy = small_species();
    heavy.name = "heavy".into();
    heavy.density *= mass_ratio;
    heavy.count = 1;
    scene.species = vec![small_species(), heavy];
    scene
}

fn cell_particles() -> Vec<PackedParticle> {
    let sphere = |id, species: &str, position, velocity, spin| PackedParticle {
        id,
        species: species.into(),
        position,
        radius: 0.5,
        velocity,
        spin,
    };
    vec![
        sphere(
            1,
            "small",
            Vector::new(0.0, 0.0, 0.5),
            Vector::ZERO,
            Vector::ZERO,
        ),
        sphere(
            2,
            "small",
            Vector::new(5.0, 0.0, 3.0),
            Vector::new(3.0, 1.0, 0.0),
            Vector::new(0.0, 0.0, 30.0),
        ),
        sphere(
            3,
            "heavy",
            Vector::new(0.3, 0.0, 1.7),
            Vector::new(0.0, 0.0, -1.0),
            Vector::ZERO,
        ),
    ]
}

/// Runs one cell: refused up front, stopped by a guard, or stable.
pub fn run_cell(cell: &Cell) -> CellOutcome {
    let scene = cell_scene(
        cell.kn,
        cell.gamma_n,
        cell.mu,
        cell.mass_ratio,
        cell.mode,
        cell.dt,
    );
    let outcome = |outcome, detail: String, forced: String| CellOutcome {
        cell: cell.clone(),
        outcome,
        detail,
        forced,
    };
    let loaded = match LoadedScene::from_parts(scene.clone(), cell_particles()) {
        Ok(loaded) => loaded,
        Err(refusal) => {
            let mut forced_scene = scene;
            forced_scene.run.unsafe_dt = true;
            let forced = LoadedScene::from_parts(forced_scene, cell_particles())
                .expect("a stability cell is valid but for its step");
            let forced = match simulate(&forced) {
                Ok(_) => "stable".to_string(),
                Err(cause) => format!("stopped: {cause}"),
            };
            return outcome("refused", refusal.to_string(), forced);
        }
    };
    match simulate(&loaded) {
        Ok(detail) => outcome("stable", detail, String::new()),
        Err(cause) => outcome("stopped", cause, String::new()),
    }
}

/// Steps the cell to its end; the guards turn an unphysical state into the error.
fn simulate(loaded: &LoadedScene) -> Result<String, String> {
    let mut engine = build_engine(loaded);
    let energy_start = engine.mechanical_energy();
    let steps = (CELL_DURATION / engine.dt()).round() as u64;
    let mut deepest: f64 = 0.0;
    for _ in 0..steps {
        engine.step().map_err(|e| e.to_string())?;
        deepest = deepest.max(engine.summary().deepest.fraction);
    }
    Ok(format!(
        "max overlap {:.2e} of the radius, energy end/start {:.4}",
        deepest,
        engine.mechanical_energy() / energy_start
    ))
}

/// Every cell, on rayon's pool.
pub fn bench_stability() -> Vec<CellOutcome> {
    matrix().par_iter().map(run_cell).collect()
}

/// The outcomes as a Markdown table, headed by a count per stiffness and step.
pub fn to_markdown(outcomes: &[CellOutcome]) -> String {
    let mut out = String::from(
        "| kn | mode | dt | stable | stopped | refused (forced: stable / stopped) |\n|---|---|---|---|---|---|\n",
    );
    let mut groups: Vec<(f64, Mode, String)> = Vec::new();
    for o in outcomes {
        let key = (o.cell.kn, o.cell.mode, o.cell.dt_label.clone());
        if !groups.contains(&key) {
            groups.push(key);
        }
    }
    for (kn, mode, dt) in &groups {
        let group: Vec<&CellOutcome> = outcomes
            .iter()
            .filter(|o| o.cell.kn == *kn && o.cell.mode == *mode && &o.cell.dt_label == dt)
            .collect();
        let count = |what: &str| group.iter().filter(|o| o.outcome == what).count();
        let forced_stable = group.iter().filter(|o| o.forced == "stable").count();
        let forced_stopped = group
            .iter()
            .filter(|o| o.forced.starts_with("stopped"))
            .count();
        out += &format!(
            "| {kn:e} | {} | {dt} | {} | {} | {} ({forced_stable} / {forced_stopped}) |\n",
            format!("{mode:?}").to_lowercase(),
            count("stable"),
            count("stopped"),
            count("refused"),
        );
    }
    out += "\n| kn | mode | dt | gamma_n | mu | mass ratio | outcome | detail | forced with --unsafe-dt |\n|---|---|---|---|---|---|---|---|---|\n";
    for o in outcomes {
        let c = &o.cell;
        out += &format!(
            "| {:e} | {} | {} | {} ({:.4e}) | {} | {} | {} | {} | {} |\n",
            c.kn,
            format!("{:?}", c.mode).to_lowercase(),
            c.dt_label,
            c.damping_label,
            c.gamma_n,
            c.mu,
            c.mass_ratio,
            o.outcome,
            o.detail.replace('|', "/"),
            o.forced.replace('|', "/"),
        );
    }
    out
}
