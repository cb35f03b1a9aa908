//! The `foamflow` command line: the commands and their flags, the progress bar, the printing of
//! reports and errors, and the exit codes. The work is done by the library's [`foamflow::run`].
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use foamflow::check::{Options as CheckOptions, Thresholds};
use foamflow::flow::IterationRecord;
use foamflow::output;
use foamflow::run::resume::{Resumed, Resumption, Settled};
use foamflow::run::{self, Embedded, Iterated, Observer, Outcome, RecordTo, RelaxSummary, Run, Stop, relax};
use foamflow::scene::{self, Topic};
use foamflow::study;
use foamflow::sweep::{self, local};
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exact quasistatic 2D foam simulation: films as circular arcs, Newton on the KKT system.
#[derive(Parser, Debug)]
#[command(name = "foamflow", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate the scene's foam, relax it to equilibrium and report energy, pressures,
    /// residuals and timings.
    Relax {
        /// Scene file (TOML, see schemas/scene.schema.json); the embedded default scene (the
        /// paper's channel without obstacle) when absent.
        scene: Option<PathBuf>,
        /// Print the report as one JSON object on stdout (and nothing else there).
        #[arg(long)]
        json: bool,
        /// Also record the relaxed foam in this MCAP file (`/run`, and `/frame`, `/solver`,
        /// `/events` at iteration 0, as the scene's `[recording]` chooses). Default: no recording.
        #[arg(short, long, value_name = "FILE.mcap")]
        output: Option<PathBuf>,
        /// Overwrite the recording if it exists.
        #[arg(long, requires = "output")]
        force: bool,
        /// Check the recording afterwards (`foamflow check`); fail if it falls short.
        #[arg(long, requires = "output")]
        check: bool,
    },
    /// Generate the scene's foam, relax it and write it as a Surface Evolver datafile (each film
    /// as straight segments through its arc; walls as constraints; periodicity as the torus
    /// model).
    ExportEvolver {
        /// Scene file (TOML); the embedded default scene when absent.
        scene: Option<PathBuf>,
        /// Datafile to write; default: the scene file's name with the extension `.fe` in the
        /// current directory (`default.fe` for the embedded default scene).
        #[arg(short, long, value_name = "FILE.fe")]
        output: Option<PathBuf>,
        /// Straight segments per film (their interior vertices lie on the exact arc).
        #[arg(long, value_name = "K", default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=10_000))]
        segments: u32,
        /// Overwrite the datafile if it exists.
        #[arg(long)]
        force: bool,
    },
    /// Flow around an obstacle: generate and relax the scene's foam, grow its obstacle, then push
    /// the foam past it iteration by iteration and report the averaged forces with error bars.
    Run {
        /// Scene file (TOML); the embedded `scenes/circle.toml` (the paper's set-up: 725 bubbles,
        /// a circle of 10 bubble areas, 1500 iterations) when absent.
        scene: Option<PathBuf>,
        /// Print the report as one JSON object on stdout (and nothing else there).
        #[arg(long)]
        json: bool,
        /// Run N iterations instead of the scene's `run.iterations`.
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
        iterations: Option<u64>,
        /// No progress bar on stderr.
        #[arg(long)]
        quiet: bool,
        /// The recording (MCAP); default: the scene file's name with the extension `.mcap` in the
        /// current directory (`circle.mcap` for the embedded scene). It is written as the run
        /// goes, at this name: a killed run leaves it readable up to its last complete chunk.
        #[arg(short, long, value_name = "FILE.mcap")]
        output: Option<PathBuf>,
        /// Overwrite the recording if it exists.
        #[arg(long)]
        force: bool,
        /// Record nothing.
        #[arg(long, conflicts_with_all = ["output", "force", "check"])]
        no_record: bool,
        /// Check the recording after the run (`foamflow check`); fail if it falls short.
        #[arg(long)]
        check: bool,
    },
    /// Continue a recorded run that stopped (interrupted, killed, failed) from its last
    /// checkpoint: the file then holds the same messages as an uninterrupted run. The new file is
    /// written beside it and renamed over it once it holds everything the old one did.
    Resume {
        /// The recording of `foamflow run`.
        file: PathBuf,
        /// Run to N iterations in all instead of the recorded run's number (N may extend a
        /// complete run).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
        iterations: Option<u64>,
        /// Print the report as one JSON object on stdout (and nothing else there).
        #[arg(long)]
        json: bool,
        /// No progress bar on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// Verify a recording from its geometry alone, independently of the solver: Plateau's angles,
    /// Laplace's law, bubble and total areas, energy, forces on the obstacle, momentum balance,
    /// topology, finite numbers (docs/check.md). Exit status 0: all holds; 1: something falls
    /// short (printed: check, iteration, element, value, threshold); 2: the file cannot be read.
    Check {
        /// The recording (MCAP) of `foamflow run` or `foamflow relax -o`.
        file: PathBuf,
        /// Print the report as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Check every K-th recorded frame (the last frame is always checked).
        #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        every: u64,
        #[command(flatten)]
        thresholds: ThresholdArgs,
    },
    /// Print the JSON schema of scene files (the content of schemas/scene.schema.json).
    Schema,
    /// Run a sweep: many runs of a base scene with keys varied (docs/sweeps.md), N at a time,
    /// each recorded to DIR/CASE.mcap; running it again skips complete runs, resumes interrupted
    /// ones and reruns failed ones only with --retry-failed; --slurm submits them as Slurm job
    /// arrays instead. `sweep status`, `sweep collect` and `sweep schema` show its state, collect
    /// its table and print the sweep file schema.
    Sweep(SweepArgs),
    /// Error against run time (docs/accuracy.md): the scene's equilibrium at a ladder of solver
    /// tolerances beside the Surface Evolver's at 1, 2, 4, 8 segments per film, then the mean
    /// forces for ladders of run.area_step, topology.t1_length, the number of foams, the bubble
    /// count and the averaging length; writes DIR/study.json, study.csv, study.md and the work-precision
    /// diagrams equilibrium.png and physics.png.
    Study {
        /// Scene file (TOML); the embedded `scenes/circle.toml` when absent.
        scene: Option<PathBuf>,
        /// The reduced ladder (three settings per knob, up to four foams): well under a minute on
        /// scenes/small-flow.toml.
        #[arg(long)]
        quick: bool,
        /// Run every flow for N iterations instead of the scene's run.iterations (run.transient
        /// scaled with it; the area-step ladder scales both again).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(3..))]
        iterations: Option<u64>,
        /// Print the report (the content of study.json) on stdout, and nothing else there.
        #[arg(long)]
        json: bool,
        /// The study folder; default: `study-` and the scene file's name, in the current directory.
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
        /// Overwrite the study files in the folder if they exist.
        #[arg(long)]
        force: bool,
        /// Run nothing: write part 2's runs as one sweep file, DIR/physics.toml, to run with
        /// `foamflow sweep` (with --jobs, or on a Slurm cluster with --slurm).
        #[arg(long, conflicts_with_all = ["from_sweep", "json"])]
        plan: bool,
        /// Take part 2's runs from the recordings of the sweep that --plan wrote (its runs'
        /// folder is beside it: DIR/physics for DIR/physics.toml); part 1 runs here.
        #[arg(long, value_name = "DIR/physics.toml")]
        from_sweep: Option<PathBuf>,
    },
    /// Measure speed: the default scene's relaxation from its Voronoi state, and one Newton step
    /// by stage for channels of the paper's bubble size with the given numbers of bubbles.
    Bench {
        /// Numbers of bubbles for the Newton-step timing (channel width 0.8, bubble area
        /// 0.8/725, length scaled to fit).
        #[arg(long, value_delimiter = ',', default_values_t = [725usize, 10_000, 100_000])]
        sizes: Vec<usize>,
        /// Repetitions of the relaxation and of each step (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Print the results as one JSON object.
        #[arg(long)]
        json: bool,
        /// Instead: prepare the paper's flow (embedded circle scene) scaled to N bubbles (channel
        /// and obstacle centre scaled by sqrt(N / 725)), run --iterations of it unrecorded, and
        /// print the preparation time, the time per iteration and the peak memory.
        #[arg(long, value_name = "N", conflicts_with_all = ["sizes", "repeats"])]
        scale: Option<usize>,
        /// Iterations of the --scale flow.
        #[arg(long, value_name = "K", default_value_t = 20, requires = "scale")]
        iterations: usize,
        /// Lloyd steps of the --scale foam (default: the paper's 2; rounder cells relax faster
        /// at 100,000 bubbles).
        #[arg(long, value_name = "K", requires = "scale")]
        lloyd_steps: Option<usize>,
        /// With --scale: run the same iterations from the same prepared foam in the Surface
        /// Evolver too (`evolver` on the PATH or $EVOLVER), and print its time per iteration
        /// beside foamflow's (docs/evolver.md says how its foam is modelled).
        #[arg(long, requires = "scale")]
        evolver: bool,
    },
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct SweepArgs {
    #[command(subcommand)]
    action: Option<SweepAction>,
    /// The sweep file (TOML, see schemas/sweep.schema.json).
    #[arg(required = true, value_name = "FILE.toml")]
    file: Option<PathBuf>,
    /// Runs at a time; default: the number of cores.
    #[arg(short, long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1024))]
    jobs: Option<u32>,
    /// The sweep folder; default: the sweep's name in the current directory.
    #[arg(short, long, value_name = "DIR")]
    output: Option<PathBuf>,
    /// Run the failed cases again (from scratch).
    #[arg(long)]
    retry_failed: bool,
    /// Submit the runs still to do as a Slurm job array (sbatch) instead of running them here,
    /// several if they exceed the cluster's MaxArraySize; prints the job ids, one a line. `sweep
    /// status` shows what Slurm says.
    #[arg(long, conflicts_with_all = ["jobs", "task"])]
    slurm: bool,
    /// The Slurm partition (with --slurm); default: the cluster's.
    #[arg(long, value_name = "P", requires = "slurm")]
    partition: Option<String>,
    /// The time limit of each run's task, in Slurm's format: `30` (minutes), `1:00:00`, `1-0` (with --slurm).
    #[arg(long, value_name = "T", requires = "slurm")]
    time: Option<String>,
    /// At most K tasks at a time (with --slurm; `--array=0-(n-1)%K`, and each array after the first
    /// waits for the one before).
    #[arg(long, value_name = "K", requires = "slurm", value_parser = clap::value_parser!(u32).range(1..))]
    throttle: Option<u32>,
    /// Run task I of the array that --slurm submitted into DIR, in the foreground: one case (what
    /// the batch script runs, with I = $SLURM_ARRAY_TASK_ID). The exit status is the run's.
    #[arg(long, value_name = "I", conflicts_with = "jobs")]
    task: Option<usize>,
}

#[derive(Subcommand, Debug)]
enum SweepAction {
    /// Each case's state (pending, running, done, interrupted, failed) and the counts.
    Status {
        /// The sweep file.
        #[arg(value_name = "FILE.toml")]
        file: PathBuf,
        /// The sweep folder; default: the sweep's name in the current directory.
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
        /// Print the status as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Read every run's recording and print one table: per run the means with blocked standard
    /// errors, per group of runs differing only in the seed the ensemble over foams.
    Collect {
        /// The sweep file.
        #[arg(value_name = "FILE.toml")]
        file: PathBuf,
        /// The sweep folder; default: the sweep's name in the current directory.
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
        /// The table as one JSON object.
        #[arg(long, conflicts_with = "csv")]
        json: bool,
        /// The table as CSV (a row per ensemble, then a row per run).
        #[arg(long)]
        csv: bool,
    },
    /// Print the JSON schema of sweep files (the content of schemas/sweep.schema.json).
    Schema,
}

/// The tolerances of `foamflow check` (docs/check.md says why each default holds).
#[derive(clap::Args, Debug, Clone, Copy)]
struct ThresholdArgs {
    /// Largest deviation from 120 degrees (free vertices) and 90 degrees (walls, obstacle), radians.
    #[arg(long, value_name = "RAD", default_value_t = Tol(Thresholds::default().angle))]
    angle_tol: Tol,
    /// Largest Laplace residual |gamma kappa - (p_left - p_right + K J)|, relative to gamma / d
    /// (d: the film's chord).
    #[arg(long, value_name = "REL", default_value_t = Tol(Thresholds::default().laplace))]
    laplace_tol: Tol,
    /// Largest relative area error against the target.
    #[arg(long, value_name = "REL", default_value_t = Tol(Thresholds::default().area))]
    area_tol: Tol,
    /// Largest relative difference from the recorded areas, and of the total area.
    #[arg(long, value_name = "REL", default_value_t = Tol(Thresholds::default().area_recorded))]
    recorded_area_tol: Tol,
    /// Largest relative difference from the recorded energy.
    #[arg(long, value_name = "REL", default_value_t = Tol(Thresholds::default().energy))]
    energy_tol: Tol,
    /// Largest difference from the recorded forces, relative to the force scale.
    #[arg(long, value_name = "REL", default_value_t = Tol(Thresholds::default().forces))]
    forces_tol: Tol,
    /// Largest momentum balance residual |width * J - drag|, in units of gamma.
    #[arg(long, value_name = "GAMMA", default_value_t = Tol(Thresholds::default().momentum))]
    momentum_tol: Tol,
    /// Largest distance of a boundary vertex from its boundary, relative to the channel length.
    #[arg(long, value_name = "REL", default_value_t = Tol(Thresholds::default().boundary))]
    boundary_tol: Tol,
}

impl ThresholdArgs {
    fn thresholds(self) -> Thresholds {
        Thresholds {
            angle: self.angle_tol.0,
            laplace: self.laplace_tol.0,
            area: self.area_tol.0,
            area_recorded: self.recorded_area_tol.0,
            energy: self.energy_tol.0,
            forces: self.forces_tol.0,
            momentum: self.momentum_tol.0,
            boundary: self.boundary_tol.0,
        }
    }
}

/// A tolerance on the command line: shown in `--help` as `1e-8`, not `0.00000001`.
#[derive(Clone, Copy, Debug)]
struct Tol(f64);

impl std::fmt::Display for Tol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:e}", self.0)
    }
}

