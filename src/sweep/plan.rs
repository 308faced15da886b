//! A sweep file (design §12): a scene plus a `[sweep]` table whose keys are scene key paths
//! with lists of values, combined as a product (default) or zipped, times the seeds. Reading
//! one checks every case's scene before anything runs, so a wrong key path or value is found
//! at once, named.

use super::SweepError;
use crate::scene::{set_key_path, Scene};
use std::path::{Path, PathBuf};

/// The copy of the sweep file a sweep keeps in its directory (collect reads the cases from it).
pub const SWEEP_COPY: &str = "sweep.toml";

/// More cases than this need `--yes` (a typo in a list can make a sweep of years).
pub const MAX_CASES_WITHOUT_YES: usize = 10_000;

/// Keys of `[sweep]` that are not scene key paths.
const RESERVED: [&str; 5] = ["mode", "seeds", "packing_per_seed", "prepare", "base_dir"];

/// One case: the swept keys' values (in [`Sweep::keys`] order) and a seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Position in the sweep, from 0 (`--case K`, SLURM's task id).
    pub index: usize,
    /// Its directory's name: the index, the values, the seed.
    pub name: String,
    /// The swept keys' values.
    pub values: Vec<toml::Value>,
    /// `run.seed`.
    pub seed: u64,
    /// The packing of this seed (`packing_per_seed`), relative to the sweep file.
    pub packing: Option<PathBuf>,
}

/// A sweep read from its file, every case checked.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file.
    pub path: PathBuf,
    /// The scene's name: the default output is `sweeps/<name>/`.
    pub name: String,
    /// The scene without `[sweep]`.
    base: toml::Table,
    /// The swept key paths, in alphabetical order (the product's order: the last varies
    /// fastest, the seed faster still).
    pub keys: Vec<String>,
    /// Every case, in order.
    pub cases: Vec<Case>,
    /// Whether each case prepares its own packing (`prepare = true`).
    pub prepare: bool,
    /// What the file asks for that would surprise (said before the sweep runs).
    pub warnings: Vec<String>,
    /// Where the file's relative paths start: its own directory, or `sweep.base_dir` (which
    /// the copy a sweep keeps in its output directory records).
    base_dir: PathBuf,
}

/// Refuses a top-level `[sweep]` key that is a misspelt key of `[sweep]` itself (`mdoe`,
/// `seed`), which would otherwise be read as a scene key path and refused as one, with a
/// message that does not say what was meant.
fn check_sweep_key_spelling(sweep: &toml::Table) -> Result<(), String> {
    for (key, value) in sweep {
        if RESERVED.contains(&key.as_str()) || key.contains('.') || value.is_table() {
            continue;
        }
        let Some(meant) = RESERVED
            .iter()
            .find(|r| strsim::damerau_levenshtein(key, r) <= 2)
        else {
            continue;
        };
        let seeds = if *meant == "seeds" {
            " (the values of run.seed, each run for every combination: seeds = [1, 2, 3]; or sweep the key itself as \"run.seed\" = [1, 2, 3])"
        } else {
            ""
        };
        return Err(format!(
            "sweep key `{key}` is neither a key of [sweep] nor a scene key path: did you mean `{meant}`?{seeds}"
        ));
    }
    Ok(())
}

/// The list values of `table` as (key path, values), nested tables flattened into key paths.
fn swept_keys(
    table: &toml::Table,
    prefix: &str,
    out: &mut Vec<(String, Vec<toml::Value>)>,
) -> Result<(), String> {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        if prefix.is_empty() && RESERVED.contains(&key.as_str()) {
            continue;
        }
        match value {
            toml::Value::Array(values) if values.is_empty() => {
                return Err(format!(
                    "sweep key `{path}` has an empty list: give at least one value"
                ))
            }
            toml::Value::Array(values) => out.push((path, values.clone())),
            toml::Value::Table(inner) => swept_keys(inner, &path, out)?,
            other => {
                return Err(format!(
                    "sweep key `{path}` = {other}: expected a list of values, e.g. [{other}]"
                ))
            }
        }
    }
    Ok(())
}

