//! `bnp._bnp`: the Python face of the bnp library (design §14). A thin layer: every check and
//! every number comes from the Rust library, so Python sees the CLI's errors and its bits.
//! Arrays handed out are copies (writing to them cannot touch the engine); long calls release
//! the GIL and stop cleanly on Ctrl-C.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

create_exception!(
    _bnp,
    BnpError,
    PyException,
    "An error of bnp: the message names the key, file or value and the fix, as the command line does."
);

fn error(e: impl std::fmt::Display) -> PyErr {
    BnpError::new_err(e.to_string())
}

/// Steps between checks for Ctrl-C while stepping with the GIL released.
const STEPS_BETWEEN_SIGNAL_CHECKS: u64 = 200;

/// Python's value of a TOML value.
fn toml_to_py(py: Python<'_>, value: &toml::Value) -> PyResult<Py<PyAny>> {
    Ok(match value {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any().unbind(),
        toml::Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(toml_to_py(py, item)?)?;
            }
            list.into_any().unbind()
        }
        toml::Value::Table(table) => {
            let dict = PyDict::new(py);
            for (k, v) in table {
                dict.set_item(k, toml_to_py(py, v)?)?;
            }
            dict.into_any().unbind()
        }
    })
}

/// A Python value written as TOML for `--set`'s parser: a number, a bool, a list, and a str
/// always as a TOML string (so `"2024"` stays a name).
fn py_to_toml_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(b) = value.extract::<bool>() {
        return Ok(b.to_string());
    }
    if let Ok(i) = value.extract::<i64>() {
        return Ok(i.to_string());
    }
    if let Ok(f) = value.extract::<f64>() {
        return Ok(toml::Value::Float(f).to_string());
    }
    if let Ok(s) = value.extract::<String>() {
        return Ok(toml::Value::String(s).to_string());
    }
    if let Ok(items) = value.extract::<Vec<Bound<'_, PyAny>>>() {
        let cells: PyResult<Vec<String>> = items.iter().map(py_to_toml_text).collect();
        return Ok(format!("[{}]", cells?.join(", ")));
    }
    Err(BnpError::new_err(format!(
        "cannot write {} as a scene value: give a number, a string, a bool or a list of them",
        value.repr()?
    )))
}

/// Python's object of a JSON value.
fn json_to_py(py: Python<'_>, value: &serde_json::Value) -> PyResult<Py<PyAny>> {
    let json = py.import("json")?;
    Ok(json.call_method1("loads", (value.to_string(),))?.unbind())
}

fn vectors(py: Python<'_>, v: &[bnp::Vector]) -> PyResult<Py<PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| [x.x, x.y, x.z]).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([v.len(), 3])?.unbind())
}

