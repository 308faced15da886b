//! Command-line definitions (clap). `main.rs` parses these and calls the library.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// A finite number, or the reason it is not, for clap's message (which names the option).
fn finite(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(format!("must be a finite number, got {text}"))
    }
}

/// A finite number > 0.
fn positive(text: &str) -> Result<f64, String> {
    let value = finite(text)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(format!("must be positive, got {text}"))
    }
}

/// A finite number >= 0.
fn non_negative(text: &str) -> Result<f64, String> {
    let value = finite(text)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(format!("must be zero or positive, got {text}"))
    }
}

/// A count of at least one.
fn at_least_one(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("must be a whole number of at least 1, got {text}")),
    }
}

/// A finite number > 1 (an elongation factor).
fn above_one(text: &str) -> Result<f64, String> {
    let value = finite(text)?;
    if value > 1.0 {
        Ok(value)
    } else {
        Err(format!(
            "must be above 1 (each pass lengthens the edges already chosen), got {text}"
        ))
    }
}

/// Brazil-nut granular segregation on rapier: spring-dashpot DEM of a vibrated bed
/// (Sun, Battaglia & Subramaniam, PRE 74, 061307). Reduced units: d0 = m0 = g = 1.
#[derive(Debug, Parser)]
#[command(name = "bnp", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene: writes scene.toml, series.csv and snapshots into the output directory.
    Run(RunArgs),
    /// Make an initial bed: lattice fill, high-frequency compaction with the large sphere held,
    /// relaxation under gravity.
    Prepare(PrepareArgs),
    /// Benchmarks that print numbers: `dem` stepping, the analysis, bnp against LAMMPS (speed and
    /// agreement), scaling, the speed-accuracy trade-off, the extremes, the mesh wall, the view.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// Analyse a snapshot (bnp or LAMMPS): networks, force PDF and fits, correlation, multipass MST.
    Analyze(AnalyzeArgs),
    /// Write the scene for another DEM code: `bnp export lammps SCENE --out DIR`.
    Export {
        #[command(subcommand)]
        to: ExportCommand,
    },
    /// Turn another code's run into a bnp run directory: `bnp import lammps DIR --out RUN`.
    Import {
        #[command(subcommand)]
        from: ImportCommand,
    },
    /// Compare runs: series differences against the first, rise times, snapshot analyses, overlay plots.
    Compare(CompareArgs),
    /// Two states of one bed particle by particle and contact by contact: a bnp run or
    /// snapshot, a LAMMPS dump pair, or a DEM code's CSV files with named columns.
    Diff(DiffArgs),
    /// Plot one run, or overlay several: rise (Figs. 3, 7, 8), one cycle (Fig. 9), coordination (Fig. 10).
    Plot(PlotArgs),
    /// Run a sweep file (a scene plus [sweep]: key paths with lists, seeds) as one run per case
    /// on every core, resumable; `--slurm` writes a job array instead; `collect` sums it up.
    Sweep(SweepArgs),
    /// A run's metrics from its series: rise cycle and rate, final height, first arrival,
    /// coordination on the base and in flight, take-off and landing phases (docs/sweeps.md).
    Metrics(MetricsArgs),
    /// Replay a finished run's frame file (run.frames_every) in the browser, with a time slider.
    View(ViewArgs),
    /// Draw a run's frames as PNG pictures (and an animated GIF) for slides, without a browser.
    Render(RenderArgs),
}