impl std::str::FromStr for Tol {
    type Err = std::num::ParseFloatError;
    fn from_str(s: &str) -> Result<Tol, Self::Err> {
        s.parse().map(Tol)
    }
}

/// `foamflow check`: the report on stdout; exit 0 if everything holds, 1 if not, 2 if the file
/// cannot be read (the error on stderr).
fn check(file: &Path, json: bool, every: u64, thresholds: Thresholds) -> Result<ExitCode> {
    let options = CheckOptions { thresholds, every: usize::try_from(every).context("--every is too large")? };
    match foamflow::check::check_file(file, &options) {
        Ok(report) => {
            print_report(json, &report, |out| report.write_text(out))?;
            Ok(if report.pass { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        Err(e) => {
            print_error(&anyhow::Error::new(e));
            Ok(ExitCode::from(2))
        }
    }
}

/// `--check` after a recorded run: the check's report on stderr if it falls short, and an error.
fn check_after(path: &Path) -> Result<()> {
    let report = foamflow::check::check_file(path, &CheckOptions::default())
        .with_context(|| format!("cannot check the recording `{}`", path.display()))?;
    if report.pass {
        eprintln!("checked {}: every check holds ({} frames)", path.display(), report.frames_checked);
        return Ok(());
    }
    let mut err = std::io::stderr().lock();
    report.write_text(&mut err).context("cannot write the check's report")?;
    anyhow::bail!("the recording `{}` fails `foamflow check` (report above)", path.display())
}

/// Print a report on stdout: as one JSON object, or as text.
fn print_report<R: Serialize>(
    json: bool,
    report: &R,
    text: impl FnOnce(&mut std::io::StdoutLock<'static>) -> std::io::Result<()>,
) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut out, report).context("cannot write the report")?;
        writeln!(out).context("cannot write the report")?;
    } else {
        text(&mut out).context("cannot write the report")?;
    }
    out.flush().context("cannot write the report")
}

fn relax(scene_path: Option<PathBuf>, json: bool, output: Option<PathBuf>, force: bool, check: bool) -> Result<()> {
    if let Some(path) = &output {
        output::refuse_existing(path, force)?;
    }
    let source = run::load_scene(scene_path.as_deref(), Embedded::Default)?;
    let foam = relax::relax_scene(&source.scene, &source.name)?;
    let summary = RelaxSummary::of(&source, &foam)?;
    if let Some(path) = &output {
        relax::record(path, force, &source, &foam)?;
    }
    print_report(json, &summary, |out| summary.write_text(out))?;
    match &output {
        Some(path) if check => check_after(path),
        _ => Ok(()),
    }
}

fn export_evolver(scene_path: Option<PathBuf>, output: Option<PathBuf>, segments: u32, force: bool) -> Result<()> {
    let out = output.unwrap_or_else(|| output::default_name(scene_path.as_deref(), Embedded::Default.stem(), "fe"));
    // Refuse early, before the (possibly long) relaxation; checked again atomically when the
    // file is put in place.
    output::refuse_existing(&out, force)?;
    let source = run::load_scene(scene_path.as_deref(), Embedded::Default)?;
    let foam = relax::relax_scene(&source.scene, &source.name)?;
    let text = relax::evolver_datafile(&source, &foam.net, &foam.report, segments as usize)?;
    output::write_new(&out, text.as_bytes(), force)
        .with_context(|| format!("cannot write the Evolver datafile `{}`", out.display()))?;
    println!(
        "wrote {}: {} bubbles, {} films, {segments} segments per film (foamflow energy {:.12e}, relaxed in {:.3} s)",
        out.display(),
        foam.net.bubbles.len(),
        foam.net.films.len(),
        foam.report.energy,
        foam.relaxation_seconds
    );
    Ok(())
}

/// How `foamflow study` runs: its flags other than the scene and the folder.
struct StudyHow {
    quick: bool,
    iterations: Option<u64>,
    json: bool,
    force: bool,
    plan: bool,
    from_sweep: Option<PathBuf>,
}

/// `foamflow study`: the ladders, the files, the report (or, with `--plan`, part 2's sweep file).
fn run_study(scene_path: Option<PathBuf>, output: Option<PathBuf>, how: StudyHow) -> Result<ExitCode> {
    let StudyHow { quick, iterations, json, force, plan: plan_only, from_sweep } = how;
    let dir = output.unwrap_or_else(|| {
        let stem = scene_path.as_deref().and_then(Path::file_stem).map(|s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("study-{}", stem.as_deref().unwrap_or(Embedded::Flow.stem())))
    });
    let mut source = run::load_scene(scene_path.as_deref(), Embedded::Flow)?;
    if let Some(n) = iterations {
        source = study::with_iterations(&source, usize::try_from(n).context("--iterations is too large")?)?;
    }
    let plan = if quick { study::Plan::quick() } else { study::Plan::full() };
    if plan_only {
        // The command that reads the sweep back: this one, with --from-sweep for --plan.
        let mut again = vec!["foamflow study".to_string()];
        again.extend(scene_path.iter().map(|p| p.display().to_string()));
        again.extend(quick.then(|| "--quick".to_string()));
        again.extend(iterations.map(|n| format!("--iterations {n}")));
        let planned = study::sweep::write_plan(&source, &plan, &dir, &again.join(" "), force)?;
        eprintln!(
            "wrote {}: part 2's {} runs as one sweep; run it, then read it back:",
            planned.file.display(),
            planned.runs
        );
        for c in &planned.commands {
            eprintln!("  {c}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    // Refuse before the (long) study; checked again when each file is put in place.
    study::files::refuse_existing(&dir, force)?;
    let stop = Stop::install().context("cannot install the signal handlers")?;
    let report =
        match study::study(&source, &plan, quick, from_sweep.as_deref(), &stop, &mut |line| eprintln!("study: {line}"))
        {
            Ok(r) => r,
            Err(study::StudyError::Interrupted(sig)) => {
                eprintln!("foamflow: {}", study::StudyError::Interrupted(sig));
                return Ok(ExitCode::from((128 + sig) as u8));
            }
            Err(e) => return Err(e.into()),
        };
    let written = study::files::write(&report, &dir, force)?;
    if let Some(note) = &written.plot_note {
        eprintln!("note: {note}");
    }
    let names: Vec<String> = written.files.iter().map(|p| p.display().to_string()).collect();
    eprintln!("wrote {}", names.join(", "));
    print_report(json, &report, |out| out.write_all(written.markdown.as_bytes()))?;
    Ok(ExitCode::SUCCESS)
}

fn bench_scale(bubbles: usize, lloyd_steps: Option<usize>, iterations: usize, evolver: bool, json: bool) -> Result<()> {
    let report = run::bench::scale(bubbles, lloyd_steps, iterations, evolver, &mut |r| {
        if !json {
            eprintln!("iteration {}: {:.3} s, {} Newton steps", r.iteration, r.seconds, r.newton_steps);
        }
    })?;
    print_report(json, &report, |out| report.write_text(out))
}

fn bench(sizes: &[usize], repeats: usize, json: bool) -> Result<()> {
    let report = run::bench::bench(sizes, repeats, &mut |n, t| {
        if !json {
            eprintln!("{n} bubbles: {:.1} ms per Newton step", t.step_ms);
        }
    })?;
    print_report(json, &report, |out| report.write_text(out))
}

/// The progress bar of `foamflow run` on stderr (indicatif hides it when stderr is no terminal).
struct Progress {
    bar: ProgressBar,
    t1: usize,
}

impl Progress {
    /// A spinner while the flow is prepared.
    fn new(quiet: bool) -> Progress {
        let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
        let style = ProgressStyle::with_template("{spinner} preparing: foam, relaxation, obstacle growth ({elapsed})")
            .expect("a valid progress template");
        bar.set_style(style);
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        Progress { bar, t1: 0 }
    }

    fn clear(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for Progress {
    fn started(&mut self, from: usize, to: usize) {
        self.bar.disable_steady_tick();
        let style = ProgressStyle::with_template("[{bar:30}] {pos}/{len} {rate} ETA {eta} {msg}")
            .expect("a valid progress template")
            .with_key("rate", |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.2} it/s", state.per_sec());
            })
            .progress_chars("=> ");
        self.bar.set_style(style);
        self.bar.reset();
        self.bar.set_length(to as u64);
        self.bar.set_position(from as u64);
    }

    fn iteration(&mut self, r: &IterationRecord) {
        self.t1 += r.topology.t1;
        let forces = match &r.forces {
            Some(f) => format!(", drag {:.4}, lift {:.4}", f.drag, f.lift),
            None => String::new(),
        };
        self.bar.set_message(format!("T1s {}{forces}", self.t1));
        self.bar.inc(1);
    }
}

/// Where `run` records: the file (default: from the scene's name) and whether to overwrite it.
struct Output {
    path: Option<PathBuf>,
    force: bool,
}

fn iterations_arg(iterations: Option<u64>) -> Result<Option<usize>> {
    iterations.map(usize::try_from).transpose().context("--iterations is too large")
}

fn run_flow(
    scene_path: Option<PathBuf>,
    json: bool,
    iterations: Option<u64>,
    quiet: bool,
    output: Option<Output>,
    check: bool,
) -> Result<ExitCode> {
    let source = run::load_scene(scene_path.as_deref(), Embedded::Flow)?;
    let record = output.map(|o| RecordTo {
        path: o.path.unwrap_or_else(|| output::default_name(scene_path.as_deref(), Embedded::Flow.stem(), "mcap")),
        force: o.force,
    });
    let iterations = iterations_arg(iterations)?;
    let stop = Stop::install().context("cannot install the signal handlers")?;
    let mut progress = Progress::new(quiet);
    let mut run = Run::prepare(&source, iterations, record.as_ref()).inspect_err(|_| progress.clear())?;
    let done = run.iterate(&mut progress, &stop);
    progress.clear();
    let recording = run.recording().map(Path::to_path_buf);
    let code = finish(json, run, done, None)?;
    match recording {
        Some(path) if check && code == ExitCode::SUCCESS => check_after(&path).map(|()| code),
        _ => Ok(code),
    }
}

/// Print the report of a run (or of a resumed one), close its recording (a resumed run's
/// replaces the file it continues only if it got as far), say what became of the recording, and
/// tell how the run ended: the exit status is 0 for a complete run, 1 for a failure, 128 + the
/// signal for an interrupted one.
fn finish(json: bool, run: Run, done: Iterated, resumption: Option<&Resumption>) -> Result<ExitCode> {
    let outcome = run.outcome(done);
    if let Some(note) = &outcome.note {
        eprintln!("note: {note}");
    }
    // The recording is closed and settled even if the report cannot be printed.
    let printed = print_report(json, &outcome.report, |out| outcome.report.write_text(out));
    let recording = run.recording().map(Path::to_path_buf);
    let iteration = run.flow.iteration();
    let closed = run.close(&outcome);
    // A resumed run's file replaces the one it continues only once it is closed whole.
    let settled = match (&closed, resumption) {
        (Ok(_), Some(r)) => Some(r.settle(iteration)?),
        (Err(_), Some(r)) => {
            r.discard();
            None
        }
        (_, None) => None,
    };
    let busy = closed?;
    printed?;
    let Outcome { failure, interrupted, summary_error, .. } = outcome;
    if let Some((_, message)) = &interrupted {
        eprintln!("foamflow: {message}");
    }
    if let Some(path) = &recording {
        let stopped = failure.is_some() || interrupted.is_some();
        say_what_became_of(path, busy, settled.zip(resumption), iteration, stopped);
    }
    match (failure, interrupted, summary_error) {
        (Some(e), _, _) => Err(e.into()),
        (None, Some((sig, _)), _) => Ok(ExitCode::from((128 + sig) as u8)),
        (None, None, Some(e)) => Err(anyhow::Error::new(e).context("no summary of the run")),
        (None, None, None) => Ok(ExitCode::SUCCESS),
    }
}

/// What became of the recording `path` of a run that ended at `iteration` (and, for a resumed
/// run, of the file it continues), on stderr: one account, so that it never says both that the
/// file holds the run and that it is unchanged.
fn say_what_became_of(
    path: &Path,
    busy: Option<std::time::Duration>,
    resumed: Option<(Settled, &Resumption)>,
    iteration: usize,
    stopped: bool,
) {
    let shown = path.display();
    match resumed {
        Some((Settled::Unchanged, r)) => {
            eprintln!(
                "`{shown}` is unchanged: the resumed run stopped at iteration {iteration}, before the {} the file already \
                 holds; `foamflow resume {shown}` starts again from its checkpoint at iteration {}",
                r.reached, r.from
            );
            return;
        }
        Some((Settled::Nothing, _)) => return,
        _ => {}
    }
    if let Some(busy) = busy {
        eprintln!("recorded to {shown} ({:.3} s of the run spent recording)", busy.as_secs_f64());
    }
    if matches!(resumed, Some((Settled::Replaced, _))) {
        eprintln!("`{shown}` now holds the resumed run, to iteration {iteration}");
    }
    if stopped {
        eprintln!(
            "foamflow: the recording {shown} is closed (summary and index written); continue with `foamflow resume \
             {shown}` (from its last checkpoint)"
        );
    }
}

fn resume(file: &Path, iterations: Option<u64>, json: bool, quiet: bool) -> Result<ExitCode> {
    let iterations = iterations_arg(iterations)?;
    let stop = Stop::install().context("cannot install the signal handlers")?;
    let mut progress = Progress::new(quiet);
    let Resumed { mut run, resumption, has_earlier_records, ignored_channels } =
        Resumed::open(file, iterations).inspect_err(|_| progress.clear())?;
    let (from, reached) = (resumption.from, resumption.reached);
    for note in &ignored_channels {
        eprintln!("note: `{}`: {note}; it is not copied to the resumed recording", file.display());
    }
    if !has_earlier_records {
        eprintln!(
            "note: `{}` lacks `{}` or `{}` before iteration {from}: the summary covers the resumed iterations only",
            file.display(),
            Topic::Solver.name(),
            Topic::Forces.name()
        );
    }
    if !quiet {
        eprintln!("resuming `{}` from its checkpoint at iteration {from} (it reached {reached})", file.display());
    }
    let done = run.iterate(&mut progress, &stop);
    progress.clear();
    let mismatches = run.take_mismatches();
    if let Some(first) = mismatches.first() {
        eprintln!("warning: {} regenerated messages differ from the recorded ones (first: {first})", mismatches.len());
    }
    finish(json, run, done, Some(&resumption))
}

/// The sweep file's cases and the folder of their runs.
fn sweep_cases(file: &Path, output: Option<PathBuf>) -> Result<(sweep::Expanded, PathBuf)> {
    let expanded = sweep::expand(&sweep::load(file)?)?;
    let dir = output.unwrap_or_else(|| sweep::default_dir(&expanded.name));
    Ok((expanded, dir))
}

/// The progress line of a sweep on stderr; without a terminal, a line per run ended.
struct SweepProgress {
    bar: ProgressBar,
}

impl SweepProgress {
    fn show(&self, counts: &local::Counts) {
        self.bar.set_position((counts.seconds_done * 1000.0) as u64);
        self.bar.set_message(format!(
            "{} done, {} running, {} failed, of {}",
            counts.done, counts.running, counts.failed, counts.to_run
        ));
    }

    fn line(&self, text: String) {
        if self.bar.is_hidden() { eprintln!("{text}") } else { self.bar.println(text) }
    }
}

impl local::Watcher for SweepProgress {
    fn started(&mut self, _case: &sweep::Case, _action: local::Action, counts: &local::Counts) {
        self.show(counts);
    }

    fn finished(&mut self, case: &sweep::Case, how: &local::Finished, seconds: f64, counts: &local::Counts) {
        self.show(counts);
        match how {
            local::Finished::Done => self.line(format!("done {} ({seconds:.1} s)", case.name)),
            local::Finished::Failed(e) => {
                self.line(format!("failed {} ({seconds:.1} s): {}", case.name, e.lines().next().unwrap_or("")))
            }
            local::Finished::Interrupted => self.line(format!("interrupted {} ({seconds:.1} s)", case.name)),
            local::Finished::Busy => self.line(format!("skipped {}: another process writes it", case.name)),
        }
    }
}

/// `sweep FILE --slurm`: submit the runs left as job arrays (one unless they exceed MaxArraySize).
fn submit_sweep(file: &Path, expanded: &sweep::Expanded, dir: PathBuf, args: &SweepArgs) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find the foamflow binary for the tasks")?;
    let options = sweep::slurm::SubmitOptions {
        dir: dir.clone(),
        sweep_file: file.to_path_buf(),
        exe,
        partition: args.partition.clone(),
        time: args.time.clone(),
        throttle: args.throttle,
        retry_failed: args.retry_failed,
    };
    let submitted = sweep::slurm::submit(expanded, &options)?;
    let plan = &submitted.plan;
    eprintln!("{}", plan.summary(&expanded.name, &dir, args.retry_failed, "left", "submits them"));
    if submitted.arrays.is_empty() {
        eprintln!("nothing to submit");
    }
    for (array, command) in submitted.arrays.iter().zip(&submitted.commands) {
        eprintln!(
            "submitted job array {} (tasks {} to {} of {}): {command}",
            array.job,
            array.offset,
            array.offset + array.tasks - 1,
            plan.to_run.len()
        );
        println!("{}", array.job);
    }
    if !submitted.arrays.is_empty() {
        eprintln!(
            "`foamflow sweep status {}{}` shows its progress",
            file.display(),
            args.output.as_ref().map_or(String::new(), |d| format!(" -o {}", d.display()))
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `sweep FILE --task I`: run one task of a submitted array; the exit status is its run's.
fn sweep_task(expanded: &sweep::Expanded, dir: &Path, index: usize, retry_failed: bool) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find the foamflow binary for the run")?;
    let stop = Stop::install().context("cannot install the signal handlers")?;
    let bar = ProgressBar::hidden();
    let mut progress = SweepProgress { bar };
    let (case, outcome) = sweep::slurm::task(expanded, dir, index, retry_failed, exe, &mut progress, &stop)?;
    use sweep::slurm::TaskOutcome;
    Ok(match outcome {
        TaskOutcome::Done => {
            eprintln!("task {index}: {case} is done already");
            ExitCode::SUCCESS
        }
        TaskOutcome::RunningElsewhere => {
            eprintln!("task {index}: {case} is being run by another process: left to it");
            ExitCode::SUCCESS
        }
        TaskOutcome::FailedBefore(error) => {
            eprintln!(
                "task {index}: {case} failed before (--retry-failed runs it again): {}",
                error.lines().next().unwrap_or("")
            );
            ExitCode::FAILURE
        }
        TaskOutcome::Ran(_, outcome) => match outcome.interrupted {
            Some(sig) => ExitCode::from((128 + sig) as u8),
            None if outcome.failed.is_empty() && outcome.done == 1 => ExitCode::SUCCESS,
            None if !outcome.stopped_outside.is_empty() => {
                eprintln!("task {index}: {case} was stopped by a signal to its run: the next submission resumes it");
                ExitCode::FAILURE
            }
            None if outcome.failed.is_empty() => {
                eprintln!("task {index}: {case} was not finished (another process holds its recording)");
                ExitCode::FAILURE
            }
            None => ExitCode::FAILURE,
        },
    })
}

fn run_sweep(args: SweepArgs) -> Result<ExitCode> {
    let file = args.file.clone().context("a sweep file is required")?;
    let (expanded, dir) = sweep_cases(&file, args.output.clone())?;
    if args.slurm {
        return submit_sweep(&file, &expanded, dir, &args);
    }
    if let Some(index) = args.task {
        return sweep_task(&expanded, &dir, index, args.retry_failed);
    }
    let jobs = match args.jobs {
        Some(n) => n as usize,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let exe = std::env::current_exe().context("cannot find the foamflow binary for the runs")?;
    let options =
        local::Options { dir: dir.clone(), jobs, retry_failed: args.retry_failed, exe, forward_signals: true };
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot make the sweep folder `{}`", dir.display()))?;
    let _lock = local::lock_folder(&dir)?;
    let plan = local::plan(&expanded, &options)?;
    let to_run = plan.to_run.len();
    eprintln!("{}", plan.summary(&expanded.name, &dir, args.retry_failed, "skipped", "runs them again"));
    if to_run > 0 {
        eprintln!(
            "estimated {:.0} s with {} jobs (bubbles x iterations x {:.1e} s per run)",
            plan.estimate_seconds(),
            plan.jobs.min(to_run),
            local::SECONDS_PER_BUBBLE_ITERATION
        );
    }
    let stop = Stop::install().context("cannot install the signal handlers")?;
    let bar = ProgressBar::new((plan.run_seconds * 1000.0) as u64);
    let style = ProgressStyle::with_template("[{bar:30}] {msg}, time left {eta}")
        .expect("a valid progress template")
        .progress_chars("=> ");
    bar.set_style(style);
    if to_run == 0 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let mut progress = SweepProgress { bar };
    let outcome = local::run(&expanded, &plan, &options, &mut progress, &stop);
    progress.bar.finish_and_clear();
    let outcome = outcome?;
    if let Some(sig) = outcome.interrupted {
        eprintln!(
            "foamflow: sweep interrupted by {}: {} runs done, {} stopped or not started; run the same command again to \
             continue",
            run::signal_name(sig),
            outcome.done,
            outcome.stopped + outcome.stopped_outside.len()
        );
        return Ok(ExitCode::from((128 + sig) as u8));
    }
    let failed = outcome.failed.len() + if args.retry_failed { 0 } else { plan.failed_skipped.len() };
    let stopped = match &outcome.stopped_outside[..] {
        [] => String::new(),
        cases => format!(
            ", {} stopped from outside the sweep ({}: run the same command again to resume)",
            cases.len(),
            cases.join(", ")
        ),
    };
    eprintln!(
        "sweep {}: {} runs done in {:.1} s, {failed} failed{}{stopped}; `foamflow sweep collect {}` gives the table",
        expanded.name,
        plan.done + outcome.done,
        outcome.seconds,
        if failed > 0 { format!(" (`foamflow sweep status {}` shows why)", file.display()) } else { String::new() },
        file.display()
    );
    Ok(if failed > 0 || !outcome.stopped_outside.is_empty() { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

fn sweep_command(args: SweepArgs) -> Result<ExitCode> {
    let ok = |r: Result<()>| r.map(|()| ExitCode::SUCCESS);
    match args.action {
        None => run_sweep(args),
        Some(SweepAction::Schema) => {
            let mut out = std::io::stdout().lock();
            ok(out
                .write_all(sweep::json_schema().as_bytes())
                .and_then(|()| out.flush())
                .context("cannot write the schema"))
        }
        Some(SweepAction::Status { file, output, json }) => {
            let (expanded, dir) = sweep_cases(&file, output)?;
            let status = sweep::state::Status::of(&expanded, &dir);
            ok(print_report(json, &status.to_json(), |out| status.write_text(out)))
        }
        Some(SweepAction::Collect { file, output, json, csv }) => {
            let (expanded, dir) = sweep_cases(&file, output)?;
            let table = sweep::collect::collect(&expanded, &dir);
            let missing = table.missing.len() + table.failed.len();
            if csv {
                let mut out = std::io::stdout().lock();
                table.write_csv(&mut out).and_then(|()| out.flush()).context("cannot write the table")?;
            } else {
                print_report(json, &table, |out| table.write_text(out))?;
            }
            if missing > 0 {
                eprintln!(
                    "note: {} of {} runs are not in the averages ({} failed, {} missing)",
                    missing,
                    table.runs.len(),
                    table.failed.len(),
                    table.missing.len()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    let done = |r: Result<()>| r.map(|()| ExitCode::SUCCESS);
    match cli.command {
        Command::Relax { scene, json, output, force, check } => done(relax(scene, json, output, force, check)),
        Command::Run { scene, json, iterations, quiet, output, force, no_record, check } => {
            let output = (!no_record).then_some(Output { path: output, force });
            run_flow(scene, json, iterations, quiet, output, check)
        }
        Command::Check { file, json, every, thresholds } => check(&file, json, every, thresholds.thresholds()),
        Command::Resume { file, iterations, json, quiet } => resume(&file, iterations, json, quiet),
        Command::ExportEvolver { scene, output, segments, force } => {
            done(export_evolver(scene, output, segments, force))
        }
        Command::Bench { scale: Some(n), iterations, lloyd_steps, evolver, json, .. } => {
            done(bench_scale(n, lloyd_steps, iterations, evolver, json))
        }
        Command::Bench { sizes, repeats, json, .. } => done(bench(&sizes, repeats, json)),
        Command::Study { scene, quick, iterations, json, output, force, plan, from_sweep } => {
            let how = StudyHow { quick, iterations, json, force, plan, from_sweep };
            run_study(scene, output, how)
        }
        Command::Sweep(args) => sweep_command(args),
        Command::Schema => {
            let mut out = std::io::stdout().lock();
            done(
                out.write_all(scene::json_schema().as_bytes())
                    .and_then(|()| out.flush())
                    .context("cannot write the schema"),
            )
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(err) => {
            print_error(&err);
            ExitCode::FAILURE
        }
    }
}

/// `error: ...` and its causes on stderr.
fn print_error(err: &anyhow::Error) {
    let messages = run::messages(err.as_ref());
    eprintln!("error: {}", messages[0]);
    for cause in &messages[1..] {
        eprintln!("  caused by: {cause}");
    }
}
