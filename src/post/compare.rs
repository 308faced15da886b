//! `bnp compare RUN_A RUN_B ...`: each run against the first, aligned on time (the first run
//! interpolated linearly at the other's times): RMS and largest differences of the series
//! columns, the rise cycle (of [`crate::post::metrics`]), and the analysis of the snapshots both runs
//! hold, side by side.

use crate::output::{RunDirectory, SeriesColumn, SeriesTable};
use crate::post::plot::PlotError;

#[derive(Debug, thiserror::Error)]
/// Why runs could not be compared.
pub enum CompareError {
    #[error(transparent)]
    /// A plot could not be drawn.
    Plot(#[from] PlotError),
    #[error("{0}")]
    /// The request cannot be met.
    Usage(String),
}
use bnp_analysis::report::{analyze, AnalysisParams};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Columns compared.
pub const COMPARED: [SeriesColumn; 4] = [
    SeriesColumn::LargeZ,
    SeriesColumn::SmallComZ,
    SeriesColumn::Coordination,
    SeriesColumn::KineticEnergy,
];

/// Differences of one column of one run against the first.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnDifference {
    /// The column.
    pub column: SeriesColumn,
    /// How it compares.
    pub outcome: Difference,
}

/// What comparing one column gave: never agreement by default when data are missing.
#[derive(Debug, Clone, PartialEq)]
pub enum Difference {
    /// RMS and largest difference over the times both runs have a finite value.
    Measured {
        /// RMS difference.
        rms: f64,
        /// Largest difference.
        max: f64,
        /// Times compared.
        points: usize,
    },
    /// The column is absent or has no finite value in the named run.
    Missing {
        /// The run without it.
        run: String,
    },
    /// Both have the column, but no common time with a finite value in both.
    NoOverlap,
}

/// `value` of the first run at time `t` (linear interpolation; exact at its own times; None
/// outside its range).
fn interpolate(times: &[f64], values: &[f64], t: f64) -> Option<f64> {
    let k = times.partition_point(|&x| x < t);
    if times.get(k) == Some(&t) {
        return Some(values[k]);
    }
    if k == 0 || k == times.len() {
        return None;
    }
    let (t0, t1) = (times[k - 1], times[k]);
    Some(values[k - 1] + (values[k] - values[k - 1]) * (t - t0) / (t1 - t0))
}