fn to_vectors(array: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<bnp::Vector>> {
    let view = array.as_array();
    if view.ncols() != 3 {
        return Err(BnpError::new_err(format!(
            "{what}: an (N, 3) array is needed, got shape {:?}",
            view.shape()
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| bnp::Vector::new(r[0], r[1], r[2]))
        .collect())
}

/// A scene: a TOML file's keys with the paper's Table I defaults, read and changed by the key
/// paths of `--set` (`contact.mu`, `species.large.diameter`, `boundary.ramp.mu`).
#[pyclass(module = "bnp._bnp", name = "Scene")]
#[derive(Clone)]
struct PyScene {
    scene: bnp::Scene,
}

#[pymethods]
impl PyScene {
    /// Reads a scene file (its packing and meshes relative to it).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyScene> {
        Ok(PyScene {
            scene: bnp::Scene::load(&path).map_err(error)?,
        })
    }

    /// A scene from TOML text (relative paths from the working directory).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<PyScene> {
        Ok(PyScene {
            scene: bnp::Scene::from_toml(text).map_err(error)?,
        })
    }

    /// Sets the key at `path` to `value`, with the errors `--set path=value` gives.
    fn set(&mut self, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let text = py_to_toml_text(value)?;
        self.scene.set(path, &text).map_err(error)
    }

    /// The value at `path` as the scene would run it (derived defaults filled in).
    fn get(&self, py: Python<'_>, path: &str) -> PyResult<Py<PyAny>> {
        toml_to_py(py, &self.scene.get(path).map_err(error)?)
    }

    /// Checks the scene as a run does before it starts (not its packing).
    fn check(&self) -> PyResult<()> {
        self.scene.check().map_err(error)
    }

    /// The scene's name (its outputs go to runs/<name>/ by default).
    #[getter]
    fn name(&self) -> String {
        self.scene.name.clone()
    }

    /// The scene as TOML, defaults resolved.
    fn to_toml(&self) -> String {
        let mut scene = self.scene.clone();
        scene.resolve_defaults();
        scene.to_resolved_toml()
    }

    fn __repr__(&self) -> String {
        let species: Vec<String> = (self.scene.species.iter())
            .map(|s| format!("{} x {}", s.count, s.name))
            .collect();
        format!(
            "bnp.Scene({:?}: {}, {} mode, {})",
            self.scene.name,
            species.join(", "),
            format!("{:?}", self.scene.run.mode).to_lowercase(),
            if self.scene.vibration.is_some() {
                "vibrating"
            } else {
                "still"
            }
        )
    }
}

/// A scene being simulated, validated exactly as `bnp run` validates it.
#[pyclass(module = "bnp._bnp", name = "Simulation")]
struct PySimulation {
    /// None while a call steps it with the GIL released.
    sim: Mutex<Option<bnp::Simulation>>,
    /// The scene as it was given (its derived defaults not filled in).
    given: bnp::Scene,
}

fn busy() -> PyErr {
    BnpError::new_err(
        "the simulation is stepping in another thread (wait for that call to return), or a step \
         failed so badly it was lost (make a new one)",
    )
}

impl PySimulation {
    /// `f` of the simulation.
    fn read<R>(&self, f: impl FnOnce(&bnp::Simulation) -> R) -> PyResult<R> {
        let guard = self.sim.lock().map_err(|_| busy())?;
        guard.as_ref().map(f).ok_or_else(busy)
    }

    /// `f` of the simulation, to change it.
    fn write<R>(&self, f: impl FnOnce(&mut bnp::Simulation) -> R) -> PyResult<R> {
        let mut guard = self.sim.lock().map_err(|_| busy())?;
        guard.as_mut().map(f).ok_or_else(busy)
    }

    /// The simulation, taken out to step with the GIL released (put back with `put`).
    fn take(&self) -> PyResult<bnp::Simulation> {
        self.sim.lock().map_err(|_| busy())?.take().ok_or_else(busy)
    }

    fn put(&self, sim: bnp::Simulation) {
        *self
            .sim
            .lock()
            .expect("not poisoned: nothing panics holding it") = Some(sim);
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    fn new(scene: &PyScene) -> PyResult<PySimulation> {
        Ok(PySimulation {
            sim: Mutex::new(Some(bnp::Simulation::new(&scene.scene).map_err(error)?)),
            given: scene.scene.clone(),
        })
    }

    /// Advances `n` steps of dt with the GIL released (Ctrl-C stops between steps, the state
    /// then whole at the last step done); the last step records every contact.
    #[pyo3(signature = (n = 1))]
    fn step(&self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut left = n;
        while left > 0 {
            let chunk = left.min(STEPS_BETWEEN_SIGNAL_CHECKS);
            let mut sim = self.take()?;
            let (sim, result) = py.detach(move || {
                let result = sim.step(chunk);
                (sim, result)
            });
            self.put(sim);
            result.map_err(error)?;
            left -= chunk;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Wall seconds of `n` steps done in Rust in one call, the GIL released, with no check
    /// for Ctrl-C between them: the benchmark's reference for `step`.
    fn _time_steps_in_rust(&self, py: Python<'_>, n: u64) -> PyResult<f64> {
        let mut sim = self.take()?;
        let (sim, result) = py.detach(move || {
            let start = std::time::Instant::now();
            let result = sim.step(n).map(|_| start.elapsed().as_secs_f64());
            (sim, result)
        });
        self.put(sim);
        result.map_err(error)
    }

    /// Advances `cycles` vibration cycles or `duration` t0 (one of them), as `step`.
    #[pyo3(signature = (cycles = None, duration = None))]
    fn run(&self, py: Python<'_>, cycles: Option<f64>, duration: Option<f64>) -> PyResult<()> {
        let (vibrating, name, unit, dt) = self.read(|sim| {
            let scene = sim.scene();
            (
                scene.counts_cycles(),
                scene.name.clone(),
                scene.time_unit(),
                sim.dt(),
            )
        })?;
        let seconds = match (cycles, duration) {
            (Some(c), None) => {
                if !vibrating {
                    return Err(BnpError::new_err(format!(
                        "scene {name} has no [vibration], so it has no cycles; give duration= (t0)"
                    )));
                }
                c * unit
            }
            (None, Some(d)) => d,
            _ => return Err(BnpError::new_err("give cycles= or duration=, one of them")),
        };
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(BnpError::new_err(format!(
                "the run's length must be a finite number >= 0, got {seconds}"
            )));
        }
        let steps = (seconds / dt).round() as u64;
        self.step(py, steps)
    }

    /// Simulated time, t0.
    #[getter]
    fn t(&self) -> PyResult<f64> {
        self.read(|s| s.time())
    }

    /// Simulated time in vibration cycles (t0 for a still scene).
    #[getter]
    fn cycle(&self) -> PyResult<f64> {
        self.read(|s| s.cycle())
    }

    /// Steps taken.
    #[getter]
    fn steps(&self) -> PyResult<u64> {
        self.read(|s| s.steps())
    }

    /// Time step, t0.
    #[getter]
    fn dt(&self) -> PyResult<f64> {
        self.read(|s| s.dt())
    }

    /// Particle centres, d0: an (N, 3) copy.
    #[getter]
    fn positions(&self, py: Python<'_>) -> PyResult<Py<PyArray2<f64>>> {
        self.read(|s| vectors(py, s.positions()))?
    }

    /// Velocities, d0/t0: an (N, 3) copy.
    #[getter]
    fn velocities(&self, py: Python<'_>) -> PyResult<Py<PyArray2<f64>>> {
        self.read(|s| vectors(py, s.velocities()))?
    }

    /// Angular velocities, 1/t0: an (N, 3) copy.
    #[getter]
    fn spins(&self, py: Python<'_>) -> PyResult<Py<PyArray2<f64>>> {
        self.read(|s| vectors(py, s.spins()))?
    }

    /// Radii, d0.
    #[getter]
    fn radii(&self, py: Python<'_>) -> PyResult<Py<PyArray1<f64>>> {
        self.read(|s| PyArray1::from_slice(py, s.radii()).unbind())
    }

    /// Masses, m0.
    #[getter]
    fn masses(&self, py: Python<'_>) -> PyResult<Py<PyArray1<f64>>> {
        self.read(|s| PyArray1::from_slice(py, s.masses()).unbind())
    }

    /// Particle ids (the packing's).
    #[getter]
    fn ids(&self, py: Python<'_>) -> PyResult<Py<PyArray1<i64>>> {
        self.read(|s| PyArray1::from_slice(py, s.ids()).unbind())
    }

    /// Each particle's species name.
    #[getter]
    fn species(&self) -> PyResult<Vec<String>> {
        self.read(|s| s.species().into_iter().map(String::from).collect())
    }

    /// The scene the simulation was made of, as given: a copy to change and simulate anew
    /// (its derived defaults, such as kt and dt, follow what is set; `get` gives the values
    /// that run).
    #[getter]
    fn scene(&self) -> PyScene {
        PyScene {
            scene: self.given.clone(),
        }
    }

    /// The last step's contacts as numpy arrays: i, j (ids; the paper's wall -1, base -2, a
    /// boundary -(k + 1)), kind (names), overlap (d0), fn (signed, m0 g), ft (m0 g), and
    /// (N, 3) normal (j to i), point (d0) and force on i (m0 g).
    fn contacts(&self, py: Python<'_>) -> PyResult<Py<PyDict>> {
        self.read(|sim| contacts_dict(py, sim))?
    }

    /// The scene's rigid bodies (`[[body]]`), by name: each a dict of its series quantities
    /// (`x`, `y`, `z`, `vx`, ..., `qw`, ..., `wz`, `tilt`: d0, d0/t0, the body-to-lab
    /// quaternion, 1/t0, degrees) and its `force` and `torque` (numpy (3,), m0 g and m0 g d0)
    /// at the last step. Empty without bodies.
    #[getter]
    fn bodies(&self, py: Python<'_>) -> PyResult<Py<PyDict>> {
        self.read(|sim| {
            let dict = PyDict::new(py);
            if let Some(view) = sim.engine().bodies() {
                for k in 0..view.bodies.len() {
                    let body = PyDict::new(py);
                    let values = bnp::output::body_values(&view, k);
                    for (name, value) in bnp::output::BODY_QUANTITIES.iter().zip(values) {
                        body.set_item(*name, value)?;
                    }
                    body.set_item(
                        "force",
                        PyArray1::from_vec(py, view.force[k].to_array().to_vec()),
                    )?;
                    body.set_item(
                        "torque",
                        PyArray1::from_vec(py, view.torque[k].to_array().to_vec()),
                    )?;
                    dict.set_item(&view.bodies[k].name, body)?;
                }
            }
            Ok(dict.unbind())
        })?
    }

    fn __repr__(&self) -> PyResult<String> {
        self.read(|sim| {
            format!(
                "bnp.Simulation({:?}: {} particles, {} mode, t = {:.4} t0 (cycle {:.4}) after {} steps of {:.3e} t0)",
                sim.scene().name,
                sim.ids().len(),
                format!("{:?}", sim.scene().run.mode).to_lowercase(),
                sim.time(),
                sim.cycle(),
                sim.steps(),
                sim.dt()
            )
        })
    }

    /// The series.csv row of this state, as a dict (None for an empty cell).
    fn series_row(&self, py: Python<'_>) -> PyResult<Py<PyDict>> {
        let row = self.write(|s| s.series_row())?;
        let dict = PyDict::new(py);
        for (name, value) in row.names.iter().zip(&row.values) {
            dict.set_item(name, *value)?;
        }
        Ok(dict.unbind())
    }

    /// The force-network analysis of the last step's contacts: the keys of `bnp analyze --json`.
    fn analyze(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let analysis = self.read(|s| s.analyze())?;
        json_to_py(py, &serde_json::to_value(&analysis).map_err(error)?)
    }

    /// Places the particles at `positions` (N, 3; d0) with `velocities` (N, 3; d0/t0), in the
    /// order of `ids`, checked as a packing is; nothing changes on an error.
    fn set_state(
        &self,
        positions: PyReadonlyArray2<'_, f64>,
        velocities: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<()> {
        let (x, v) = (
            to_vectors(&positions, "positions")?,
            to_vectors(&velocities, "velocities")?,
        );
        self.write(|s| s.set_state(&x, &v))?.map_err(error)
    }
}

/// The contacts of the simulation's last step as a dict of numpy arrays.
fn contacts_dict(py: Python<'_>, sim: &bnp::Simulation) -> PyResult<Py<PyDict>> {
    let records = sim.contacts();
    let names = sim.scene().boundary_names();
    let dict = PyDict::new(py);
    let column =
        |f: fn(&bnp::ContactRecord) -> f64| -> Vec<f64> { records.iter().map(f).collect() };
    let ids = |f: fn(&bnp::ContactRecord) -> i64| -> Vec<i64> { records.iter().map(f).collect() };
    dict.set_item("i", PyArray1::from_vec(py, ids(|r| r.i)))?;
    dict.set_item("j", PyArray1::from_vec(py, ids(|r| r.j)))?;
    let kinds: Vec<&str> = records.iter().map(|r| r.kind.name(r.j, &names)).collect();
    dict.set_item("kind", kinds)?;
    dict.set_item("overlap", PyArray1::from_vec(py, column(|r| r.overlap)))?;
    dict.set_item("fn", PyArray1::from_vec(py, column(|r| r.normal_force)))?;
    dict.set_item("ft", PyArray1::from_vec(py, column(|r| r.tangential_force)))?;
    let of = |f: fn(&bnp::ContactRecord) -> bnp::Vector| -> Vec<bnp::Vector> {
        records.iter().map(f).collect()
    };
    dict.set_item("normal", vectors(py, &of(|r| r.normal))?)?;
    dict.set_item("point", vectors(py, &of(|r| r.point))?)?;
    dict.set_item("force", vectors(py, &of(|r| r.force))?)?;
    Ok(dict.unbind())
}

/// Progress of a run, shared with the Python thread that shows it.
#[derive(Default, Clone, Copy)]
struct Shared {
    steps: u64,
    total: u64,
    scene_time: f64,
}

struct ProgressShare(Arc<Mutex<Shared>>);

impl bnp::run::RunObserver for ProgressShare {
    fn warn(&mut self, message: &str) {
        eprintln!("{message}");
    }
    fn progress(&mut self, p: &bnp::run::Progress) {
        *self.0.lock().expect("progress lock") = Shared {
            steps: p.steps,
            total: p.total_steps,
            scene_time: p.scene_time,
        };
    }
    fn finish(&mut self, p: &bnp::run::Progress) {
        self.progress(p);
    }
}

/// Runs `work` on its own thread with the GIL released, calling `show(progress)` from this one
/// every tenth of a second; Ctrl-C sets the stop flag, waits for the work to end cleanly and
/// raises KeyboardInterrupt.
fn run_watched<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool, &mut ProgressShare) -> T + Send,
    show: &Bound<'_, PyAny>,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let shared = Arc::new(Mutex::new(Shared::default()));
    let mut observer = ProgressShare(shared.clone());
    let mut interrupted = None;
    let result = std::thread::scope(|scope| {
        let handle = scope.spawn(|| work(&stop, &mut observer));
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(100)));
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::Relaxed);
                interrupted.get_or_insert(e);
            }
            let s = *shared.lock().expect("progress lock");
            if !show.is_none() {
                if let Err(e) = show.call1((s.steps, s.total, s.scene_time)) {
                    stop.store(true, Ordering::Relaxed);
                    interrupted.get_or_insert(e);
                }
            }
        }
        py.detach(|| handle.join())
            .expect("the run thread does not panic")
    });
    match interrupted {
        Some(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => Err(e),
        Some(e) => Err(e),
        None => Ok(result),
    }
}