/// Where the view's page is served.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Port of the page (0: a free one; the URL is the first line printed).
    #[arg(long, default_value_t = 8000)]
    pub port: u16,
    /// Address to serve on: loopback unless given (another address lets anyone on that
    /// network watch and control the run).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: std::net::IpAddr,
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Run directory with a frame file (frames.bin).
    pub run: PathBuf,
    #[command(flatten)]
    pub serve: ServeArgs,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Run directory with a frame file (frames.bin).
    pub run: PathBuf,
    /// Directory for the pictures.
    #[arg(long)]
    pub out: PathBuf,
    /// Every E-th frame.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Camera: side, cutaway (front half of the small spheres removed) or top.
    #[arg(long, value_enum, default_value = "cutaway")]
    pub view: bnp::view::render::Projection,
    /// Picture size in pixels, WxH.
    #[arg(long, default_value = "800x600", value_parser = picture_size)]
    pub size: (u32, u32),
    /// Draw the strong force chains.
    #[arg(long)]
    pub chains: bool,
    /// Also write frames.gif, an animation of the pictures.
    #[arg(long)]
    pub gif: bool,
}

/// "WxH" -> (W, H).
fn picture_size(text: &str) -> Result<(u32, u32), String> {
    let parse = |t: &str| t.trim().parse::<u32>().ok();
    text.split_once(['x', 'X'])
        .and_then(|(w, h)| Some((parse(w)?, parse(h)?)))
        .ok_or_else(|| format!("`{text}` is not a size: give WxH in pixels, e.g. 800x600"))
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Sweep file: a scene plus a [sweep] table (docs/sweeps.md).
    #[arg(required = true)]
    pub file: Option<PathBuf>,
    /// Where the case directories go [default: sweeps/<scene name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Cases at once [default: one per core].
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// run.threads of each case that leaves it at 0 [default: the cores shared among the jobs].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only case K (0-based; what a SLURM array task does).
    #[arg(long)]
    pub case: Option<usize>,
    /// Write OUT/sweep.slurm, a SLURM job array with one task per case, and run nothing.
    #[arg(long, conflicts_with = "case")]
    pub slurm: bool,
    /// Allow more than 10^4 cases.
    #[arg(long)]
    pub yes: bool,
    /// No progress line.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Write DIR/summary.csv (a row per case: swept values, seed, metrics, wall time, status)
    /// and, with --x and --y, a plot of a metric against a swept key with the seeds pooled.
    Collect(CollectArgs),
}

#[derive(Debug, Args)]
pub struct CollectArgs {
    /// The sweep's directory.
    pub dir: PathBuf,
    /// A swept key (the plot's x axis).
    #[arg(long, requires = "y")]
    pub x: Option<String>,
    /// A metric of `bnp metrics` (the plot's y axis).
    #[arg(long, requires = "x")]
    pub y: Option<String>,
}

#[derive(Debug, Args)]
pub struct MetricsArgs {
    /// Run directory (with a series.csv).
    pub run: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Fraction of the bed height the large sphere must reach for the rise cycle and the
    /// first arrival.
    #[arg(long, default_value_t = bnp::post::metrics::DEFAULT_RISE_FRACTION, value_parser = positive)]
    pub fraction: f64,
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run directories (each with a series.csv).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where the SVG files go [default: RUN/plots for one run, ./plots for several].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// First cycle of the one-cycle window [default: 10 if reached, else the last whole cycle].
    #[arg(long, value_parser = non_negative, allow_negative_numbers = true)]
    pub cycle: Option<f64>,
}

/// Snapshot file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    Bnp,
    Lammps,
}