/// RMS and largest differences of `run` against `reference` for each compared column; a
/// column missing or empty in either is reported as such.
pub fn series_differences(reference: &SeriesTable, run: &SeriesTable) -> Vec<ColumnDifference> {
    let usable = |table: &SeriesTable, column| table.column(column).iter().any(|v| v.is_finite());
    COMPARED
        .iter()
        .map(|&column| {
            let outcome = if !usable(reference, column) {
                Difference::Missing {
                    run: reference.label.clone(),
                }
            } else if !usable(run, column) {
                Difference::Missing {
                    run: run.label.clone(),
                }
            } else {
                let (times, values) = (reference.column(SeriesColumn::T), reference.column(column));
                let diffs: Vec<f64> = run
                    .column(SeriesColumn::T)
                    .iter()
                    .zip(run.column(column))
                    .filter_map(|(&t, &v)| interpolate(times, values, t).map(|r| v - r))
                    .filter(|d| d.is_finite())
                    .collect();
                if diffs.is_empty() {
                    Difference::NoOverlap
                } else {
                    Difference::Measured {
                        rms: (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt(),
                        max: diffs.iter().map(|d| d.abs()).fold(0.0, f64::max),
                        points: diffs.len(),
                    }
                }
            };
            ColumnDifference { column, outcome }
        })
        .collect()
}

/// The comparison as Markdown, and overlay plots in `plots` when given.
/// `column_map` holds THEIRS=OURS names for the runs after the first (another code's series).
pub fn compare_runs(
    runs: &[PathBuf],
    column_map: &[String],
    plots: Option<&Path>,
) -> Result<String, CompareError> {
    let renames = parse_column_map(column_map)?;
    let runs: Vec<RunDirectory> = runs.iter().map(|r| RunDirectory::open(r)).collect();
    let mut series: Vec<SeriesTable> = runs
        .iter()
        .map(RunDirectory::read_series)
        .collect::<Result<_, _>>()
        .map_err(PlotError::from)?;
    for table in series.iter_mut().skip(1) {
        for (theirs, ours) in &renames {
            table.rename(theirs, *ours);
        }
    }
    let mut md = String::new();
    let _ = writeln!(md, "## Series against {}\n", series[0].label);
    let _ = writeln!(
        md,
        "| run | column | RMS difference | largest difference |\n|---|---|---|---|"
    );
    for run in &series[1..] {
        for d in series_differences(&series[0], run) {
            let (rms, max) = match &d.outcome {
                Difference::Measured { rms, max, .. } => {
                    (format!("{rms:.4e}"), format!("{max:.4e}"))
                }
                Difference::Missing { run } => {
                    let missing = format!("missing in {run}");
                    (missing.clone(), missing)
                }
                Difference::NoOverlap => ("no common time".into(), "no common time".into()),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {rms} | {max} |",
                run.label,
                d.column.name()
            );
        }
    }
    let _ = writeln!(md, "\n## Rise cycle (first whole cycle whose mean large-sphere height reaches {} of the bed height; `bnp metrics`)\n", crate::post::metrics::DEFAULT_RISE_FRACTION);
    let _ = writeln!(md, "| run | rise cycle | cycles run |\n|---|---|---|");
    for run in &series {
        let rise = match crate::post::metrics::SeriesColumns::of(run) {
            Err(column) => format!("unknown: {} missing", column.name()),
            Ok(columns) => crate::post::metrics::run_metrics(
                &columns,
                crate::post::metrics::DEFAULT_RISE_FRACTION,
            )
            .rise_cycle
            .map_or("not reached".to_string(), |c| format!("{c}")),
        };
        let _ = writeln!(
            md,
            "| {} | {rise} | {:.2} |",
            run.label,
            run.column(SeriesColumn::Cycle)
                .last()
                .copied()
                .unwrap_or(0.0)
        );
    }
    write_snapshot_table(&mut md, &runs, &series);
    if let Some(out) = plots {
        // Another code's runs carry no scene of ours: the paper's names.
        crate::post::plot::plot_runs(&series, out, None, &crate::post::plot::SeriesNames::paper())?;
        let _ = writeln!(md, "\nOverlay plots: {}", out.display());
    }
    Ok(md)
}

/// THEIRS=OURS entries of `--column`, checked against the series columns.
fn parse_column_map(column_map: &[String]) -> Result<Vec<(String, SeriesColumn)>, CompareError> {
    let mut renames = Vec::new();
    for entry in column_map {
        let (theirs, ours) = entry.split_once('=').ok_or_else(|| {
            CompareError::Usage(format!(
                "--column {entry}: expected THEIRS=OURS, e.g. --column zlarge=large_z"
            ))
        })?;
        let column = SeriesColumn::ALL
            .into_iter()
            .find(|c| c.name() == ours)
            .ok_or_else(|| {
                CompareError::Usage(format!(
                    "--column {entry}: `{ours}` is not a bnp series column; one of {}",
                    SeriesColumn::header()
                ))
            })?;
        renames.push((theirs.to_string(), column));
    }
    Ok(renames)
}

/// The analyses of the snapshots every run holds, side by side.
fn write_snapshot_table(md: &mut String, runs: &[RunDirectory], series: &[SeriesTable]) {
    // Snapshots present in every run.
    let common: Vec<String> = runs[0]
        .stems()
        .into_iter()
        .filter(|s| runs[1..].iter().all(|r| r.stems().contains(s)))
        .collect();
    if !common.is_empty() {
        let _ = writeln!(md, "\n## Snapshots\n");
        let _ = writeln!(md, "| snapshot | run | networks | largest (particles, edges, coordination) | strong largest | PDF fit a, b, beta | MST N_E per pass |\n|---|---|---|---|---|---|---|");
        for stem in &common {
            for (run, dir) in series.iter().zip(runs) {
                let Ok(snapshot) =
                    bnp_analysis::read::read_bnp(&dir.particles_csv(stem), &dir.contacts_csv(stem))
                else {
                    continue;
                };
                let a = analyze(&snapshot, &AnalysisParams::default());
                let n = &a.networks;
                let fit = a.pdf.fit.as_ref().map_or("-".to_string(), |f| {
                    format!("{:.2}, {:.2}, {:.2}", f.a, f.b, f.beta)
                });
                let passes: Vec<String> = a
                    .mst
                    .passes
                    .iter()
                    .map(|p| p.largest.edges.to_string())
                    .collect();
                let _ = writeln!(
                    md,
                    "| {stem} | {} | {} | {}, {}, {:.2} | {} | {fit} | {} |",
                    run.label,
                    n.count,
                    n.largest.particles,
                    n.largest.edges,
                    n.largest.coordination,
                    a.strong.largest.particles,
                    passes.join(", ")
                );
            }
        }
    }
}
