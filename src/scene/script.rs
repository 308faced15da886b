//! A scene as a script holds it (design §14): loaded from a file or TOML text, read and changed
//! by the key paths of `--set` and sweeps (`contact.mu`, `species.large.diameter`,
//! `boundary.ramp.mu`), with the errors `--set` gives.

use super::{apply_overrides, read_scene, Scene, SceneError};
use std::path::Path;

impl Scene {
    /// Reads a scene file (its packing and meshes relative to it). Validation waits for the
    /// [`crate::run::Simulation`] built from it, which checks it exactly as `bnp run` does.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        read_scene(path.as_ref(), &[])
    }

    /// A scene from TOML text; relative paths are read from the working directory.
    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        Scene::from_toml_str(text, Path::new("<scene text>"))
    }

    /// Sets the key at `path` to `value`, written as on the command line (`"0.3"`, `"[1, 2]"`,
    /// `"hertz"`): the same key paths, parsing and errors as `--set path=value`. Range checks
    /// wait for [`Scene::check`] or the simulation, as they wait for the load after `--set`.
    /// The drive is its amplitude or its Gamma: setting one of `vibration.amplitude` and
    /// `vibration.gamma` replaces the other.
    pub fn set(&mut self, path: &str, value: &str) -> Result<(), SceneError> {
        let assignment = format!("{path}={value}");
        let override_error = |message: String| SceneError::Override {
            assignment: assignment.clone(),
            message,
        };
        let mut table = toml::Table::try_from(&*self).map_err(|e| override_error(e.to_string()))?;
        let other = match path {
            "vibration.amplitude" => Some("gamma"),
            "vibration.gamma" => Some("amplitude"),
            _ => None,
        };
        if let Some(vibration) = other.and_then(|_| table.get_mut("vibration")) {
            if let Some(v) = vibration.as_table_mut() {
                v.remove(other.expect("matched above"));
            }
        }
        apply_overrides(&mut table, std::slice::from_ref(&assignment))?;
        let edited: Scene = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| override_error(e.to_string().trim_end().to_string()))?;
        // A mesh file set here is relative to the scene's directory, as in the file.
        let dir = std::mem::take(&mut self.dir);
        *self = edited.with_files_from(&dir.join("scene.toml"));
        Ok(())
    }

    /// The value at `path` as the scene would run it (derived defaults such as `run.dt` and
    /// `contact.kt` filled in), e.g. `run.dt`, `species.large.diameter`.
    pub fn get(&self, path: &str) -> Result<toml::Value, SceneError> {
        let mut resolved = self.clone();
        resolved.resolve_defaults();
        if path == "vibration.gamma" {
            // Resolving states the drive by its amplitude; its Gamma follows from it.
            if let Some(v) = &resolved.vibration {
                return Ok(toml::Value::Float(v.gamma_of(resolved.gravity.g)));
            }
        }
        let table = toml::Table::try_from(&resolved).map_err(|e| SceneError::Invalid {
            key: path.into(),
            message: e.to_string(),
        })?;
        let missing = |walked: &str| {
            SceneError::Invalid {
            key: path.into(),
            message: format!("the scene has no `{walked}`; key paths are those of --set (e.g. contact.mu, species.large.diameter)"),
        }
        };
        let keys: Vec<&str> = path.split('.').collect();
        let mut current = toml::Value::Table(table);
        let mut k = 0;
        while k < keys.len() {
            let walked = keys[..=k].join(".");
            current = match current {
                toml::Value::Table(mut t) => t.remove(keys[k]).ok_or_else(|| missing(&walked))?,
                toml::Value::Array(items) => {
                    let named = items.into_iter().find(|item| {
                        item.get("name").and_then(toml::Value::as_str) == Some(keys[k])
                    });
                    named.ok_or_else(|| missing(&walked))?
                }
                _ => return Err(missing(&walked)),
            };
            k += 1;
        }
        Ok(current)
    }

    /// Checks the scene as a run does before it starts (every range, the time step, the
    /// drive, the in-run analysis), without its packing.
    pub fn check(&self) -> Result<(), SceneError> {
        self.clone().checked().map(|_| ())
    }
}