#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// A bnp particles_<time>.csv (contacts_<time>.csv is found beside it) or both files; or
    /// the LAMMPS `dump custom` and `dump local` files, in either order; or a run directory
    /// with a contact stream (with --at or --every).
    #[arg(required = true, num_args = 1..=2)]
    pub files: Vec<PathBuf>,
    /// Run directory: analyse the contact-stream frame nearest this time (cycles, or t0
    /// without vibration) as a snapshot.
    #[arg(long, conflicts_with = "every", allow_negative_numbers = true)]
    pub at: Option<f64>,
    /// Run directory: write analysis.csv (the in-run analysis's table) of every K-th frame of
    /// the contact stream into --out [default: RUN/stream_analysis].
    #[arg(long, value_parser = at_least_one)]
    pub every: Option<usize>,
    /// With --every: the parts to compute, comma-separated [default: all of networks,
    /// strong, pdf, mst, correlation, length].
    #[arg(long, value_delimiter = ',', requires = "every")]
    pub analyses: Vec<String>,
    /// Input format [default: detected from the first file's `ITEM:` header].
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Names of the LAMMPS local dump's columns (`_` skips one).
    #[arg(long, default_value = bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS)]
    pub lammps_columns: String,
    /// LAMMPS timestep to analyse [default: the last].
    #[arg(long)]
    pub step: Option<i64>,
    /// Multipass MST passes.
    #[arg(long, default_value_t = 5, value_parser = at_least_one)]
    pub passes: usize,
    /// Factor applied to the length of every chosen edge before each further pass.
    #[arg(long, default_value_t = 1.2, value_parser = above_one, allow_negative_numbers = true)]
    pub elongation: f64,
    /// Bin width of the force PDF, in units of the mean force.
    #[arg(long, default_value_t = 0.1, value_parser = positive, allow_negative_numbers = true)]
    pub pdf_bin: f64,
    /// Bin width of the force correlation, d0.
    #[arg(long, default_value_t = 0.1, value_parser = positive, allow_negative_numbers = true)]
    pub correlation_bin: f64,
    /// Range of the force correlation, d0.
    #[arg(long, default_value_t = 6.0, value_parser = positive, allow_negative_numbers = true)]
    pub correlation_range: f64,
    /// Print the result as one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Also write CSV tables and SVG plots into this (new) directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct DiffArgs {
    /// State A: a run directory or an exported deck's directory (with --at), a particles CSV
    /// (its contacts_<x>.csv found beside it), or a LAMMPS `dump custom` (contacts_<x>.dump
    /// beside it).
    pub a: PathBuf,
    /// State B: the same kinds.
    pub b: PathBuf,
    /// A's contacts file, where it is not the one beside A's particles.
    #[arg(long)]
    pub contacts_a: Option<PathBuf>,
    /// B's contacts file, where it is not the one beside B's particles.
    #[arg(long)]
    pub contacts_b: Option<PathBuf>,
    /// The time of a directory's snapshot or dump (cycles, or t0 without vibration).
    #[arg(long, allow_negative_numbers = true)]
    pub at: Option<f64>,
    /// Names of a LAMMPS local dump's columns (`_` skips one; ftx,fty,ftz the tangential force).
    #[arg(long, default_value = bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS)]
    pub lammps_columns: String,
    /// How many of the worst entries of each quantity to name.
    #[arg(long, default_value_t = 5)]
    pub worst: usize,
    /// Print the result as one JSON object instead of the text.
    #[arg(long)]
    pub json: bool,
    /// Also write histograms of the differences (log10) to this SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Options shared by commands that load a scene.
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// Scene file (TOML; docs/scene-format.md).
    pub scene: PathBuf,
    /// Override a scene key, e.g. --set contact.mu=0.1 (repeatable).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scene file (TOML; docs/scene-format.md); omit with --resume.
    #[arg(required_unless_present = "resume")]
    pub scene: Option<PathBuf>,
    /// Override a scene key, e.g. --set contact.mu=0.1 (repeatable).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
    /// Write an atomic checkpoint (checkpoint.bin in the output directory) this often, in
    /// cycles (t0 without vibration), and at the end (sets run.checkpoint_every).
    #[arg(long, value_name = "CYCLES", value_parser = positive, allow_negative_numbers = true)]
    pub checkpoint_every: Option<f64>,
    /// Continue the run in DIR from its checkpoint, appending to its outputs. Only its length
    /// (--cycles, --duration), --checkpoint-every and its in-run analysis and contact stream
    /// (--set run.analyze_every=..., run.analyses, run.*_every, run.contacts_every) may change;
    /// the change is recorded in its scene.toml.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "out", "overwrite", "dt", "unsafe_dt"])]
    pub resume: Option<PathBuf>,
    /// Run length in vibration cycles (sets run.cycles).
    #[arg(long, value_parser = positive, allow_negative_numbers = true)]
    pub cycles: Option<f64>,
    /// Run length in t0 for a still container (sets run.duration).
    #[arg(long, value_parser = positive, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Time step in t0 (sets run.dt).
    #[arg(long, value_parser = positive, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Output directory [default: runs/<scene name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing run in the output directory.
    #[arg(long)]
    pub overwrite: bool,
    /// Allow dt above the mode's limit, e.g. t_c,min/5 (sets run.unsafe_dt; the contact is
    /// then badly resolved).
    #[arg(long)]
    pub unsafe_dt: bool,
    /// No progress bar (for logs).
    #[arg(long)]
    pub quiet: bool,
    /// Serve a live view of the run (docs/teaching.md); the URL is the first line printed,
    /// and the page stays up after the run until Ctrl-C.
    #[arg(long)]
    pub view: bool,
    /// With --view: start paused, until the page's Resume (open the page first).
    #[arg(long, requires = "view")]
    pub paused: bool,
    #[command(flatten)]
    pub serve: ServeArgs,
}