/// What `bnp run` writes (scene.toml, series.csv, snapshots, plots) into `out`; a resume
/// continues the run in `resume` from its checkpoint. `show(steps, total, time)` hears the
/// progress. Returns the run directory.
#[pyfunction]
#[pyo3(signature = (scene = None, out = None, cycles = None, duration = None, overwrite = false, resume = None, checkpoint_every = None, show = None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    scene: Option<&PyScene>,
    out: Option<PathBuf>,
    cycles: Option<f64>,
    duration: Option<f64>,
    overwrite: bool,
    resume: Option<PathBuf>,
    checkpoint_every: Option<f64>,
    show: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let mut option_keys = Vec::new();
    if let Some(every) = checkpoint_every {
        option_keys.push(format!("run.checkpoint_every={every:e}"));
    }
    if let Some(c) = cycles {
        option_keys.push(format!("run.cycles={c:e}"));
    }
    if let Some(d) = duration {
        option_keys.push(format!("run.duration={d:e}"));
    }
    let (loaded, options) = match (&resume, scene) {
        (Some(dir), _) => bnp::run::RunRequest {
            resume: Some(dir.clone()),
            option_keys,
            cycles_given: cycles.is_some(),
            duration_given: duration.is_some(),
            ..Default::default()
        }
        .resolve()
        .map_err(error)?,
        (None, Some(scene)) => {
            let mut scene = scene.scene.clone();
            for key in &option_keys {
                let (k, v) = key.split_once('=').expect("written with =");
                scene.set(k, v).map_err(error)?;
            }
            let vibrating = scene.counts_cycles();
            if cycles.is_some() && !vibrating || duration.is_some() && vibrating {
                return Err(BnpError::new_err(format!(
                    "scene {} {}: give {}",
                    scene.name,
                    if vibrating {
                        "vibrates, so its length is in cycles"
                    } else {
                        "has no [vibration], so its length is a duration (t0)"
                    },
                    if vibrating { "cycles=" } else { "duration=" }
                )));
            }
            let dir = scene.dir.clone();
            let loaded = bnp::scene::prepare_scene(scene, dir).map_err(error)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&loaded.scene.name));
            let options = bnp::run::RunOptions {
                out,
                overwrite,
                resume: false,
            };
            (loaded, options)
        }
        (None, None) => {
            return Err(BnpError::new_err(
                "give a scene, or resume= a run directory",
            ))
        }
    };
    let none = py.None().into_bound(py);
    let show = show.unwrap_or(none);
    let summary = run_watched(
        py,
        |stop, observer| bnp::run::run_scene(&loaded, &options, stop, observer),
        &show,
    )?
    .map_err(error)?;
    let dir = bnp::output::RunDirectory::open(&summary.out);
    bnp::post::plot::plot_run_directory(&dir, &dir.plots_dir(), None).map_err(error)?;
    Ok(summary.out.display().to_string())
}

