//! `bnp sweep collect DIR`: one row per case (its swept values, seed, the metrics of
//! [`crate::post::metrics`] for a finished case, wall time, status, error) into `DIR/summary.csv`,
//! and a metric against a swept key with the seeds pooled (mean, and their standard deviation
//! as error bars).

use super::plan::{Sweep, SWEEP_COPY};
use super::runner::{read_status, CaseState};
use super::SweepError;
use crate::output::RunDirectory;
use crate::post::metrics::{metrics_of_run, DEFAULT_RISE_FRACTION};
use std::path::Path;

/// `summary.csv` as text cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The swept key paths (their columns follow `case`).
    pub keys: Vec<String>,
    /// The column names.
    pub header: Vec<String>,
    /// One row per case, in order.
    pub rows: Vec<Vec<String>>,
}

impl Summary {
    fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// The summary of the sweep in `dir` (written as `dir/summary.csv`).
pub fn collect_sweep(dir: &Path) -> Result<Summary, SweepError> {
    let copy = dir.join(SWEEP_COPY);
    if !copy.exists() {
        return Err(SweepError::Invalid {
            path: copy,
            message: format!(
                "{} is not a sweep's output directory: `bnp sweep FILE --out DIR` keeps the sweep file there as {SWEEP_COPY}; give that DIR",
                dir.display()
            ),
        });
    }
    let sweep = Sweep::read(&copy, true)?;
    let metric_names: Vec<String> = crate::post::metrics::RunMetrics::names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut header = vec!["case".to_string()];
    header.extend(sweep.keys.iter().cloned());
    header.push("seed".into());
    header.extend(metric_names.iter().cloned());
    header.extend(["wall_s", "status", "error"].map(String::from));
    let mut rows = Vec::with_capacity(sweep.cases.len());
    for case in &sweep.cases {
        let mut row = vec![case.name.clone()];
        row.extend(case.values.iter().map(|v| match v {
            toml::Value::String(s) => s.clone(),
            other => other.to_string(),
        }));
        row.push(case.seed.to_string());
        let status = read_status(dir, case);
        let finished = status
            .as_ref()
            .is_some_and(|s| s.state == CaseState::Finished);
        match finished {
            true => {
                let run = RunDirectory::open(&dir.join(&case.name));
                let metrics = metrics_of_run(&run, DEFAULT_RISE_FRACTION)?;
                row.extend(metrics.cells().into_iter().map(|(_, v)| v));
            }
            false => row.extend(metric_names.iter().map(|_| String::new())),
        }
        match &status {
            Some(s) => row.extend([
                format!("{:.1}", s.wall_seconds),
                format!("{:?}", s.state).to_lowercase(),
                s.error.clone().unwrap_or_default(),
            ]),
            None => row.extend([String::new(), "not started".into(), String::new()]),
        }
        rows.push(row);
    }
    let summary = Summary {
        keys: sweep.keys.clone(),
        header,
        rows,
    };
    let path = dir.join("summary.csv");
    let mut writer = csv::Writer::from_path(&path).map_err(|e| SweepError::Io {
        path: path.clone(),
        source: e.into(),
    })?;
    for cells in std::iter::once(&summary.header).chain(&summary.rows) {
        writer.write_record(cells).map_err(|e| SweepError::Io {
            path: path.clone(),
            source: e.into(),
        })?;
    }
    writer.flush().map_err(|source| SweepError::Io {
        path: path.clone(),
        source,
    })?;
    Ok(summary)
}

/// Mean and sample standard deviation (0 for one value).
fn mean_and_spread(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = if values.len() > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// One point of a pooled metric: x, the mean over the cases there, their standard deviation,
/// and how many cases had a value.
pub type PooledPoint = (f64, f64, f64, usize);

/// The metric `y` against the swept key `x`, seeds pooled: one group (label, points) per
/// combination of the other swept keys, each point over its cases with a value.
pub fn pooled(
    summary: &Summary,
    x: &str,
    y: &str,
) -> Result<Vec<(String, Vec<PooledPoint>)>, String> {
    let keys = &summary.keys;
    let xc = summary
        .column(x)
        .filter(|_| keys.iter().any(|k| k == x))
        .ok_or_else(|| {
            format!(
                "--x {x} is not a swept key; the swept keys are {}",
                keys.join(", ")
            )
        })?;
    let yc = summary
        .column(y)
        .filter(|&c| c > keys.len() + 1)
        .ok_or_else(|| {
            format!(
                "--y {y} is not a metric; the metrics are {}",
                crate::post::metrics::RunMetrics::names().join(", ")
            )
        })?;
    let others: Vec<usize> = keys
        .iter()
        .filter(|k| *k != x)
        .filter_map(|k| summary.column(k))
        .collect();
    // (label, (x, the values there)).
    type Gathered = (String, Vec<(f64, Vec<f64>)>);
    let mut groups: Vec<Gathered> = Vec::new();
    for row in &summary.rows {
        let (Ok(xv), Ok(yv)) = (row[xc].parse::<f64>(), row[yc].parse::<f64>()) else {
            continue;
        };
        let label = others
            .iter()
            .map(|&c| format!("{}={}", summary.header[c], row[c]))
            .collect::<Vec<_>>()
            .join(", ");
        let g = match groups.iter().position(|(l, _)| *l == label) {
            Some(g) => g,
            None => {
                groups.push((label, Vec::new()));
                groups.len() - 1
            }
        };
        match groups[g].1.iter().position(|(v, _)| *v == xv) {
            Some(p) => groups[g].1[p].1.push(yv),
            None => groups[g].1.push((xv, vec![yv])),
        }
    }
    Ok(groups
        .into_iter()
        .map(|(label, points)| {
            let points = points
                .into_iter()
                .map(|(xv, ys)| {
                    let (m, s) = mean_and_spread(&ys);
                    (xv, m, s, ys.len())
                })
                .collect();
            (
                if label.is_empty() {
                    y.to_string()
                } else {
                    label
                },
                points,
            )
        })
        .collect())
}

/// Plots `y` against `x` of the sweep in `dir` (its `summary`) as `dir/<y>_vs_<x>.svg`; None
/// (and no file) when no case has a value of `y` (a metric the scene does not define).
#[cfg(feature = "plots")]
pub fn plot_sweep(
    dir: &Path,
    summary: &Summary,
    x: &str,
    y: &str,
) -> Result<Option<std::path::PathBuf>, SweepError> {
    let invalid = |message: String| SweepError::Invalid {
        path: dir.join(SWEEP_COPY),
        message,
    };
    let groups = pooled(summary, x, y).map_err(invalid)?;
    if groups.is_empty() {
        return Ok(None);
    }
    let groups: Vec<crate::post::plot::SpreadGroup> = groups
        .into_iter()
        .map(|(label, p)| (label, p.into_iter().map(|(a, b, c, _)| (a, b, c)).collect()))
        .collect();
    let path = dir.join(format!("{y}_vs_{x}.svg"));
    let title = format!("{y} against {x} (mean over seeds, error bars: their standard deviation)");
    let unit = crate::post::metrics::RunMetrics::unit(y);
    let y_label = if unit.is_empty() {
        y.to_string()
    } else {
        format!("{y} ({unit})")
    };
    Ok(Some(crate::post::plot::plot_spread(
        &path,
        &title,
        (x, &y_label),
        &groups,
    )?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooling_groups_by_the_other_keys_and_averages_the_seeds() {
        let row = |g: &str, mu: &str, seed: &str, rise: &str| {
            ["case", g, mu, seed, rise].map(String::from).to_vec()
        };
        let summary = Summary {
            keys: ["vibration.gamma", "wall.mu"].map(String::from).to_vec(),
            header: ["case", "vibration.gamma", "wall.mu", "seed", "rise_rate"]
                .map(String::from)
                .to_vec(),
            rows: vec![
                row("2.0", "0.5", "1", "1.0"),
                row("2.0", "0.5", "2", "3.0"),
                row("3.0", "0.5", "1", "4.0"),
                row("3.0", "0.5", "2", ""),
                row("2.0", "0.1", "1", "0.5"),
            ],
        };
        let groups = pooled(&summary, "vibration.gamma", "rise_rate").unwrap();
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].0, "wall.mu=0.5");
        // Mean 2 and sample deviation sqrt(2) of 1 and 3; a case without a value is left out.
        assert_eq!(groups[0].1[0], (2.0, 2.0, 2f64.sqrt(), 2));
        assert_eq!(groups[0].1[1], (3.0, 4.0, 0.0, 1));
        assert_eq!(groups[1].1, vec![(2.0, 0.5, 0.0, 1)]);
        let not_swept = pooled(&summary, "seed", "rise_rate").unwrap_err();
        assert!(not_swept.contains("not a swept key"), "{not_swept}");
        let not_metric = pooled(&summary, "wall.mu", "wall.mu").unwrap_err();
        assert!(not_metric.contains("not a metric"), "{not_metric}");
    }
}