#[derive(Debug, Args)]
pub struct PrepareArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Packing CSV to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Random seed of the lattice jitter and polydisperse sizes [default: run.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// How the species are arranged: large-bottom (the lone large sphere at the bottom on the
    /// axis, the others stacked by species; without a lone large sphere, the species stacked
    /// from the largest up), layered (every species stacked in the scene's order) or mixed
    /// (shuffled).
    #[arg(long, default_value = "large-bottom")]
    pub layout: bnp::prepare::Layout,
    /// Stop relaxing once the kinetic energy per particle is below this (m0 g d0).
    #[arg(long, default_value_t = 1e-6, value_parser = positive, allow_negative_numbers = true)]
    pub kinetic_energy: f64,
    /// Longest relaxation, t0.
    #[arg(long, default_value_t = 200.0, value_parser = positive, allow_negative_numbers = true)]
    pub max_time: f64,
    /// High-frequency compaction amplitude, d0 (0 skips compaction: relax the lattice only).
    #[arg(long, default_value_t = 0.02, value_parser = non_negative, allow_negative_numbers = true)]
    pub compact_amplitude: f64,
    /// High-frequency compaction frequency, 1/t0.
    #[arg(long, default_value_t = 2.0, value_parser = positive, allow_negative_numbers = true)]
    pub compact_frequency: f64,
    /// Replace an existing packing file.
    #[arg(long)]
    pub overwrite: bool,
    /// No spinner and no progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Exit 0 even when --max-time ends the relaxation above the kinetic-energy target.
    #[arg(long)]
    pub allow_unrelaxed: bool,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Step a scene's bed in `dem` mode: steps/s, particle-steps/s, time share of each phase.
    Dem(BenchArgs),
    /// Time each part of the analysis of a snapshot (best of several repeats).
    Analysis(BenchAnalysisArgs),
    /// What the in-run analysis (networks and strong subnetwork every step) and the contact
    /// stream cost a run, as overheads over the same run without them.
    InRun(BenchInRunArgs),
    /// What the live view costs a run: no browser, one browser, a stalled browser, as
    /// overheads over the same run without the view; a frame's size and encoding time.
    View(BenchViewArgs),
    /// bnp `dem` against LAMMPS (1 and 2 processes) on the same bed, and their force difference.
    VsLammps(BenchVsLammpsArgs),
    /// Cost per particle-step and peak memory against the bed's size (1.5k to 1M spheres),
    /// bnp (1 thread, every core) beside LAMMPS (1, 2 processes): a Markdown table and a log-log plot
    Scaling(BenchScalingArgs),
    /// Cost per cycle and error against dem at t_c/50 of every mode and time step (CSV,
    /// Markdown table and the error-vs-cost plot).
    Tradeoff(BenchTradeoffArgs),
    /// The extremes matrix (kn, dt, gamma_n, mu, mass ratio, mode): what each cell does.
    Stability(BenchStabilityArgs),
    /// A triangle-mesh tube against the analytic cylinder on the half-depth bed: alternating
    /// timed pairs and their median ratio.
    Mesh(BenchMeshArgs),
    /// What rigid bodies cost among the paper's 7601 spheres: one cube for the large sphere,
    /// and 100 more hulls of 100 triangles, against the plain bed (one thread).
    Bodies(BenchBodiesArgs),
}