/// Every case of a sweep file as a run directory in `out` (default sweeps/<name>/), `jobs` at
/// once; finished cases are skipped and stopped ones resumed. Returns the report as a dict.
#[pyfunction]
#[pyo3(signature = (file, out = None, jobs = 0, show = None))]
fn sweep(
    py: Python<'_>,
    file: PathBuf,
    out: Option<PathBuf>,
    jobs: usize,
    show: Option<Bound<'_, PyAny>>,
) -> PyResult<Py<PyDict>> {
    /// The sweep's share done, as thousandths of the whole, for the progress callback.
    struct Share(Arc<Mutex<Shared>>);
    impl bnp::sweep::SweepObserver for Share {
        fn progress(&self, p: &bnp::sweep::SweepProgress) {
            *self.0.lock().expect("progress lock") = Shared {
                steps: (1000.0 * p.work_done).round() as u64,
                total: 1000,
                scene_time: p.finished as f64,
            };
        }
        fn case_ended(&self, _: &bnp::sweep::Case, _: &bnp::sweep::CaseStatus, _: bool) {}
    }
    let plan = bnp::sweep::Sweep::read(&file, false).map_err(error)?;
    let out = out.unwrap_or_else(|| PathBuf::from("sweeps").join(&plan.name));
    let options = bnp::sweep::SweepOptions::new(out.clone(), jobs);
    let show = show.unwrap_or(py.None().into_bound(py));
    let report = run_watched(
        py,
        |stop, observer| bnp::sweep::run_sweep(&plan, &options, stop, &Share(observer.0.clone())),
        &show,
    )?
    .map_err(error)?;
    let dict = PyDict::new(py);
    dict.set_item("out", out.display().to_string())?;
    dict.set_item("finished", report.finished)?;
    dict.set_item("skipped", report.skipped)?;
    dict.set_item("failed", report.failed)?;
    dict.set_item("stopped", report.stopped)?;
    dict.set_item("wall_seconds", report.wall_seconds)?;
    Ok(dict.unbind())
}

