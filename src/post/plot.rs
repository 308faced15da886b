//! Plots of runs (SVG, plotters): the large sphere and the small spheres' centre of mass with
//! the base motion (Figs. 3, 7, 8), one cycle's displacements and velocities (Fig. 9), and the
//! coordination number (Fig. 10). Several runs overlay in one figure for comparisons.

use crate::output::{OutputError, SeriesColumn, SeriesTable};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
/// Why a plot could not be made.
pub enum PlotError {
    #[error(transparent)]
    /// Its data could not be read.
    Read(#[from] OutputError),
    #[error("{0}")]
    /// The cycle window is outside the runs.
    Window(String),
    #[error("cannot draw {path}: {message}")]
    /// The SVG could not be drawn or written.
    Draw {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// (cycle, column) points of a run with finite values, optionally within [from, to] cycles.
fn points(run: &SeriesTable, column: SeriesColumn, window: Option<(f64, f64)>) -> Vec<(f64, f64)> {
    run.column(SeriesColumn::Cycle)
        .iter()
        .zip(run.column(column))
        .filter(|(c, v)| v.is_finite() && window.is_none_or(|(a, b)| **c >= a && **c <= b))
        .map(|(c, v)| (*c, *v))
        .collect()
}

fn last_cycle(run: &SeriesTable) -> f64 {
    run.column(SeriesColumn::Cycle)
        .last()
        .copied()
        .unwrap_or(0.0)
}

const COLOURS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// One curve of a panel.
struct Curve {
    points: Vec<(f64, f64)>,
    label: String,
    colour: RGBColor,
    dashed: bool,
}

fn draw_panel(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<(), String> {
    let all = curves.iter().flat_map(|c| c.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = 0.05 * (y1 - y0).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| e.to_string())?;
    for curve in curves {
        let colour = curve.colour;
        let style = if curve.dashed {
            colour.stroke_width(1)
        } else {
            colour.stroke_width(2)
        };
        let series = if curve.dashed {
            // Dashes: every other short run of points.
            let dashed: Vec<(f64, f64)> = curve
                .points
                .iter()
                .enumerate()
                .filter(|(k, _)| (k / 4) % 2 == 0)
                .map(|(_, p)| *p)
                .collect();
            chart
                .draw_series(
                    dashed
                        .into_iter()
                        .map(move |p| Circle::new(p, 1, colour.filled())),
                )
                .map_err(|e| e.to_string())?
        } else {
            chart
                .draw_series(LineSeries::new(curve.points.clone(), style))
                .map_err(|e| e.to_string())?
        };
        series
            .label(curve.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

fn save(
    path: &Path,
    size: (u32, u32),
    panels: &[(&str, &str, &str, Vec<Curve>)],
) -> Result<PathBuf, PlotError> {
    render(path, size, |root| {
        let areas = root.split_evenly((panels.len(), 1));
        for (area, (title, x, y, curves)) in areas.iter().zip(panels) {
            draw_panel(area, title, x, y, curves)?;
        }
        Ok(())
    })
}

type Svg<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// A white SVG of `size` at `path`, drawn by `draw`; errors name the file.
fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Svg) -> Result<(), String>,
) -> Result<PathBuf, PlotError> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    let result = root
        .fill(&WHITE)
        .map_err(|e| e.to_string())
        .and_then(|_| draw(&root))
        .and_then(|_| root.present().map_err(|e| e.to_string()));
    result.map_err(|message| PlotError::Draw {
        path: path.to_owned(),
        message,
    })?;
    Ok(path.to_owned())
}

/// First cycle of the one-cycle window: `cycle` if the shortest run reaches it, else cycle 10
/// when every run reached 11, else the last whole cycle of the shortest run.
fn window_start(runs: &[SeriesTable], cycle: Option<f64>) -> Result<f64, PlotError> {
    let shortest = runs.iter().map(last_cycle).fold(f64::INFINITY, f64::min);
    match cycle {
        Some(c) if c >= shortest => Err(PlotError::Window(format!(
            "--cycle {c} starts past the end of the shortest run (cycle {shortest:.3}); give a cycle below it"
        ))),
        Some(c) => Ok(c),
        None if shortest >= 11.0 => Ok(10.0),
        None => Ok((shortest - 1.0).floor().max(0.0)),
    }
}

/// One curve per run and column (`(column, label, dashed)`), within `window` cycles: colours
/// tell columns apart for one run and runs apart for several (then the dashed columns dash).
fn curves(
    runs: &[SeriesTable],
    columns: &[(SeriesColumn, &str, bool)],
    window: Option<(f64, f64)>,
) -> Vec<Curve> {
    let single = runs.len() == 1;
    let mut curves = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        for (c, (column, what, dashed)) in columns.iter().enumerate() {
            curves.push(Curve {
                points: points(run, *column, window),
                label: if single {
                    what.to_string()
                } else {
                    format!("{} {what}", run.label)
                },
                colour: COLOURS[if single { c } else { k } % COLOURS.len()],
                dashed: *dashed && !single,
            });
        }
    }
    curves
}

/// What the series' `large_z` and `small_com_z` columns are called in the plots: the paper's
/// large sphere and small spheres, or (another mix of species) the largest species and the
/// others.
#[derive(Debug, Clone)]
pub struct SeriesNames {
    /// `large_z`'s.
    pub large: String,
    /// `small_com_z`'s.
    pub others: String,
}

impl SeriesNames {
    /// The paper's names (also those of runs whose scenes are unknown).
    pub fn paper() -> SeriesNames {
        SeriesNames {
            large: "large sphere".into(),
            others: "small spheres' COM".into(),
        }
    }

    /// The names the scene of the run in `dir` gives (the paper's when it has no readable
    /// `scene.toml`: another code's imported run).
    pub fn of_run(dir: &crate::output::RunDirectory) -> SeriesNames {
        crate::scene::read_scene(&dir.scene_path(), &[])
            .map_or_else(|_| Self::paper(), |scene| Self::of_scene(&scene))
    }

    /// The names `scene`'s species give the columns.
    pub fn of_scene(scene: &crate::scene::Scene) -> SeriesNames {
        match scene.large_species() {
            Some(k) if scene.species.len() == 2 && scene.species[k].count == 1 => Self::paper(),
            Some(k) => SeriesNames {
                large: format!("{} (largest species)", scene.species[k].name),
                others: "other species' COM".into(),
            },
            None => SeriesNames {
                large: "largest species".into(),
                others: "spheres' COM".into(),
            },
        }
    }
}

/// Writes `rise.svg`, `cycle.svg` and `coordination.svg` for the runs into `out`. `cycle` picks
/// the one-cycle window of Figs. 9 and 10b (default: cycle 10 when every run reached 11, else
/// the last whole cycle of the shortest run); a still scene's runs (cycle = t) are plotted
/// against t0, their window one t0 long.
pub fn plot_runs(
    runs: &[SeriesTable],
    out: &Path,
    cycle: Option<f64>,
    names: &SeriesNames,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(out).map_err(|e| PlotError::Draw {
        path: out.to_owned(),
        message: e.to_string(),
    })?;
    let from = window_start(runs, cycle)?;
    let window = Some((from, from + 1.0));
    let curves = |columns: &[(SeriesColumn, &str, bool)], window| curves(runs, columns, window);
    let base = |window| Curve {
        points: points(&runs[0], SeriesColumn::BaseZ, window),
        label: "base z(t)".into(),
        colour: RGBColor(150, 150, 150),
        dashed: false,
    };

    let vibrating = runs
        .iter()
        .any(|r| r.column(SeriesColumn::T) != r.column(SeriesColumn::Cycle));
    let (x_label, unit) = if vibrating {
        ("cycles", "cycle")
    } else {
        ("t / t0", "t")
    };
    let (large, others) = (&names.large, &names.others);
    let mut rise = curves(
        &[
            (SeriesColumn::LargeZ, &format!("{large} z"), false),
            (SeriesColumn::SmallComZ, &format!("{others} z"), true),
        ],
        None,
    );
    rise.push(base(None));
    let mut displacement = curves(
        &[
            (SeriesColumn::LargeZ, &format!("{large} z"), false),
            (SeriesColumn::SmallComZ, &format!("{others} z"), true),
        ],
        window,
    );
    displacement.push(base(window));
    let velocity = curves(
        &[
            (SeriesColumn::LargeVz, &format!("{large} vz"), false),
            (SeriesColumn::SmallComVz, &format!("{others} vz"), true),
        ],
        window,
    );
    let cycle_title = format!("{unit} {from} to {}", from + 1.0);
    let mut written = Vec::new();
    if runs.iter().any(|r| !r.body_names().is_empty()) {
        written.push(save(
            &out.join("bodies.svg"),
            (900, 900),
            &[
                (
                    "rigid bodies: height of the centre of mass above the base",
                    x_label,
                    "z - base_z / d0",
                    body_curves(runs, "z"),
                ),
                (
                    "rigid bodies: tilt (their z axis from the vertical)",
                    x_label,
                    "tilt / degrees",
                    body_curves(runs, "tilt"),
                ),
            ],
        )?);
    }
    let rise_title = format!("{large} and {others} (Figs. 3, 7, 8)");
    let mut figures = vec![
        save(
            &out.join("rise.svg"),
            (900, 560),
            &[(&rise_title, x_label, "z / d0", rise)],
        )?,
        save(
            &out.join("cycle.svg"),
            (900, 900),
            &[
                (
                    &format!("displacements, {cycle_title} (Fig. 9a)"),
                    x_label,
                    "z / d0",
                    displacement,
                ),
                (
                    &format!("velocities, {cycle_title} (Fig. 9b)"),
                    x_label,
                    "vz / (d0/t0)",
                    velocity,
                ),
            ],
        )?,
        save(
            &out.join("coordination.svg"),
            (900, 900),
            &[
                (
                    "coordination number (Fig. 10a)",
                    x_label,
                    "contacts per particle",
                    curves(&[(SeriesColumn::Coordination, "coordination", false)], None),
                ),
                (
                    &format!("coordination number, {cycle_title} (Fig. 10b)"),
                    x_label,
                    "contacts per particle",
                    curves(
                        &[(SeriesColumn::Coordination, "coordination", false)],
                        window,
                    ),
                ),
            ],
        )?,
    ];
    figures.append(&mut written);
    Ok(figures)
}

/// Each run's bodies' `quantity` (`z`: above the base; `tilt`) against the cycle column, a
/// colour per run and body.
fn body_curves(runs: &[SeriesTable], quantity: &str) -> Vec<Curve> {
    let mut curves = Vec::new();
    for run in runs {
        for name in run.body_names() {
            let x = run.column(SeriesColumn::Cycle);
            let y = run.named(&format!("body_{name}_{quantity}"));
            let base = run.column(SeriesColumn::BaseZ);
            let points = (0..x.len().min(y.len()))
                .map(|k| {
                    (
                        x[k],
                        if quantity == "z" {
                            y[k] - base[k]
                        } else {
                            y[k]
                        },
                    )
                })
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .collect();
            let k = curves.len();
            curves.push(Curve {
                points,
                label: if runs.len() == 1 {
                    name
                } else {
                    format!("{} {name}", run.label)
                },
                colour: COLOURS[k % COLOURS.len()],
                dashed: false,
            });
        }
    }
    curves
}

/// Contacts a PDF fit must have been made of to be drawn in `networks.svg`.
const FIT_MIN_CONTACTS: f64 = 1000.0;

/// (x, y) points of two columns of a table, finite ones within `window` of x (and, given
/// `keep`, only the rows it marks).
fn named_points(
    table: &SeriesTable,
    (x, y): (&str, &str),
    window: (f64, f64),
    keep: Option<&[bool]>,
) -> Vec<(f64, f64)> {
    table
        .named(x)
        .iter()
        .zip(table.named(y))
        .enumerate()
        .filter(|(k, (a, b))| {
            keep.is_none_or(|keep| keep[*k])
                && a.is_finite()
                && b.is_finite()
                && **a >= window.0
                && **a <= window.1
        })
        .map(|(_, (a, b))| (*a, *b))
        .collect()
}

/// Writes `networks.svg` from a run's in-run analysis (`analysis.csv`): the number of force
/// networks, the largest network's and the strong subnetwork's sizes, the coordination number
/// (Fig. 10b), and the Eq. 11 fit's parameters where the PDF was fitted, through one cycle
/// (`cycle`, or cycle 10 when the analysis covers it, else its last whole cycle, else all of
/// it). Returns None when the table has no network or fit columns filled.
pub fn plot_networks(
    analysis: &SeriesTable,
    series: &SeriesTable,
    out: &Path,
    cycle: Option<f64>,
) -> Result<Option<PathBuf>, PlotError> {
    let vibrating = analysis.named("cycle").iter().any(|c| c.is_finite());
    let x = if vibrating { "cycle" } else { "t" };
    let xs: Vec<f64> = analysis
        .named(x)
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let (Some(&first), Some(&last)) = (xs.first(), xs.last()) else {
        return Ok(None);
    };
    let window = match cycle {
        Some(c) => (c, c + 1.0),
        None if vibrating && last - first >= 1.0 => {
            let from = if first <= 10.0 && last >= 11.0 {
                10.0
            } else {
                (last - 1.0).floor().max(first)
            };
            (from, from + 1.0)
        }
        None => (first, last),
    };
    let curve = |column: &str, label: &str, colour: RGBColor, keep: Option<&[bool]>| Curve {
        points: named_points(analysis, (x, column), window, keep),
        label: label.into(),
        colour,
        dashed: false,
    };
    let networks = vec![curve("networks", "force networks", BLUE, None)];
    let sizes = vec![
        curve("largest_particles", "largest network", BLUE, None),
        curve(
            "strong_largest_particles",
            "largest strong (F_n > mean) network",
            RED,
            None,
        ),
    ];
    // Only fits the data determine: each error below its value, over at least
    // `FIT_MIN_CONTACTS` contacts (in flight a PDF of a few hundred contacts fits anything).
    let contacts = analysis.named("contacts");
    let determined: Vec<bool> = (0..analysis.named(x).len())
        .map(|k| {
            contacts.get(k).is_some_and(|&n| n >= FIT_MIN_CONTACTS)
                && ["eq11_a", "eq11_b", "eq11_beta"].iter().all(|name| {
                    let (v, e) = (analysis.named(name), analysis.named(&format!("{name}_err")));
                    e.get(k).zip(v.get(k)).is_some_and(|(e, v)| *e < v.abs())
                })
        })
        .collect();
    let fit = vec![
        curve("eq11_a", "a", BLUE, Some(&determined)),
        curve("eq11_b", "b", RED, Some(&determined)),
        curve("eq11_beta", "beta", GREEN, Some(&determined)),
    ];
    let mut coordination = vec![curve(
        "coordination",
        "pushing contacts (F_n > 0), the analysis's",
        BLACK,
        None,
    )];
    if vibrating {
        coordination.push(Curve {
            points: points(series, SeriesColumn::Coordination, Some(window)),
            label: "touching contacts, series.csv (Fig. 10)".into(),
            colour: RGBColor(150, 150, 150),
            dashed: false,
        });
    }
    let filled = |curves: &[Curve]| curves.iter().any(|c| !c.points.is_empty());
    if !filled(&networks) && !filled(&sizes) && !filled(&fit) {
        return Ok(None);
    }
    let x_label = if vibrating { "cycles" } else { "t / t0" };
    let span = format!("{:.3} to {:.3} {x_label}", window.0, window.1);
    let titles = [
        format!("force networks, {span}"),
        format!("largest network and strong subnetwork, {span}"),
        format!("coordination number, {span} (Fig. 10b)"),
        format!("force PDF, Eq. 11 fit ({FIT_MIN_CONTACTS} contacts or more, errors below values), {span}"),
    ];
    let fitted = filled(&fit);
    let mut panels = vec![
        (titles[0].as_str(), x_label, "networks", networks),
        (titles[1].as_str(), x_label, "particles", sizes),
        (
            titles[2].as_str(),
            x_label,
            "contacts per particle",
            coordination,
        ),
    ];
    if fitted {
        panels.push((titles[3].as_str(), x_label, "a, b, beta", fit));
    }
    save(
        &out.join("networks.svg"),
        (900, 300 * panels.len() as u32),
        &panels,
    )
    .map(Some)
}

/// Every plot of one run directory into `out`: those of [`plot_runs`], and `networks.svg`
/// when the run has an in-run analysis.
pub fn plot_run_directory(
    dir: &crate::output::RunDirectory,
    out: &Path,
    cycle: Option<f64>,
) -> Result<Vec<PathBuf>, PlotError> {
    let series = dir.read_series()?;
    let names = SeriesNames::of_run(dir);
    let mut written = plot_runs(std::slice::from_ref(&series), out, cycle, &names)?;
    let analysis_path = dir.analysis_csv();
    if analysis_path.exists() {
        let analysis = SeriesTable::read(&analysis_path, dir.label())?;
        written.extend(plot_networks(&analysis, &series, out, cycle)?);
    }
    Ok(written)
}

/// Centre-of-mass error against cost of every trade-off setting (log cost axis): `points`
/// are (wall s per cycle, error, label), `front` the Pareto front's points, joined.
pub fn plot_pareto(
    points: &[(f64, f64, &str)],
    front: &[(f64, f64)],
    path: &Path,
) -> Result<PathBuf, PlotError> {
    render(path, (900, 600), |root| {
        let (x0, x1) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
        let y1 = points.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-3);
        let (x0, x1) = if x0.is_finite() {
            (x0 / 1.5, x1 * 1.5)
        } else {
            (0.1, 10.0)
        };
        let mut chart = ChartBuilder::on(root)
            .caption(
                "trade-off: bed centre-of-mass error against cost (Pareto front joined)",
                ("sans-serif", 18),
            )
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), 0.0..y1 * 1.15)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("wall seconds per simulated cycle")
            .y_desc("RMS small-sphere COM error vs dem t_c/50 / d0")
            .draw()
            .map_err(|e| e.to_string())?;
        let mut front_points = front.to_vec();
        front_points.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(front_points, COLOURS[2].stroke_width(2)))
            .map_err(|e| e.to_string())?;
        for &(x, y, label) in points {
            let colour = if label.starts_with("dem") {
                COLOURS[0]
            } else {
                COLOURS[1]
            };
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 5, colour.filled())))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.to_string(),
                    (x, y),
                    ("sans-serif", 12),
                )))
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

