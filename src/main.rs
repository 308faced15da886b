//! The `bnp` binary: parses the command line and calls the library.

mod cli;
mod progress;

use anyhow::Context;
use bnp::run::run_scene;
use bnp::scene::load_scene;
use bnp_analysis::read::{read_snapshot, Format};

use bnp_analysis::timeline::Part;
use clap::Parser;
use cli::{
    AnalyzeArgs, BenchAnalysisArgs, BenchArgs, BenchCommand, BenchInRunArgs, BenchScalingArgs,
    BenchStabilityArgs, BenchTradeoffArgs, BenchViewArgs, BenchVsLammpsArgs, Cli, Command,
    CompareArgs, DiffArgs, ExportArgs, ExportCommand, ExportContactsArgs, FormatArg, ImportArgs,
    ImportCommand, MetricsArgs, PlotArgs, PrepareArgs, RenderArgs, RunArgs, SweepArgs,
    SweepCommand, ViewArgs,
};
use progress::ProgressBarObserver;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Has glibc's allocator give every buffer above 128 kB back to the system when it is freed.
///
/// By default glibc raises that threshold to the largest buffer freed so far, so after the
/// first pair refresh the next lists come from the heap and the old ones' pages stay resident:
/// at 120k spheres the stepping then held 15% more than it uses. Buffers this large are the
/// per-particle and per-pair arrays, made at a refresh or a recorded step, never every step.
fn return_large_buffers_on_free() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`bnp analyze ... | head`), as other Unix tools do, instead
    // of panicking in println!.
    // SAFETY: restoring the default disposition of SIGPIPE, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    return_large_buffers_on_free();
    match dispatch(Cli::parse()) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {}", describe(&error));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, skipping a cause whose text the message already holds.
fn describe(error: &anyhow::Error) -> String {
    let mut text = error.to_string();
    for cause in error.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text = format!("{text}: {cause}");
        }
    }
    text
}

fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Prepare(args) => prepare(args),
        Command::Bench {
            which: BenchCommand::Dem(args),
        } => bench(args),
        Command::Bench {
            which: BenchCommand::Analysis(args),
        } => bench_analysis(args),
        Command::Bench {
            which: BenchCommand::Mesh(args),
        } => {
            let report = bnp::bench::mesh::bench_mesh(
                &args.packing,
                args.around,
                args.along,
                args.steps,
                args.pairs.max(1),
            )
            .map_err(anyhow::Error::msg)?;
            println!("{report}");
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            which: BenchCommand::InRun(args),
        } => bench_in_run(args),
        Command::Bench {
            which: BenchCommand::Bodies(args),
        } => {
            let report =
                bnp::bench::bodies::bench_bodies(&args.scene, args.steps, args.rounds.max(1))
                    .map_err(anyhow::Error::msg)?;
            println!("{report}");
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            which: BenchCommand::View(args),
        } => bench_view(args),
        Command::Bench {
            which: BenchCommand::VsLammps(args),
        } => bench_vs_lammps(args),
        Command::Bench {
            which: BenchCommand::Scaling(args),
        } => bench_scaling(args),
        Command::Bench {
            which: BenchCommand::Tradeoff(args),
        } => bench_tradeoff(args),
        Command::Bench {
            which: BenchCommand::Stability(args),
        } => bench_stability(args),
        Command::Analyze(args) => analyze_snapshot(args),
        Command::Plot(args) => plot(args),
        Command::Metrics(args) => metrics(args),
        Command::View(args) => view(args),
        Command::Render(args) => render(args),
        Command::Sweep(args) => sweep(args),
        Command::Import {
            from: ImportCommand::Lammps(args),
        } => import_lammps(args),
        Command::Compare(args) => compare(args),
        Command::Diff(args) => diff_states(args),
        Command::Export {
            to: ExportCommand::Lammps(args),
        } => export_lammps(args),
        Command::Export {
            to: ExportCommand::Contacts(args),
        } => export_contacts(args),
    }
}

fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let request = bnp::run::RunRequest {
        scene: args.scene.clone(),
        resume: args.resume.clone(),
        overrides: args.overrides.clone(),
        option_keys: args.option_keys(),
        cycles_given: args.cycles.is_some(),
        duration_given: args.duration.is_some(),
        out: args.out.clone(),
        overwrite: args.overwrite,
    };
    let (loaded, options) = request.resolve()?;
    let stop = stop_flag()?;
    let mut observer = ProgressBarObserver::new(
        loaded.total_steps(),
        loaded.scene.counts_cycles(),
        args.quiet,
    );
    // The view's server outlives the run: the page shows the end until Ctrl-C.
    let (summary, view_server) = if args.view {
        let serve = (args.serve.bind, args.serve.port);
        let on_url = |server: &bnp::view::ViewServer| announce(server);
        let (summary, server) = bnp::view::run_with_live_view(
            &loaded,
            &options,
            serve,
            args.paused,
            stop.clone(),
            &mut observer,
            on_url,
        )?;
        (summary, Some(server))
    } else {
        (run_scene(&loaded, &options, &stop, &mut observer)?, None)
    };
    let dir = bnp::output::RunDirectory::open(&summary.out);
    let plots = bnp::post::plot::plot_run_directory(&dir, &dir.plots_dir(), None)?;
    let state = if summary.stopped_early {
        "stopped early (Ctrl-C)"
    } else {
        "finished"
    };
    println!(
        "run {state}: {} steps, t = {:.4} t0, {:.1} s wall; outputs in {}, {} plots in {}",
        summary.steps,
        summary.time,
        summary.wall_seconds,
        summary.out.display(),
        plots.len(),
        dir.plots_dir().display()
    );
    if summary.guard_events > 0 {
        eprintln!(
            "warning: {} guard events (run.on_guard = \"warn\"): see {}",
            summary.guard_events,
            bnp::output::RunDirectory::open(&summary.out)
                .events_csv()
                .display()
        );
    }
    if let (Some(server), false) = (&view_server, summary.stopped_early) {
        eprintln!(
            "view: the run has ended; {} shows its last state until Ctrl-C",
            server.url
        );
        wait_for(&stop);
    }
    Ok(if summary.stopped_early {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// Prints the view's URL first (the one to open), and beyond loopback the one to share.
fn announce(server: &bnp::view::ViewServer) {
    println!("{}", server.url);
    if let Some(watch) = &server.watch_url {
        eprintln!("view: the URL above, with its token, shows the controls; share {watch} to let others watch without them");
    }
}

/// Blocks until Ctrl-C.
fn wait_for(stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// Installs the Ctrl-C handler: it sets the returned flag.
fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let handler_flag = stop.clone();
    ctrlc::set_handler(move || handler_flag.store(true, Ordering::Relaxed))
        .context("cannot install the Ctrl-C handler")?;
    Ok(stop)
}

fn view(args: ViewArgs) -> anyhow::Result<ExitCode> {
    let hub = bnp::view::replay_hub(&args.run).map_err(anyhow::Error::msg)?;
    let stop = stop_flag()?;
    let server = bnp::view::ViewServer::start(args.serve.bind, args.serve.port, hub)
        .map_err(anyhow::Error::msg)?;
    announce(&server);
    eprintln!("view: replaying {} until Ctrl-C", args.run.display());
    wait_for(&stop);
    Ok(ExitCode::SUCCESS)
}

fn render(args: RenderArgs) -> anyhow::Result<ExitCode> {
    let options = bnp::view::render::RenderOptions {
        every: args.every as usize,
        projection: args.view,
        size: args.size,
        chains: args.chains,
        gif: args.gif,
    };
    let written = bnp::view::render::render_run(&args.run, &args.out, &options)
        .map_err(anyhow::Error::msg)?;
    println!("{} pictures in {}", written.len(), args.out.display());
    Ok(ExitCode::SUCCESS)
}

fn prepare(args: PrepareArgs) -> anyhow::Result<ExitCode> {
    let compact = (args.compact_amplitude > 0.0).then(|| bnp::prepare::CompactParams {
        amplitude: args.compact_amplitude,
        frequency: args.compact_frequency,
        ..Default::default()
    });
    let settle = bnp::prepare::SettleParams {
        kinetic_energy_per_particle: args.kinetic_energy,
        max_time: args.max_time,
    };
    // No estimate before a refusal to replace the packing (prepare_file makes it).
    let refused = args.out.exists() && !args.overwrite;
    if !args.quiet && !refused {
        let scene = bnp::scene::read_scene(&args.scene.scene, &args.scene.overrides)?;
        let estimate = bnp::prepare::PrepareEstimate::of(&scene, compact.as_ref(), &settle);
        if !scene.boundary.is_empty() && compact.is_some() {
            eprintln!("note: compaction shakes the paper's container; this [[boundary]] scene's bed is relaxed only");
        }
        eprintln!(
            "preparing {} particles: about {} of memory, at most {:.0} min on one core (to the time limits)",
            estimate.particles,
            bnp::run::resources::human_bytes(estimate.bytes),
            estimate.max_seconds / 60.0
        );
    }
    let (spinner, mut update) = progress::prepare_spinner(args.quiet);
    let how = bnp::prepare::PrepareParams {
        seed: args.seed,
        compact,
        settle,
        layout: args.layout,
    };
    let bed = bnp::prepare::prepare_file(
        &args.scene.scene,
        &args.scene.overrides,
        &args.out,
        args.overwrite,
        &how,
        &mut update,
    )?;
    spinner.finish_and_clear();
    let relaxed = bed.is_relaxed(&settle);
    println!(
        "wrote {} particles to {}: vibrated {:.1} t0, relaxed {:.1} t0, kinetic energy per particle {:.2e}, bed height {:.2} d0, {}coordination {:.2}",
        bed.particles.len(),
        args.out.display(),
        bed.vibration_time,
        bed.time,
        bed.kinetic_energy_per_particle,
        bed.bed_height,
        bed.packing_fraction
            .map_or(String::new(), |f| format!("packing fraction {f:.3}, ")),
        bed.coordination
    );
    println!(
        "add to the scene:\n[packing]\nfile = \"{}\"",
        bnp::prepare::packing_path_for(&args.scene.scene, &args.out).display()
    );
    if !relaxed {
        eprintln!(
            "warning: --max-time {} t0 ended the relaxation at a kinetic energy per particle of {:.2e}, above the target {:.2e}: the bed is not at rest ({} says relaxed = false); raise --max-time, or pass --allow-unrelaxed to accept it",
            args.max_time,
            bed.kinetic_energy_per_particle,
            args.kinetic_energy,
            bnp::prepare::prepare_record_path(&args.out).display()
        );
        if !args.allow_unrelaxed {
            return Ok(ExitCode::from(3));
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_scene(&args.scene, &args.overrides)?;
    println!("{}", bnp::bench::dem::bench_dem(&loaded, args.steps));
    Ok(ExitCode::SUCCESS)
}

fn bench_view(args: BenchViewArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_scene(&args.scene, &args.overrides)?;
    println!(
        "{}",
        bnp::bench::view::bench_view(&loaded, args.steps, args.repeats)?
    );
    Ok(ExitCode::SUCCESS)
}

fn bench_in_run(args: BenchInRunArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_scene(&args.scene, &args.overrides)?;
    let report =
        bnp::bench::in_run::bench_in_run(&loaded, args.steps, args.stream_every, args.repeats)?;
    println!("{report}");
    Ok(ExitCode::SUCCESS)
}

fn analyze_snapshot(args: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    use bnp::post::analyze::{analysis_json, analyze_state, is_run_directory, AnalyzeOptions};
    let options = AnalyzeOptions {
        format: args.format.map(|f| match f {
            FormatArg::Bnp => Format::Bnp,
            FormatArg::Lammps => Format::Lammps,
        }),
        at: args.at,
        lammps_columns: args.lammps_columns.clone(),
        step: args.step,
        passes: args.passes,
        elongation: args.elongation,
        pdf_bin: args.pdf_bin,
        correlation_bin: args.correlation_bin,
        correlation_range: args.correlation_range,
    };
    if let (Some(run), Some(every)) = (is_run_directory(&args.files), args.every) {
        let parts = if args.analyses.is_empty() {
            Part::ALL.to_vec()
        } else {
            args.analyses
                .iter()
                .map(|name| Part::parse(name).map_err(|e| anyhow::anyhow!("--analyses: {e}")))
                .collect::<anyhow::Result<_>>()?
        };
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| run.join("stream_analysis"));
        let done = bnp::post::stream::analyze_stream(run, every, &parts, &options.params(), &out)?;
        println!(
            "{} rows from {} frames of the contact stream: {}",
            done.rows,
            done.frames,
            done.out.join("analysis.csv").display()
        );
        if done.lost_bytes > 0 {
            eprintln!(
                "warning: the stream ends with {} bytes of a frame cut off (a killed run?); it was not analysed",
                done.lost_bytes
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    if args.every.is_some() && is_run_directory(&args.files).is_none() {
        anyhow::bail!(
            "--at and --every read a run directory's contact stream; give the run directory"
        );
    }
    let state = analyze_state(&args.files, &options).map_err(anyhow::Error::msg)?;
    if let Some(out) = &args.out {
        state.analysis.write_tables(out)?;
    }
    if args.json {
        let json = analysis_json(&state, &args.files, &options);
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        println!("{}", state.analysis.summary());
    }
    Ok(ExitCode::SUCCESS)
}

fn bench_analysis(args: BenchAnalysisArgs) -> anyhow::Result<ExitCode> {
    let format = Format::detect(&args.files[0])?;
    let snapshot = read_snapshot(
        &args.files,
        format,
        bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS,
        None,
    )?;
    println!(
        "{}",
        bnp::bench::analysis::bench_analysis(&snapshot, args.repeats.max(1))
    );
    Ok(ExitCode::SUCCESS)
}

fn sweep(args: SweepArgs) -> anyhow::Result<ExitCode> {
    use bnp::sweep::{CaseState, Sweep, SweepOptions};
    if let Some(SweepCommand::Collect(c)) = &args.command {
        let summary = bnp::sweep::collect_sweep(&c.dir)?;
        println!(
            "wrote {} ({} cases)",
            c.dir.join("summary.csv").display(),
            summary.rows.len()
        );
        if let (Some(x), Some(y)) = (&c.x, &c.y) {
            match bnp::sweep::plot_sweep(&c.dir, &summary, x, y)? {
                Some(path) => println!("wrote {}", path.display()),
                None => eprintln!(
                    "warning: no case has a value of {y} (`bnp metrics CASE` says why): no plot written"
                ),
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    let file = args
        .file
        .as_ref()
        .expect("clap requires FILE without a subcommand");
    let sweep = Sweep::read(file, args.yes)?;
    for warning in &sweep.warnings {
        eprintln!("{warning}");
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("sweeps").join(&sweep.name));
    let mut options = SweepOptions::new(out.clone(), args.jobs);
    if let Some(threads) = args.threads {
        options.threads_per_case = threads;
    }
    if args.slurm {
        let script = bnp::sweep::write_slurm_script(&sweep, &out, &std::env::current_exe()?)?;
        println!(
            "wrote {} ({} tasks); submit it with sbatch {}",
            script.display(),
            sweep.cases.len(),
            script.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let stop = stop_flag()?;
    if let Some(k) = args.case {
        let case = sweep.cases.get(k).with_context(|| {
            format!(
                "--case {k}: the sweep has cases 0 to {}",
                sweep.cases.len().saturating_sub(1)
            )
        })?;
        bnp::sweep::keep_sweep_file(&sweep, &out)?;
        let mut observer = ProgressBarObserver::new(1, false, args.quiet);
        let (status, skipped) = bnp::sweep::run_case(
            &sweep,
            case,
            &options,
            &stop,
            &mut observer,
            &Default::default(),
        )?;
        println!("case {}: {}", case.name, status.describe(skipped));
        return Ok(match status.state {
            CaseState::Finished => ExitCode::SUCCESS,
            CaseState::Stopped => ExitCode::from(130),
            CaseState::Failed => {
                eprintln!("error: {}", status.error.unwrap_or_default());
                ExitCode::FAILURE
            }
        });
    }
    let bar = progress::SweepBar::new(sweep.cases.len(), args.quiet);
    let report = bnp::sweep::run_sweep(&sweep, &options, &stop, &bar)?;
    bar.finish();
    println!(
        "sweep {}: {} cases finished, {} skipped (finished before), {} failed, {} stopped, in {:.0} s with {} jobs; outputs in {}",
        sweep.name,
        report.finished,
        report.skipped,
        report.failed,
        report.stopped,
        report.wall_seconds,
        options.jobs,
        out.display()
    );
    Ok(if report.failed > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn metrics(args: MetricsArgs) -> anyhow::Result<ExitCode> {
    let dir = bnp::output::RunDirectory::open(&args.run);
    let metrics = bnp::post::metrics::metrics_of_run(&dir, args.fraction)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&metrics)?);
    } else {
        for (name, value) in metrics.cells() {
            println!("{name:24} {}", if value.is_empty() { "-" } else { &value });
        }
        for note in &metrics.notes {
            println!("note: {note}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn plot(args: PlotArgs) -> anyhow::Result<ExitCode> {
    let out = args.out.clone().unwrap_or_else(|| {
        if args.runs.len() == 1 {
            bnp::output::RunDirectory::open(&args.runs[0]).plots_dir()
        } else {
            PathBuf::from("plots")
        }
    });
    let written = if let [run] = &args.runs[..] {
        bnp::post::plot::plot_run_directory(
            &bnp::output::RunDirectory::open(run),
            &out,
            args.cycle,
        )?
    } else {
        let runs = args
            .runs
            .iter()
            .map(|r| bnp::output::RunDirectory::open(r).read_series())
            .collect::<Result<Vec<_>, _>>()?;
        // The first run's scene names the columns (runs plotted together share a scene).
        let names =
            bnp::post::plot::SeriesNames::of_run(&bnp::output::RunDirectory::open(&args.runs[0]));
        bnp::post::plot::plot_runs(&runs, &out, args.cycle, &names)?
    };
    for path in written {
        println!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn export_contacts(args: ExportContactsArgs) -> anyhow::Result<ExitCode> {
    let out = args.out.unwrap_or_else(|| args.run.join("lammps_contacts"));
    let frames = bnp::post::stream::export_stream_lammps(&args.run, args.every, &out)?;
    println!(
        "wrote {frames} frames to {} and {}",
        out.join("particles.dump").display(),
        out.join("contacts.dump").display()
    );
    Ok(ExitCode::SUCCESS)
}

fn export_lammps(args: ExportArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_scene(&args.scene.scene, &args.scene.overrides)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("lammps").join(&loaded.scene.name));
    let deck = bnp::lammps::deck::export_lammps(&loaded, &out)?;
    for warning in &deck.warnings {
        eprintln!("warning: {warning}");
    }
    println!(
        "wrote {} and {}; run: cd {} && lmp -in in.bnp",
        deck.input.display(),
        deck.data.display(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn import_lammps(args: ImportArgs) -> anyhow::Result<ExitCode> {
    let stems = bnp::lammps::import::import_lammps(&args.dir, &args.out)?;
    println!(
        "imported {} into {} ({} snapshots)",
        args.dir.display(),
        args.out.display(),
        stems.len()
    );
    Ok(ExitCode::SUCCESS)
}

fn compare(args: CompareArgs) -> anyhow::Result<ExitCode> {
    let report = bnp::post::compare::compare_runs(&args.runs, &args.columns, args.out.as_deref())?;
    if let Some(out) = &args.out {
        std::fs::write(out.join("compare.md"), &report)?;
    }
    println!("{report}");
    Ok(ExitCode::SUCCESS)
}

fn diff_states(args: DiffArgs) -> anyhow::Result<ExitCode> {
    use bnp::post::diff::{read_side, DiffOptions, SideRequest};
    if let Some(plot) = args.plot.as_ref().filter(|p| p.exists()) {
        anyhow::bail!(
            "--plot {}: the file exists; give a new file name (nothing is written over)",
            plot.display()
        );
    }
    let options = DiffOptions {
        at: args.at,
        lammps_columns: args.lammps_columns.clone(),
    };
    let side = |path: &PathBuf, contacts: &Option<PathBuf>| {
        read_side(
            &SideRequest {
                path: path.clone(),
                contacts: contacts.clone(),
            },
            &options,
        )
        .map_err(anyhow::Error::msg)
    };
    let (a, what_a) = side(&args.a, &args.contacts_a)?;
    let (b, what_b) = side(&args.b, &args.contacts_b)?;
    let found = bnp_analysis::diff::diff(&a, &b, args.worst);
    if let Some(plot) = &args.plot {
        bnp_analysis::plot::write_diff_histograms(&found, plot)?;
    }
    if args.json {
        let json = serde_json::json!({ "a": what_a, "b": what_b, "diff": found });
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        print!("A: {what_a}\nB: {what_b}\n{}", found.text());
    }
    Ok(ExitCode::SUCCESS)
}

fn bench_vs_lammps(args: BenchVsLammpsArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_scene(&args.scene, &args.overrides)?;
    let report = bnp::lammps::vs_lammps::bench_vs_lammps(
        &loaded,
        (!args.agreement_only).then_some(args.steps),
        &args.short_steps,
        args.repeats.max(1),
    )
    .map_err(anyhow::Error::msg)?;
    println!("{report}");
    Ok(ExitCode::SUCCESS)
}

fn bench_scaling(args: BenchScalingArgs) -> anyhow::Result<ExitCode> {
    use bnp::bench::scaling::{beds, bench_scaling, plot, to_markdown};
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let beds = beds(&args.scenes).map_err(anyhow::Error::msg)?;
    let work = args.out.join("beds");
    let rows = bench_scaling(&beds, &work, args.repeats as usize, &mut |line| {
        eprintln!("{line}")
    })
    .map_err(anyhow::Error::msg)?;
    let table = to_markdown(&rows);
    std::fs::write(args.out.join("scaling.md"), &table)?;
    plot(&rows, &args.out.join("scaling.svg")).map_err(anyhow::Error::msg)?;
    println!("{table}");
    println!("table and plot in {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

fn bench_tradeoff(args: BenchTradeoffArgs) -> anyhow::Result<ExitCode> {
    use bnp::bench::tradeoff::{bench_tradeoff, to_csv, to_markdown, TradeoffOptions};
    let loaded = load_scene(&args.scene, &args.overrides)?;
    anyhow::ensure!(
        loaded.scene.vibration.is_some(),
        "scene {}: the trade-off bench shakes the bed; give a scene with a [vibration] table",
        args.scene.display()
    );
    let options = TradeoffOptions {
        cycles: args.cycles.unwrap_or(if args.quick { 0.05 } else { 1.0 }),
        seeds: args.seeds,
        rest_time: args.rest.unwrap_or(if args.quick { 0.2 } else { 1.0 }),
        quick: args.quick,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    eprintln!(
        "trade-off on {} ({} particles): {} cycles x {} seeds per setting, resting bed {} t0",
        args.scene.display(),
        loaded.particles.len(),
        options.cycles,
        options.seeds,
        options.rest_time
    );
    let rows = bench_tradeoff(&loaded, &options, &mut |row| {
        eprintln!(
            "{:<22} {:>9.3} s/cycle  e {:+.2e}  t_c {:+.2e}  base force {:+.2e}  coordination {:.3}  COM {:.3} d0  rise {:+.3} d0  PDF {:.3}  stopped {}",
            row.label,
            row.seconds_per_cycle,
            row.restitution_error,
            row.contact_time_error,
            row.base_force_error,
            row.coordination_error,
            row.com_error,
            row.rise_error,
            row.pdf_distance,
            row.stopped
        )
    });
    let write = |name: &str, text: String| -> anyhow::Result<()> {
        let path = args.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    write("tradeoff.csv", to_csv(&rows))?;
    let markdown = to_markdown(&rows);
    write("tradeoff.md", markdown.clone())?;
    bnp::bench::tradeoff::plot_pareto(&rows, &args.out.join("pareto.svg"))?;
    println!("{markdown}");
    println!(
        "wrote {}/tradeoff.csv, tradeoff.md, pareto.svg",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn bench_stability(args: BenchStabilityArgs) -> anyhow::Result<ExitCode> {
    let started = std::time::Instant::now();
    let outcomes = bnp::bench::stability::bench_stability();
    let markdown = bnp::bench::stability::to_markdown(&outcomes);
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&args.out, &markdown)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    let summary_end = markdown.find("\n\n").unwrap_or(markdown.len());
    println!("{}", &markdown[..summary_end]);
    println!(
        "{} cells in {:.0} s; the full table is in {}",
        outcomes.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