/// The metrics of the run in `dir` (`bnp metrics --json`).
#[pyfunction]
#[pyo3(signature = (dir, fraction = 0.8))]
fn metrics(py: Python<'_>, dir: PathBuf, fraction: f64) -> PyResult<Py<PyAny>> {
    let run = bnp::output::RunDirectory::open(&dir);
    let m = bnp::post::metrics::metrics_of_run(&run, fraction).map_err(error)?;
    json_to_py(py, &serde_json::to_value(&m).map_err(error)?)
}

/// `bnp analyze --json` of a bnp snapshot (its two files, or either one), a LAMMPS dump pair,
/// or a run directory's stream frame nearest `at`.
#[pyfunction]
#[pyo3(signature = (files, format = None, at = None, lammps_columns = None, step = None, passes = 5, elongation = 1.2))]
#[allow(clippy::too_many_arguments)]
fn analyze(
    py: Python<'_>,
    files: Vec<PathBuf>,
    format: Option<&str>,
    at: Option<f64>,
    lammps_columns: Option<String>,
    step: Option<i64>,
    passes: usize,
    elongation: f64,
) -> PyResult<Py<PyAny>> {
    use bnp::analysis::read::Format;
    check_passes(passes, elongation)?;
    let format = match format {
        None => None,
        Some("bnp") => Some(Format::Bnp),
        Some("lammps") => Some(Format::Lammps),
        Some(other) => {
            return Err(BnpError::new_err(format!(
                "format {other:?}: give \"bnp\" or \"lammps\" (or None to detect it)"
            )))
        }
    };
    let options = bnp::post::analyze::AnalyzeOptions {
        format,
        at,
        lammps_columns: lammps_columns
            .unwrap_or_else(|| bnp::analysis::read::DEFAULT_LAMMPS_COLUMNS.to_string()),
        step,
        passes,
        elongation,
        pdf_bin: 0.1,
        correlation_bin: 0.1,
        correlation_range: 6.0,
    };
    let state = py
        .detach(|| bnp::post::analyze::analyze_state(&files, &options))
        .map_err(error)?;
    json_to_py(
        py,
        &bnp::post::analyze::analysis_json(&state, &files, &options),
    )
}