#[derive(Debug, Args)]
pub struct BenchBodiesArgs {
    /// The bed (its large sphere becomes the cube).
    #[arg(default_value = "scenes/bnp_7601.toml")]
    pub scene: PathBuf,
    /// Steps per timed run.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Rounds of the three runs.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
}

#[derive(Debug, Args)]
pub struct BenchMeshArgs {
    /// The half-depth bed's packing (3801 spheres in the paper's cylinder).
    #[arg(long, default_value = "scenes/packings/cylinder_3801.csv")]
    pub packing: PathBuf,
    /// Quads around the tube (two triangles each).
    #[arg(long, default_value_t = 100)]
    pub around: usize,
    /// Quads along the tube (80 d0 tall).
    #[arg(long, default_value_t = 50)]
    pub along: usize,
    /// Steps per timed run.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Alternating (analytic, mesh) pairs.
    #[arg(long, default_value_t = 5)]
    pub pairs: usize,
}

#[derive(Debug, Args)]
pub struct BenchInRunArgs {
    /// Scene whose bed is run.
    #[arg(default_value = "scenes/bnp_7601.toml")]
    pub scene: PathBuf,
    /// Steps of each run.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Steps between the contact stream's frames.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    pub stream_every: u64,
    /// Runs of each configuration (alternating; the best is kept).
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    pub repeats: usize,
    /// Override a scene key (repeatable), e.g. --set run.threads=1.
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
}

#[derive(Debug, Args)]
pub struct BenchViewArgs {
    /// Scene whose bed is run.
    #[arg(default_value = "scenes/bnp_7601.toml")]
    pub scene: PathBuf,
    /// Steps of each run.
    #[arg(long, default_value_t = 3000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Runs of each configuration (alternating; the best is kept).
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    pub repeats: usize,
    /// Override a scene key (repeatable), e.g. --set run.threads=1.
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
}

#[derive(Debug, Args)]
pub struct BenchStabilityArgs {
    /// Markdown file for the matrix.
    #[arg(long, default_value = "runs/stability.md")]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct BenchTradeoffArgs {
    /// A vibrated scene: its bed is shaken, rested and its contact law collided.
    #[arg(default_value = "scenes/small_bed.toml")]
    pub scene: PathBuf,
    /// The reduced ladder and short runs (a few minutes).
    #[arg(long)]
    pub quick: bool,
    /// Length of each shaken run, cycles [default: 1, quick 0.05].
    #[arg(long, value_parser = positive, allow_negative_numbers = true)]
    pub cycles: Option<f64>,
    /// Shaken runs per setting.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: u64,
    /// Length of the resting-bed test, t0 [default: 1, quick 0.2].
    #[arg(long, value_parser = positive, allow_negative_numbers = true)]
    pub rest: Option<f64>,
    /// Directory for tradeoff.csv, tradeoff.md and pareto.svg.
    #[arg(long, default_value = "runs/tradeoff")]
    pub out: PathBuf,
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
}