/// Each key's name in case names: its last part (`gamma`), or its whole path when another
/// swept key ends the same way (`contact.mu`, `wall.mu`).
fn short_names(keys: &[String]) -> Vec<String> {
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    keys.iter()
        .map(|k| {
            let clash = keys.iter().filter(|other| last(other) == last(k)).count() > 1;
            if clash {
                k.clone()
            } else {
                last(k)
            }
        })
        .collect()
}

/// A case's value of the key called `short` as directory-name text: letters, digits and
/// `.-=` only.
fn name_part(short: &str, value: &toml::Value) -> String {
    let text = match value {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    format!("{short}={text}")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect()
}

impl Sweep {
    /// Reads and checks the sweep file at `path`; more than [`MAX_CASES_WITHOUT_YES`] cases
    /// need `many_cases_ok`.
    pub fn read(path: &Path, many_cases_ok: bool) -> Result<Sweep, SweepError> {
        let invalid = |message: String| SweepError::Invalid {
            path: path.to_owned(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut base: toml::Table = toml::from_str(&text).map_err(|e| invalid(e.to_string()))?;
        let sweep = match base.remove("sweep") {
            Some(toml::Value::Table(t)) => t,
            Some(_) => return Err(invalid("`sweep` must be a table: [sweep]".into())),
            None => {
                return Err(invalid(
                    "no [sweep] table: a sweep file is a scene plus [sweep] with key paths and lists of values (docs/sweeps.md)".into(),
                ))
            }
        };
        check_sweep_key_spelling(&sweep).map_err(invalid)?;
        let mut swept = Vec::new();
        swept_keys(&sweep, "", &mut swept).map_err(invalid)?;
        let zip = match sweep.get("mode").map(|m| m.as_str()) {
            None | Some(Some("product")) => false,
            Some(Some("zip")) => true,
            Some(_) => return Err(invalid("sweep.mode must be \"product\" or \"zip\"".into())),
        };
        let base_scene: Scene = toml::Value::Table(base.clone())
            .try_into()
            .map_err(|e: toml::de::Error| invalid(e.to_string()))?;
        let seeds: Vec<u64> = match sweep.get("seeds") {
            None => vec![base_scene.run.seed],
            Some(toml::Value::Array(list)) if !list.is_empty() => list
                .iter()
                .map(|s| s.as_integer().and_then(|s| u64::try_from(s).ok()))
                .collect::<Option<_>>()
                .ok_or_else(|| invalid("sweep.seeds must be non-negative integers".into()))?,
            Some(_) => {
                return Err(invalid(
                    "sweep.seeds must be a non-empty list of integers, e.g. [1, 2, 3]".into(),
                ))
            }
        };
        let packings: Option<Vec<PathBuf>> = match sweep.get("packing_per_seed") {
            None => None,
            Some(toml::Value::Array(list)) => Some(
                list.iter()
                    .map(|p| p.as_str().map(PathBuf::from))
                    .collect::<Option<_>>()
                    .ok_or_else(|| invalid("sweep.packing_per_seed must be file names".into()))?,
            ),
            Some(_) => return Err(invalid("sweep.packing_per_seed must be a list".into())),
        };
        if let Some(p) = &packings {
            if p.len() != seeds.len() {
                return Err(invalid(format!(
                    "sweep.packing_per_seed has {} files for {} seeds: give one per seed",
                    p.len(),
                    seeds.len()
                )));
            }
        }
        let prepare = match sweep.get("prepare") {
            None => false,
            Some(toml::Value::Boolean(b)) => *b,
            Some(_) => return Err(invalid("sweep.prepare must be true or false".into())),
        };
        let base_dir = match sweep.get("base_dir") {
            None => path.parent().map(Path::to_path_buf).unwrap_or_default(),
            Some(toml::Value::String(dir)) => PathBuf::from(dir),
            Some(_) => {
                return Err(invalid(
                    "sweep.base_dir must be a string: the directory the file's relative paths start from".into(),
                ))
            }
        };
        if prepare && packings.is_some() {
            return Err(invalid(
                "sweep.prepare = true and sweep.packing_per_seed both given: each case either prepares its packing or takes its seed's".into(),
            ));
        }
        // Counted before the cases are built: a mistaken sweep could not be held in memory.
        let combinations_count = if zip {
            swept.first().map_or(1, |(_, v)| v.len())
        } else {
            swept
                .iter()
                .fold(1usize, |n, (_, v)| n.saturating_mul(v.len()))
        };
        let count = combinations_count.saturating_mul(seeds.len());
        if count > MAX_CASES_WITHOUT_YES && !many_cases_ok {
            return Err(invalid(format!(
                "{count} cases (more than {MAX_CASES_WITHOUT_YES}): check the lists, or pass --yes to run them all"
            )));
        }
        let combinations = combine(&swept, zip).map_err(invalid)?;
        let mut warnings = Vec::new();
        if seeds.len() > 1 && packings.is_none() && !prepare {
            warnings.push(
                "warning: sweep.seeds with one packing for every seed: run.seed only seeds a bed's preparation, so the seeds of one combination are the same run; give sweep.packing_per_seed or sweep.prepare = true".to_string(),
            );
        }
        let keys: Vec<String> = swept.iter().map(|(k, _)| k.clone()).collect();
        let mut cases = Vec::with_capacity(count);
        for values in combinations {
            for (s, &seed) in seeds.iter().enumerate() {
                let index = cases.len();
                let mut name = format!("{index:04}");
                for (short, value) in short_names(&keys).iter().zip(&values) {
                    name.push('_');
                    name.push_str(&name_part(short, value));
                }
                name.push_str(&format!("_seed{seed}"));
                cases.push(Case {
                    index,
                    name: bounded(name),
                    values: values.clone(),
                    seed,
                    packing: packings.as_ref().map(|p| p[s].clone()),
                });
            }
        }
        let sweep = Sweep {
            path: path.to_owned(),
            name: base_scene.name.clone(),
            base,
            keys,
            cases,
            prepare,
            warnings,
            base_dir,
        };
        sweep.check_cases()?;
        Ok(sweep)
    }

    /// The directory the sweep file's relative paths (packings, meshes) start from.
    pub fn base_dir(&self) -> PathBuf {
        self.base_dir.clone()
    }

    /// Checks every case's scene: each key on its own first (so an error names the key),
    /// then every combination.
    fn check_cases(&self) -> Result<(), SweepError> {
        for (k, key) in self.keys.iter().enumerate() {
            let Some(case) = self.cases.first() else {
                break;
            };
            let mut table = self.base.clone();
            set_key_path(&mut table, key, case.values[k].clone()).map_err(|message| {
                SweepError::Invalid {
                    path: self.path.clone(),
                    message: format!("sweep key `{key}`: {message}"),
                }
            })?;
            toml::Value::Table(table)
                .try_into::<Scene>()
                .map_err(|e| SweepError::Invalid {
                    path: self.path.clone(),
                    message: format!("sweep key `{key}`: {e}"),
                })?;
        }
        for case in &self.cases {
            self.scene_of(case, None)?
                .checked()
                .map_err(|source| SweepError::Case {
                    case: case.name.clone(),
                    source,
                })?;
        }
        Ok(())
    }

    /// The scene of `case`: the base with the case's values and seed, and its packing
    /// (`prepared`, or its seed's, as an absolute path so the run directory finds it).
    pub fn scene_of(&self, case: &Case, prepared: Option<&Path>) -> Result<Scene, SweepError> {
        let mut table = self.base.clone();
        let case_err = |message: String| SweepError::Invalid {
            path: self.path.clone(),
            message: format!("case {}: {message}", case.name),
        };
        for (key, value) in self.keys.iter().zip(&case.values) {
            set_key_path(&mut table, key, value.clone()).map_err(case_err)?;
        }
        set_key_path(
            &mut table,
            "run.seed",
            toml::Value::Integer(case.seed as i64),
        )
        .map_err(case_err)?;
        let packing = prepared
            .map(Path::to_path_buf)
            .or_else(|| case.packing.as_ref().map(|p| self.base_dir().join(p)));
        let mut scene: Scene = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| case_err(e.to_string()))?;
        if let Some(file) = packing {
            scene.packing.file = Some(std::path::absolute(&file).unwrap_or(file));
        } else if let Some(file) = scene.packing.file.take() {
            let file = self.base_dir().join(file);
            scene.packing.file = Some(std::path::absolute(&file).unwrap_or(file));
        }
        Ok(scene)
    }

    /// The name of the packing `case` prepares: its seed and the values of the keys that shape
    /// the bed (all but `vibration.*` and the `run.*` keys other than dt and mode), so cases
    /// that differ only in the drive share it.
    pub fn packing_name(&self, case: &Case) -> String {
        let mut name = format!("seed{}", case.seed);
        let shorts = short_names(&self.keys);
        for ((key, short), value) in self.keys.iter().zip(&shorts).zip(&case.values) {
            let drive_only = key.starts_with("vibration.")
                || (key.starts_with("run.") && key != "run.dt" && key != "run.mode");
            if !drive_only {
                name.push('_');
                name.push_str(&name_part(short, value));
            }
        }
        bounded(name)
    }
}

/// Longest case or packing name kept whole: the name is a directory and a file name (with
/// `.toml` or `.csv` after it) of at most 255 bytes.
const NAME_LIMIT: usize = 200;

/// `name`, or past [`NAME_LIMIT`] (a sweep over a list of points) its first 180 characters
/// and a hash of the whole (FNV-1a), so it stays one per case and fits a file name.
fn bounded(name: String) -> String {
    if name.len() <= NAME_LIMIT {
        return name;
    }
    let hash = crate::output::checkpoint::fnv1a(name.as_bytes());
    format!("{}~{hash:016x}", &name[..180])
}

/// The combinations of the swept values: every one with every other (`zip` false), or the
/// k-th of each list together (all lists of one length).
fn combine(
    swept: &[(String, Vec<toml::Value>)],
    zip: bool,
) -> Result<Vec<Vec<toml::Value>>, String> {
    if zip {
        let lengths: Vec<usize> = swept.iter().map(|(_, v)| v.len()).collect();
        if lengths.windows(2).any(|w| w[0] != w[1]) {
            let listed: Vec<String> = swept
                .iter()
                .map(|(k, v)| format!("`{k}` {}", v.len()))
                .collect();
            return Err(format!(
                "sweep.mode = \"zip\" needs lists of one length; they have {}",
                listed.join(", ")
            ));
        }
        let n = lengths.first().copied().unwrap_or(1);
        return Ok((0..n)
            .map(|k| swept.iter().map(|(_, v)| v[k].clone()).collect())
            .collect());
    }
    let mut combinations: Vec<Vec<toml::Value>> = vec![Vec::new()];
    for (_, values) in swept {
        combinations = combinations
            .into_iter()
            .flat_map(|prefix| {
                values.iter().map(move |v| {
                    let mut c = prefix.clone();
                    c.push(v.clone());
                    c
                })
            })
            .collect();
    }
    Ok(combinations)
}

#[cfg(test)]
mod name_tests {
    use super::bounded;

    /// A case named by a list of points would pass the 255 bytes of a file name: it is cut
    /// with a hash of the whole, one per case; a short name is kept as it is.
    #[test]
    fn a_long_case_name_is_cut_with_its_hash_and_a_short_one_kept() {
        let short = "0004_shape=cuboid_seed2".to_string();
        assert_eq!(bounded(short.clone()), short);
        let long = |k: usize| format!("0012_points={}_seed{k}", "-0.5774".repeat(60));
        let (a, b) = (bounded(long(1)), bounded(long(2)));
        assert!(a.len() <= 200 && b.len() <= 200 && a != b, "{a}\n{b}");
        assert_eq!(a, bounded(long(1)), "the same case, the same name");
        assert!(a.starts_with("0012_points="));
    }
}