/// The analysis of a state given as arrays (a user's own DEM output): particle `ids`, `radii`
/// and (N, 3) `positions`; contacts as the ids `i`, `j`, normal forces `fn` and (M, 3) contact
/// `points`. Contacts with fn <= 0 are left out, as the readers do.
#[pyfunction]
#[pyo3(signature = (ids, radii, positions, i, j, fn_, points, passes = 5, elongation = 1.2))]
#[allow(clippy::too_many_arguments)]
fn analyze_arrays(
    py: Python<'_>,
    ids: PyReadonlyArray1<'_, i64>,
    radii: PyReadonlyArray1<'_, f64>,
    positions: PyReadonlyArray2<'_, f64>,
    i: PyReadonlyArray1<'_, i64>,
    j: PyReadonlyArray1<'_, i64>,
    fn_: PyReadonlyArray1<'_, f64>,
    points: PyReadonlyArray2<'_, f64>,
    passes: usize,
    elongation: f64,
) -> PyResult<Py<PyAny>> {
    check_passes(passes, elongation)?;
    let (ids, radii) = (ids.as_array(), radii.as_array());
    let x = to_vectors(&positions, "positions")?;
    let p = to_vectors(&points, "points")?;
    let (i, j, f) = (i.as_array(), j.as_array(), fn_.as_array());
    if radii.len() != ids.len() || x.len() != ids.len() {
        return Err(BnpError::new_err(format!(
            "ids, radii and positions must have one row per particle: {}, {}, {}",
            ids.len(),
            radii.len(),
            x.len()
        )));
    }
    if j.len() != i.len() || f.len() != i.len() || p.len() != i.len() {
        return Err(BnpError::new_err(format!(
            "i, j, fn and points must have one row per contact: {}, {}, {}, {}",
            i.len(),
            j.len(),
            f.len(),
            p.len()
        )));
    }
    let index: std::collections::HashMap<i64, usize> =
        ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    let find = |id: i64, k: usize, side: &str| {
        index.get(&id).copied().ok_or_else(|| {
            BnpError::new_err(format!(
                "contact {k}: {side} = {id} is not among the particle ids"
            ))
        })
    };
    let mut contacts = Vec::new();
    for k in 0..i.len() {
        if f[k] > 0.0 {
            contacts.push(bnp::analysis::Contact {
                i: find(i[k], k, "i")?,
                j: find(j[k], k, "j")?,
                normal_force: f[k],
                point: p[k].to_array(),
            });
        }
    }
    let snapshot = bnp::analysis::Snapshot {
        particles: (0..ids.len())
            .map(|k| bnp::analysis::Particle {
                id: ids[k],
                radius: radii[k],
                position: x[k].to_array(),
            })
            .collect(),
        contacts,
        ..Default::default()
    };
    let params = bnp::analysis::report::AnalysisParams {
        passes,
        elongation,
        ..Default::default()
    };
    let analysis = py.detach(|| bnp::analysis::report::analyze(&snapshot, &params));
    json_to_py(py, &serde_json::to_value(&analysis).map_err(error)?)
}