#[derive(Debug, Args)]
pub struct BenchVsLammpsArgs {
    /// Scene whose bed both codes step.
    #[arg(default_value = "scenes/bnp_7601.toml")]
    pub scene: PathBuf,
    /// Steps timed.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Only the agreement: no timed runs.
    #[arg(long)]
    pub agreement_only: bool,
    /// Lengths (steps) of the identical runs whose states and contact forces are compared.
    #[arg(long, value_delimiter = ',', default_values_t = [1u64, 10, 100, 1000])]
    pub short_steps: Vec<u64>,
    /// Override a scene key of both codes' scene, e.g. --set wall.gamma_t=0 (repeatable).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
    /// Alternating repeats; the best of each is reported.
    #[arg(long, default_value_t = 2)]
    pub repeats: usize,
}

#[derive(Debug, Args)]
pub struct BenchScalingArgs {
    /// Where the table (scaling.md) and the plot (scaling.svg) go.
    #[arg(long, default_value = "runs/scaling")]
    pub out: PathBuf,
    /// The folder holding small_bed.toml, bnp_7601.toml and scaling/bed_30k.toml.
    #[arg(long, default_value = "scenes")]
    pub scenes: PathBuf,
    /// Rounds over every bed and configuration; the fastest of each is reported.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..))]
    pub repeats: u64,
}

#[derive(Debug, Args)]
pub struct BenchAnalysisArgs {
    /// The snapshot, as for `bnp analyze`.
    #[arg(required = true, num_args = 1..=2)]
    pub files: Vec<PathBuf>,
    /// Repeats; the fastest is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Scene whose bed is stepped.
    #[arg(default_value = "scenes/bnp_7601.toml")]
    pub scene: PathBuf,
    /// Steps to time.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    pub overrides: Vec<String>,
}

impl RunArgs {
    /// The scene keys the shorthand flags set (applied after `--set`, so they win).
    pub fn option_keys(&self) -> Vec<String> {
        let mut all = Vec::new();
        if let Some(c) = self.cycles {
            all.push(format!("run.cycles={c:e}"));
        }
        if let Some(d) = self.duration {
            all.push(format!("run.duration={d:e}"));
        }
        if let Some(dt) = self.dt {
            all.push(format!("run.dt={dt:e}"));
        }
        if self.unsafe_dt {
            all.push("run.unsafe_dt=true".into());
        }
        if let Some(every) = self.checkpoint_every {
            all.push(format!("run.checkpoint_every={every:e}"));
        }
        all
    }
}

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// LAMMPS input deck (in.bnp) and data file (data.bnp): gran/hooke/history, wall/gran, wiggle.
    Lammps(ExportArgs),
    /// A run's contact stream as LAMMPS dumps: `bnp export contacts RUN --lammps`.
    Contacts(ExportContactsArgs),
}

#[derive(Debug, Args)]
pub struct ExportContactsArgs {
    /// Run directory with a contact stream (run.contacts_every).
    pub run: PathBuf,
    /// Write LAMMPS `dump custom` (particles.dump) and `dump local` (contacts.dump) files.
    #[arg(long, required = true)]
    pub lammps: bool,
    /// Every K-th frame.
    #[arg(long, default_value_t = 1, value_parser = at_least_one)]
    pub every: usize,
    /// New directory for the dumps [default: RUN/lammps_contacts].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Directory for in.bnp and data.bnp [default: lammps/<scene name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// The directory an exported deck ran in (series.csv, particles_*.dump, contacts_*.dump, scene.toml).
    Lammps(ImportArgs),
}

#[derive(Debug, Args)]
pub struct ImportArgs {
    /// Directory LAMMPS ran the exported deck in.
    pub dir: PathBuf,
    /// New bnp run directory.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Run directories; each is compared with the first.
    #[arg(required = true, num_args = 2..)]
    pub runs: Vec<PathBuf>,
    /// Write compare.md and the overlay plots here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Another code's name for a series column, THEIRS=OURS, e.g. --column zlarge=large_z
    /// (repeatable; applies to every run after the first).
    #[arg(long = "column", value_name = "THEIRS=OURS")]
    pub columns: Vec<String>,
}