/// One group of a [`plot_spread`]: its label and (x, mean, spread) points.
pub type SpreadGroup = (String, Vec<(f64, f64, f64)>);

/// Means against x with error bars of +- the spread, one colour per group (a sweep's metric
/// against a swept key, seeds pooled).
pub fn plot_spread(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    groups: &[SpreadGroup],
) -> Result<PathBuf, PlotError> {
    let all = || groups.iter().flat_map(|(_, p)| p.iter());
    let (x0, x1) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    let (y0, y1) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.1 - p.2), b.max(p.1 + p.2))
    });
    let (x0, x1, y0, y1) = if x0.is_finite() {
        let (xpad, ypad) = (0.05 * (x1 - x0).max(1e-9), 0.05 * (y1 - y0).max(1e-9));
        (x0 - xpad, x1 + xpad, y0 - ypad, y1 + ypad)
    } else {
        (0.0, 1.0, 0.0, 1.0)
    };
    render(path, (800, 550), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(axes.0)
            .y_desc(axes.1)
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (label, points)) in groups.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let mut sorted = points.clone();
            sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(
                    sorted.iter().map(|p| (p.0, p.1)),
                    colour.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            chart
                .draw_series(sorted.iter().map(|&(x, m, s)| {
                    ErrorBar::new_vertical(x, m - s, m, m + s, colour.filled(), 8)
                }))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(
                    sorted
                        .iter()
                        .map(|&(x, m, _)| Circle::new((x, m), 4, colour.filled())),
                )
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            // Means against a swept value mostly rise: the upper left is free.
            .position(SeriesLabelPosition::UpperLeft)
            .border_style(BLACK)
            .background_style(WHITE)
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}