/// The checks `bnp analyze` makes of `--passes` and `--elongation`.
fn check_passes(passes: usize, elongation: f64) -> PyResult<()> {
    if passes == 0 {
        return Err(BnpError::new_err(
            "passes must be at least 1 (Table II has 5)",
        ));
    }
    if !(elongation > 1.0 && elongation.is_finite()) {
        return Err(BnpError::new_err(format!(
            "elongation must be a number above 1 (the paper's is 1.2), got {elongation}"
        )));
    }
    Ok(())
}

/// Frame `frame` (-1: the last) of the run in `dir` as PNG bytes (the run needs
/// run.frames_every); `view` is "side", "cutaway" or "top".
#[pyfunction]
#[pyo3(signature = (dir, frame = -1, view = "side", width = 800, height = 600, chains = false))]
fn render_png(
    dir: PathBuf,
    frame: i64,
    view: &str,
    width: u32,
    height: u32,
    chains: bool,
) -> PyResult<Vec<u8>> {
    use bnp::view::render::{Projection, RenderOptions};
    let projection = match view {
        "side" => Projection::Side,
        "cutaway" => Projection::Cutaway,
        "top" => Projection::Top,
        other => {
            return Err(BnpError::new_err(format!(
                "view {other:?}: give \"side\", \"cutaway\" or \"top\""
            )))
        }
    };
    if !(64..=8192).contains(&width) || !(64..=8192).contains(&height) {
        return Err(BnpError::new_err(format!(
            "size {width}x{height}: give a width and a height of 64 to 8192 pixels"
        )));
    }
    let options = RenderOptions {
        every: 1,
        projection,
        size: (width, height),
        chains,
        gif: false,
    };
    bnp::view::render::render_png(&dir, frame, &options).map_err(error)
}

#[pymodule]
fn _bnp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScene>()?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(metrics, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(analyze_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(render_png, m)?)?;
    m.add("BnpError", m.py().get_type::<BnpError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
