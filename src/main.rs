//! The `foamflow` command line.
use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use foamflow::diagnostics::{self, Residuals};
use foamflow::evolver::{self, ExportOptions};
use foamflow::flow::{Flow, IterationRecord};
use foamflow::recording::{
    self,
    reader::Recording,
    session::{Ending, RunRecorder},
};
use foamflow::scene::{self, Scene};
use foamflow::statistics::{self, Summary};
use foamflow::{generate, solver};
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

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
        #[arg(long, conflicts_with_all = ["output", "force"])]
        no_record: bool,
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
    /// Print the JSON schema of scene files (the content of schemas/scene.schema.json).
    Schema,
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
    },
}

/// What `foamflow relax` reports. Every number is checked to be finite before it is printed.
#[derive(Serialize, Debug)]
struct RelaxSummary {
    /// Where the scene came from: its path or the embedded default.
    scene: String,
    bubbles: usize,
    films: usize,
    vertices: usize,
    /// gamma times total film length.
    energy: f64,
    energy_per_bubble: f64,
    pressure_min: f64,
    pressure_max: f64,
    residuals: Residuals,
    /// Largest |gradient of the Lagrangian| component reported by the solver.
    force_residual: f64,
    /// Largest |area - target| / target reported by the solver.
    area_residual: f64,
    newton_steps: usize,
    /// Topological changes during the relaxation: T1s plus wall contact changes.
    t1_count: usize,
    generation_seconds: f64,
    relaxation_seconds: f64,
}

impl RelaxSummary {
    fn check_finite(&self) -> Result<()> {
        let r = &self.residuals;
        let numbers = [
            ("energy", self.energy),
            ("energy per bubble", self.energy_per_bubble),
            ("minimum pressure", self.pressure_min),
            ("maximum pressure", self.pressure_max),
            ("vertex angle residual", r.vertex_angle),
            ("wall angle residual", r.wall_angle),
            ("Laplace residual", r.laplace),
            ("area residual (diagnostics)", r.area),
            ("force residual (solver)", self.force_residual),
            ("area residual (solver)", self.area_residual),
            ("generation time", self.generation_seconds),
            ("relaxation time", self.relaxation_seconds),
        ];
        let bad: Vec<String> =
            numbers.iter().filter(|(_, x)| !x.is_finite()).map(|(name, x)| format!("{name} = {x}")).collect();
        if !bad.is_empty() {
            bail!("the relaxed foam has non-finite results: {}", bad.join(", "));
        }
        Ok(())
    }

    fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        let r = &self.residuals;
        writeln!(out, "scene:             {}", self.scene)?;
        writeln!(out, "network:           {} bubbles, {} films, {} vertices", self.bubbles, self.films, self.vertices)?;
        writeln!(out, "energy:            {:.12e}", self.energy)?;
        writeln!(out, "energy per bubble: {:.12e}", self.energy_per_bubble)?;
        writeln!(out, "pressure:          min {:.6e}, max {:.6e}", self.pressure_min, self.pressure_max)?;
        writeln!(
            out,
            "residuals:         vertex angle {:.3e}, wall angle {:.3e}, Laplace {:.3e}, area {:.3e}",
            r.vertex_angle, r.wall_angle, r.laplace, r.area
        )?;
        writeln!(out, "solver residuals:  force {:.3e}, area {:.3e}", self.force_residual, self.area_residual)?;
        writeln!(out, "Newton steps:      {}", self.newton_steps)?;
        writeln!(out, "T1s and contacts:  {}", self.t1_count)?;
        writeln!(
            out,
            "wall time:         generation {:.3} s, relaxation {:.3} s",
            self.generation_seconds, self.relaxation_seconds
        )?;
        Ok(())
    }
}

fn relax(scene_path: Option<PathBuf>, json: bool, output: Option<PathBuf>, force: bool) -> Result<()> {
    if let Some(path) = &output
        && !force
        && path.exists()
    {
        bail!("`{}` exists; use --force to overwrite it", path.display());
    }
    let (scene, name, text) = match scene_path.as_deref() {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read scene file `{}`", path.display()))?;
            (Scene::from_toml_str(&text, &path.display().to_string())?, path.display().to_string(), text)
        }
        None => (Scene::default_scene(), scene::DEFAULT_SCENE_NAME.to_string(), scene::DEFAULT_SCENE_TOML.to_string()),
    };

    let start = Instant::now();
    let mut net = generate::voronoi_foam(&scene.foam_spec())
        .with_context(|| format!("cannot generate the foam of scene `{name}`"))?;
    let generation_seconds = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let report = solver::relax(&mut net, &scene.solver_options())
        .with_context(|| format!("cannot relax the foam of scene `{name}`"))?;
    let relaxation_seconds = start.elapsed().as_secs_f64();

    let residuals = diagnostics::residuals(&net, &report.pressures);
    if report.pressures.is_empty() {
        bail!("the solver reported no pressures");
    }
    let pressure_min = report.pressures.iter().copied().fold(f64::INFINITY, f64::min);
    let pressure_max = report.pressures.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let bubbles = net.bubbles.len();
    let summary = RelaxSummary {
        scene: name,
        bubbles,
        films: net.films.len(),
        vertices: net.vertices.len(),
        energy: report.energy,
        energy_per_bubble: report.energy / bubbles as f64,
        // A NaN pressure would be skipped by min/max: check them all.
        pressure_min: if report.pressures.iter().all(|p| p.is_finite()) { pressure_min } else { f64::NAN },
        pressure_max,
        residuals,
        force_residual: report.force_residual,
        area_residual: report.area_residual,
        newton_steps: report.newton_steps,
        t1_count: report.t1_count(),
        generation_seconds,
        relaxation_seconds,
    };
    summary.check_finite()?;
    if let Some(path) = &output {
        let recorded_name = if scene_path.is_some() { summary.scene.as_str() } else { "default.toml" };
        record_relaxed(path, force, &scene, recorded_name, &text, &net, &report, relaxation_seconds)?;
    }

    let mut out = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut out, &summary).context("cannot write the report")?;
        writeln!(out).context("cannot write the report")?;
    } else {
        summary.write_text(&mut out).context("cannot write the report")?;
    }
    out.flush().context("cannot write the report")?;
    Ok(())
}

/// The recording of `relax -o`: `/run`, then at iteration 0 the relaxed foam's `/frame`, the
/// relaxation's `/solver` and its `/events`, as the scene's `[recording]` chooses.
#[allow(clippy::too_many_arguments)]
fn record_relaxed(
    path: &Path,
    force: bool,
    scene: &Scene,
    name: &str,
    text: &str,
    net: &foamflow::network::Network,
    report: &solver::RelaxReport,
    seconds: f64,
) -> Result<()> {
    use foamflow::scene::Topic;
    let settings = scene.recording_settings();
    let mut topics = vec![recording::RUN_TOPIC];
    topics
        .extend([Topic::Frame, Topic::Solver, Topic::Events].into_iter().filter(|t| settings.has(*t)).map(Topic::name));
    let info = recording::session::run_info(&recording::session::RunInfoParts {
        command: "relax",
        scene,
        scene_name: name,
        scene_toml: text,
        net,
        iterations: 0,
        transient: 0,
        topics: &topics,
    });
    let header = recording::writer::Header {
        metadata: recording::session::start_metadata(&info),
        scene_toml: text,
        topics: topics.clone(),
    };
    let mut rec = recording::writer::Recorder::create(path, force, &header)?;
    rec.write(recording::RUN_TOPIC, 0, info)?;
    let record = IterationRecord {
        iteration: 0,
        forces: None,
        push_pressure_jump: 0.0,
        momentum_residual: None,
        topology: report.topology.clone(),
        newton_steps: report.newton_steps,
        pieces: 1,
        energy: report.energy,
        force_residual: report.force_residual,
        area_residual: report.area_residual,
        seconds,
        stages: report.counters.clone(),
    };
    if rec.has(Topic::Solver.name()) {
        rec.write(Topic::Solver.name(), 0, recording::convert::solver_stats(&record))?;
    }
    if rec.has(Topic::Events.name())
        && let Some(e) = recording::convert::events(0, &report.topology.events)
    {
        rec.write(Topic::Events.name(), 0, e)?;
    }
    if rec.has(Topic::Frame.name()) {
        rec.write(Topic::Frame.name(), 0, recording::convert::frame(0, net, &report.pressures))?;
    }
    let end = std::collections::BTreeMap::from([
        ("status".to_string(), "complete".to_string()),
        ("iterations_done".to_string(), "0".to_string()),
        ("iterations_requested".to_string(), "0".to_string()),
    ]);
    rec.finish(end)?;
    Ok(())
}

/// What `foamflow bench` measures.
#[derive(Serialize, Debug)]
struct BenchReport {
    /// The default scene (725 bubbles) relaxed from its Voronoi state: median seconds.
    default_relax_seconds: f64,
    default_relax_newton_steps: usize,
    default_relax_t1s: usize,
    /// One Newton step by stage, per number of bubbles.
    steps: Vec<(usize, solver::timing::StepTimes)>,
}

fn bench(sizes: &[usize], repeats: usize, json: bool) -> Result<()> {
    let scene = Scene::default_scene();
    let spec = scene.foam_spec();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let mut net = generate::voronoi_foam(&spec).context("cannot generate the default foam")?;
        let start = Instant::now();
        let report = solver::relax(&mut net, &scene.solver_options()).context("cannot relax the default foam")?;
        times.push(start.elapsed().as_secs_f64());
        last = Some(report);
    }
    times.sort_by(f64::total_cmp);
    let report = last.expect("at least one repetition");
    let mut steps = Vec::new();
    for &n in sizes {
        if n < 2 {
            bail!("--sizes: {n} bubbles is too few (need at least 2)");
        }
        let bubble_area = 0.8 / 725.0;
        let mut spec = spec.clone();
        spec.bubbles = n;
        spec.domain.lx = n as f64 * bubble_area / 0.8;
        let net = generate::voronoi_foam(&spec).with_context(|| format!("cannot generate {n} bubbles"))?;
        let t =
            solver::timing::time_newton_step(&net, repeats).with_context(|| format!("Newton step at {n} bubbles"))?;
        if !json {
            eprintln!("{n} bubbles: {:.1} ms per Newton step", t.step_ms);
        }
        steps.push((n, t));
    }
    let out = BenchReport {
        default_relax_seconds: times[times.len() / 2],
        default_relax_newton_steps: report.newton_steps,
        default_relax_t1s: report.t1_count(),
        steps,
    };
    let mut stdout = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut stdout, &out).context("cannot write the report")?;
        writeln!(stdout).context("cannot write the report")?;
    } else {
        writeln!(
            stdout,
            "default scene relax: {:.3} s ({} Newton steps, {} topological changes; median of {})",
            out.default_relax_seconds,
            out.default_relax_newton_steps,
            out.default_relax_t1s,
            times.len()
        )?;
        writeln!(
            stdout,
            "{:>9} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "bubbles",
            "unknowns",
            "symbolic",
            "sym.reuse",
            "T1 covered",
            "T1 extend",
            "T1 remap",
            "T1 fresh",
            "evaluate",
            "factorise",
            "solve",
            "step ms"
        )?;
        let opt = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2}"));
        for (n, t) in &out.steps {
            writeln!(
                stdout,
                "{n:>9} {:>10} {:>10.2} {:>10.2} {:>10} {:>10} {:>10} {:>10} {:>10.2} {:>10.2} {:>10.2} {:>10.2}",
                t.unknowns,
                t.symbolic_ms,
                t.symbolic_reused_order_ms,
                format!("{}/{}", t.t1_covered, t.t1_sampled),
                opt(t.t1_extend_ms),
                opt(t.t1_remap_ms),
                opt(t.t1_fresh_ms),
                t.evaluate_ms,
                t.factorise_ms,
                t.solve_ms,
                t.step_ms
            )?;
        }
        writeln!(
            stdout,
            "(ms, medians of {}; step = evaluate + factorise + solve + one line-search trial; T1: the \
             shortest swappable films, covered = the symbolic factorisation is kept)",
            times.len()
        )?;
    }
    Ok(())
}

/// The default datafile of `export-evolver`: the scene file's stem (or `default`) plus `.fe`, in
/// the current directory.
fn default_datafile_name(scene_path: Option<&Path>) -> PathBuf {
    let stem = scene_path.and_then(|p| p.file_stem()).map(|s| s.to_os_string()).unwrap_or_else(|| "default".into());
    let mut name = stem;
    name.push(".fe");
    PathBuf::from(name)
}

fn export_evolver(scene_path: Option<PathBuf>, output: Option<PathBuf>, segments: u32, force: bool) -> Result<()> {
    let out = output.unwrap_or_else(|| default_datafile_name(scene_path.as_deref()));
    // Refuse early, before the (possibly long) relaxation; checked again atomically when the
    // file is put in place.
    if !force && out.exists() {
        bail!("`{}` exists; use --force to overwrite it", out.display());
    }
    let (scene, name) = load_scene(scene_path.as_deref(), Scene::default_scene, scene::DEFAULT_SCENE_NAME)?;
    let mut net = generate::voronoi_foam(&scene.foam_spec())
        .with_context(|| format!("cannot generate the foam of scene `{name}`"))?;
    let start = Instant::now();
    let report = solver::relax(&mut net, &scene.solver_options())
        .with_context(|| format!("cannot relax the foam of scene `{name}`"))?;
    let relaxation_seconds = start.elapsed().as_secs_f64();
    if !report.energy.is_finite() {
        bail!("the relaxed foam of scene `{name}` has a non-finite energy");
    }
    let opts = ExportOptions { segments: segments as usize, ..Default::default() };
    let mut text = format!(
        "// scene: {name}\n// relaxed by foamflow {}: energy {:.17e}, {} Newton steps, {} T1s\n",
        env!("CARGO_PKG_VERSION"),
        report.energy,
        report.newton_steps,
        report.t1_count()
    );
    text.push_str(&evolver::datafile_with(&net, &opts));
    write_new_file(&out, text.as_bytes(), force)?;
    println!(
        "wrote {}: {} bubbles, {} films, {segments} segments per film (foamflow energy {:.12e}, relaxed in {:.3} s)",
        out.display(),
        net.bubbles.len(),
        net.films.len(),
        report.energy,
        relaxation_seconds
    );
    Ok(())
}

/// Write `bytes` to `path` through a temporary file in the same directory, renamed into place,
/// so that no half-written file is ever left at `path`. Without `force` an existing `path` is an
/// error (checked atomically where the file system has hard links).
fn write_new_file(path: &Path, bytes: &[u8], force: bool) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path.file_name().with_context(|| format!("`{}` is not a file name", path.display()))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| -> Result<()> {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .with_context(|| format!("cannot create the temporary file `{}`", tmp.display()))?;
        f.write_all(bytes).and_then(|()| f.sync_all()).with_context(|| format!("cannot write `{}`", tmp.display()))?;
        drop(f);
        if force {
            return std::fs::rename(&tmp, path).with_context(|| format!("cannot rename `{}`", tmp.display()));
        }
        // No clobbering: a hard link fails if `path` exists (also if it appeared meanwhile).
        match std::fs::hard_link(&tmp, path) {
            Ok(()) => {
                let _ = std::fs::remove_file(&tmp);
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                bail!("`{}` exists; use --force to overwrite it", path.display())
            }
            Err(_) if path.exists() => bail!("`{}` exists; use --force to overwrite it", path.display()),
            // No hard links on this file system: fall back to a rename.
            Err(_) => std::fs::rename(&tmp, path).with_context(|| format!("cannot rename `{}`", tmp.display())),
        }
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write the Evolver datafile `{}`", path.display()))
}

/// A scene file, or the embedded default, with its name for messages.
fn load_scene(path: Option<&Path>, default: fn() -> Scene, default_name: &str) -> Result<(Scene, String)> {
    Ok(match path {
        Some(path) => (Scene::load(path)?, path.display().to_string()),
        None => (default(), default_name.to_string()),
    })
}

/// What `foamflow run` reports (also when the run stopped early: then `error` says why and the
/// summary covers the iterations completed).
#[derive(Serialize, Debug)]
struct RunReport {
    /// Where the scene came from: its path or the embedded default.
    scene: String,
    /// The obstacle's `kind`, absent without obstacle.
    obstacle: Option<&'static str>,
    iterations_requested: usize,
    iterations_done: usize,
    /// `run.transient` of the scene; the one used is `summary.transient`.
    transient_requested: usize,
    /// Generating and relaxing the foam and growing the obstacle.
    prepare_seconds: f64,
    /// Everything, preparation included.
    wall_seconds: f64,
    /// Why the run stopped early, if it did.
    error: Option<String>,
    summary: Option<Summary>,
    /// Why there is no summary, if there is none.
    summary_error: Option<String>,
}

/// The transient to leave out of the averages: the scene's, or half the iterations done when too
/// few were done to average anything after it (a short `--iterations`, or a run stopped early).
fn effective_transient(transient: usize, done: usize) -> usize {
    if done >= transient.saturating_add(2) { transient } else { done / 2 }
}

/// A number for the table: fixed with 6 significant digits where that reads well, else
/// scientific.
fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 {
        "0".to_string()
    } else if (1e-3..1e6).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).clamp(0, 8) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.4e}")
    }
}

impl RunReport {
    fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        writeln!(out, "scene:       {} ({})", self.scene, self.obstacle.unwrap_or("no obstacle"))?;
        writeln!(out, "iterations:  {} of {}", self.iterations_done, self.iterations_requested)?;
        let per_iteration = if self.iterations_done > 0 {
            format!(", {:.3} s per iteration", (self.wall_seconds - self.prepare_seconds) / self.iterations_done as f64)
        } else {
            String::new()
        };
        writeln!(
            out,
            "wall time:   {:.2} s (prepare {:.2} s{per_iteration})",
            self.wall_seconds, self.prepare_seconds
        )?;
        let Some(s) = &self.summary else {
            if let Some(e) = &self.summary_error {
                writeln!(out, "no summary:  {e}")?;
            }
            return Ok(());
        };
        writeln!(
            out,
            "averaged:    iterations {} to {} ({}; transient {})",
            s.transient + 1,
            s.iterations,
            s.averaged,
            s.transient
        )?;
        let t = &s.topology;
        writeln!(
            out,
            "topology:    {} T1s ({} per iteration after the transient), {} contacts made, {} broken, {} pinch-offs",
            t.t1,
            fmt_num(t.t1_per_iteration.mean),
            t.foot_on,
            t.foot_off,
            t.pinch_off
        )?;
        if let Some(m) = &s.momentum {
            writeln!(out, "momentum:    max |W * push pressure jump - drag| = {:.3e}", m.max_abs)?;
        }
        writeln!(out)?;
        writeln!(
            out,
            "{:<24} {:>28} {:>12} {:>14} {:>6}",
            "quantity", "mean ± std", "stderr", "naive stderr", "block"
        )?;
        for (name, st) in s.stats() {
            let mean_std = format!("{} ± {}", fmt_num(st.mean), fmt_num(st.std));
            let mark = if st.plateau { " " } else { "*" };
            writeln!(
                out,
                "{name:<24} {mean_std:>28} {:>12} {:>14} {:>5}{mark}",
                fmt_num(st.stderr),
                fmt_num(st.stderr_naive),
                st.block_size
            )?;
        }
        writeln!(out)?;
        writeln!(
            out,
            "std: the size of the fluctuations (the paper's error bars). stderr: standard error of the mean by blocking\n\
             (Flyvbjerg-Petersen), read at `block` iterations per block; naive stderr = std / sqrt(n) ignores the\n\
             correlation between iterations. * no plateau: the run is short for its correlation time."
        )?;
        if s.forces.is_none() {
            writeln!(out, "no obstacle: no forces.")?;
        }
        Ok(())
    }
}

/// The progress bar of `foamflow run` on stderr (indicatif hides it when stderr is no terminal).
struct Progress {
    bar: ProgressBar,
    t1: usize,
}

impl Progress {
    fn new(quiet: bool, total: usize) -> Progress {
        let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(total as u64) };
        let style = ProgressStyle::with_template("{spinner} preparing: foam, relaxation, obstacle growth ({elapsed})")
            .expect("a valid progress template");
        bar.set_style(style);
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        Progress { bar, t1: 0 }
    }

    fn start_iterations(&self) {
        self.bar.disable_steady_tick();
        let style = ProgressStyle::with_template("[{bar:30}] {pos}/{len} {rate} ETA {eta} {msg}")
            .expect("a valid progress template")
            .with_key("rate", |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.2} it/s", state.per_sec());
            })
            .progress_chars("=> ");
        self.bar.set_style(style);
        self.bar.reset();
    }

    fn record(&mut self, r: &IterationRecord) {
        self.t1 += r.topology.t1;
        let forces = match &r.forces {
            Some(f) => format!(", drag {:.4}, lift {:.4}", f.drag, f.lift),
            None => String::new(),
        };
        self.bar.set_message(format!("T1s {}{forces}", self.t1));
        self.bar.inc(1);
    }
}

/// Run `f`, turning a panic into an error: a bug deep in a long run must not lose the
/// iterations already done.
fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        anyhow::anyhow!("internal error (a bug) in {what}: {message}")
    })
}

/// Where `run` records: the file (default: from the scene's name) and whether to overwrite it.
struct Output {
    path: Option<PathBuf>,
    force: bool,
}

/// The default recording of `run`: the scene file's stem (or `circle` for the embedded scene)
/// plus `.mcap`, in the current directory.
fn default_recording_name(scene_path: Option<&Path>) -> PathBuf {
    let stem = scene_path.and_then(|p| p.file_stem()).map(|s| s.to_os_string()).unwrap_or_else(|| "circle".into());
    let mut name = stem;
    name.push(".mcap");
    PathBuf::from(name)
}

/// SIGINT and SIGTERM: the first one asks the run to stop after the current iteration (the
/// number of the signal is kept); a second one ends the process at once (exit status 128 + the
/// signal; the recording is then readable up to its last complete chunk).
struct Stop {
    signal: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl Stop {
    fn install() -> Result<Stop> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, AtomicUsize};
        let asked = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag as the previous signal left it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&asked))
                .context("cannot install the signal handlers")?;
            signal_hook::flag::register(sig, Arc::clone(&asked)).context("cannot install the signal handlers")?;
            signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)
                .context("cannot install the signal handlers")?;
        }
        Ok(Stop { signal })
    }

    /// The signal asking to stop, if one came.
    fn requested(&self) -> Option<i32> {
        match self.signal.load(std::sync::atomic::Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// What the iterations of a run (or the resumed part of one) came to.
struct Iterated {
    failure: Option<anyhow::Error>,
    interrupted: Option<i32>,
}

/// Run the flow to `iterations`, recording each iteration; stop early on a failure (of the
/// iteration or of the recording) or a signal.
fn iterate(
    flow: &mut Flow,
    iterations: usize,
    name: &str,
    recorder: &mut Option<RunRecorder>,
    records: &mut Vec<IterationRecord>,
    progress: &mut Progress,
    stop: &Stop,
) -> Iterated {
    for i in flow.iteration() + 1..=iterations {
        if let Some(sig) = stop.requested() {
            return Iterated { failure: None, interrupted: Some(sig) };
        }
        let step = no_panic(&format!("iteration {i}"), || flow.step()).and_then(|r| {
            let r = r?;
            statistics::check_record(&r)?;
            Ok(r)
        });
        let step = step.and_then(|r| {
            if let Some(rec) = recorder.as_mut() {
                no_panic(&format!("recording iteration {i}"), || rec.iteration(flow, &r))??;
            }
            Ok(r)
        });
        match step {
            Ok(r) => {
                progress.record(&r);
                records.push(r);
            }
            Err(e) => {
                let e = e.context(format!(
                    "the run of scene `{name}` stopped at iteration {i} of {iterations} ({} completed)",
                    flow.iteration()
                ));
                return Iterated { failure: Some(e), interrupted: None };
            }
        }
    }
    // A signal during the last iteration came too late to stop anything: the run is complete.
    Iterated { failure: None, interrupted: None }
}

/// The scene of `run`: a file or the embedded circle, with its name and text.
fn load_flow_scene(path: Option<&Path>) -> Result<(Scene, String, String)> {
    Ok(match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read scene file `{}`", path.display()))?;
            (Scene::from_toml_str(&text, &path.display().to_string())?, path.display().to_string(), text)
        }
        None => (Scene::default_flow_scene(), "circle.toml".to_string(), scene::DEFAULT_FLOW_SCENE_TOML.to_string()),
    })
}

fn run_flow(
    scene_path: Option<PathBuf>,
    json: bool,
    iterations: Option<u64>,
    quiet: bool,
    output: Option<Output>,
) -> Result<ExitCode> {
    let (scene, name, text) = load_flow_scene(scene_path.as_deref())?;
    let out = output.map(|o| (o.path.unwrap_or_else(|| default_recording_name(scene_path.as_deref())), o.force));
    // Refuse early, before the preparation; the file is created without clobbering later.
    if let Some((path, false)) = &out
        && path.exists()
    {
        bail!("`{}` exists; use --force to overwrite it", path.display());
    }
    let mut spec = scene.flow_spec();
    let transient_requested = spec.transient;
    if let Some(n) = iterations {
        spec.iterations = usize::try_from(n).context("--iterations is too large")?;
        // Keep the spec consistent (transient below iterations) for the flow too.
        spec.transient = effective_transient(spec.transient, spec.iterations);
    }
    let stop = Stop::install()?;
    let start = Instant::now();
    let mut progress = Progress::new(quiet, spec.iterations);
    let prepared = no_panic("preparing the flow", || Flow::prepare(&spec)).and_then(|r| Ok(r?));
    let mut flow = match prepared {
        Ok(flow) => flow,
        Err(e) => {
            progress.bar.finish_and_clear();
            return Err(e.context(format!("cannot prepare the flow of scene `{name}`")));
        }
    };
    let mut recorder = match &out {
        Some((path, force)) => {
            let settings = scene.recording_settings();
            let topics = recording::session::topics(&settings, flow.net.obstacle.is_some());
            let info = recording::session::run_info(&recording::session::RunInfoParts {
                command: "run",
                scene: &scene,
                scene_name: &name,
                scene_toml: &text,
                net: &flow.net,
                iterations: spec.iterations,
                transient: spec.transient,
                topics: &topics,
            });
            let mut rec = RunRecorder::create(path, *force, &info, recording::session::start_metadata(&info))
                .inspect_err(|_| progress.bar.finish_and_clear())?;
            rec.start(&flow).inspect_err(|_| progress.bar.finish_and_clear())?;
            Some(rec)
        }
        None => None,
    };
    let prepare_seconds = start.elapsed().as_secs_f64();
    progress.start_iterations();
    let mut records = Vec::with_capacity(spec.iterations);
    let done = iterate(&mut flow, spec.iterations, &name, &mut recorder, &mut records, &mut progress, &stop);
    progress.bar.finish_and_clear();
    let report = RunSummary {
        name,
        obstacle: scene.obstacle.as_ref().map(|o| o.shape.kind()),
        transient_requested,
        recording: out.map(|(path, _)| path),
    };
    report.finish(json, &spec, start, prepare_seconds, &records, flow, recorder, done)
}

/// The report of a run (or of a resumed one), printed when its iterations are over.
struct RunSummary {
    name: String,
    obstacle: Option<&'static str>,
    transient_requested: usize,
    /// The recording as the user knows it (a resume writes a temporary file renamed to it).
    recording: Option<PathBuf>,
}

impl RunSummary {
    /// Print the summary, close the recording, and tell how the run ended: the exit status is 0
    /// for a complete run, 1 for a failure, 128 + the signal for an interrupted one.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        self,
        json: bool,
        spec: &foamflow::flow::FlowSpec,
        start: Instant,
        prepare_seconds: f64,
        records: &[IterationRecord],
        flow: Flow,
        recorder: Option<RunRecorder>,
        done: Iterated,
    ) -> Result<ExitCode> {
        let Iterated { failure, interrupted } = done;
        let count = records.len();
        let transient = effective_transient(spec.transient, count);
        if transient != self.transient_requested && count >= 2 {
            eprintln!(
                "note: only {count} iterations done, too few to average after run.transient = {}: \
                 averaging after the first {transient} instead",
                self.transient_requested
            );
        }
        let (summary, summary_error) = match Summary::of(records, transient) {
            Ok(s) => (Some(s), None),
            Err(e) => (None, Some(e)),
        };
        let interrupted_message = interrupted.map(|sig| {
            format!("interrupted by {} after iteration {} of {}", signal_name(sig), flow.iteration(), spec.iterations)
        });
        let report = RunReport {
            scene: self.name,
            obstacle: self.obstacle,
            iterations_requested: spec.iterations,
            iterations_done: flow.iteration(),
            transient_requested: self.transient_requested,
            prepare_seconds,
            wall_seconds: start.elapsed().as_secs_f64(),
            error: failure.as_ref().map(|e| messages(e).join(": ")).or(interrupted_message.clone()),
            summary,
            summary_error: summary_error.as_ref().map(|e| e.to_string()),
        };
        let mut out = std::io::stdout().lock();
        if json {
            serde_json::to_writer(&mut out, &report).context("cannot write the report")?;
            writeln!(out).context("cannot write the report")?;
        } else {
            report.write_text(&mut out).context("cannot write the report")?;
        }
        out.flush().context("cannot write the report")?;
        let ending = match (&failure, &interrupted_message) {
            (Some(e), _) => Ending::Failed(messages(e).join(": ")),
            (None, Some(m)) => Ending::Interrupted(m.clone()),
            (None, None) => Ending::Complete,
        };
        let busy = match recorder {
            Some(rec) => Some(no_panic("closing the recording", || rec.finish(&flow, &ending, spec.iterations))??),
            None => None,
        };
        let closed = self.recording;
        if let (Some(path), Some(busy)) = (&closed, busy) {
            eprintln!("recorded to {} ({:.3} s of the run spent recording)", path.display(), busy.as_secs_f64());
        }
        match (failure, interrupted, summary_error) {
            (Some(e), _, _) => {
                if let Some(path) = &closed {
                    eprintln!(
                        "the recording is closed; `foamflow resume {}` retries from its last checkpoint",
                        path.display()
                    );
                }
                Err(e)
            }
            (None, Some(sig), _) => {
                eprintln!("foamflow: {}", interrupted_message.unwrap_or_default());
                if let Some(path) = &closed {
                    eprintln!(
                        "foamflow: the recording {} is closed (summary and index written); continue with `foamflow resume {}`",
                        path.display(),
                        path.display()
                    );
                }
                Ok(ExitCode::from((128 + sig) as u8))
            }
            (None, None, Some(e)) => Err(anyhow::Error::new(e).context("no summary of the run")),
            (None, None, None) => Ok(ExitCode::SUCCESS),
        }
    }
}

/// The records of the iterations up to `upto` as a recording's `/solver` and `/forces` hold
/// them (for the summary of a resumed run); `None` if it has no `/solver`.
fn records_from(rec: &Recording, upto: usize, with_obstacle: bool) -> Result<Option<Vec<IterationRecord>>> {
    use recording::proto;
    if !rec.topics().contains(&"/solver") || (with_obstacle && !rec.topics().contains(&"/forces")) {
        return Ok(None);
    }
    let solver: Vec<proto::SolverStats> = rec.decode("/solver").map_err(anyhow::Error::msg)?;
    let forces: Vec<proto::Forces> =
        if with_obstacle { rec.decode("/forces").map_err(anyhow::Error::msg)? } else { vec![] };
    let by_iteration: std::collections::HashMap<u32, &proto::Forces> =
        forces.iter().map(|f| (f.iteration, f)).collect();
    let out: Vec<IterationRecord> = solver
        .iter()
        .filter(|s| s.iteration as usize <= upto)
        .map(|s| recording::convert::record_from(s, by_iteration.get(&s.iteration).copied()))
        .collect();
    Ok((out.len() == upto).then_some(out))
}

fn resume(file: &Path, iterations: Option<u64>, json: bool, quiet: bool) -> Result<ExitCode> {
    use prost::Message;
    use recording::proto;
    let old = Recording::read(file)?;
    let format = |reason: String| anyhow::anyhow!("cannot resume `{}`: {reason}", file.display());
    let run = old.topic(recording::RUN_TOPIC).next().ok_or_else(|| format("it has no `/run` message".into()))?;
    let info = proto::RunInfo::decode(&run.data[..]).map_err(|e| format(format!("its `/run` message: {e}")))?;
    if info.command != "run" {
        return Err(format(format!("it records `foamflow {}`, not a run", info.command)));
    }
    let scene = Scene::from_toml_str(&info.scene_toml, &info.scene_name)
        .with_context(|| format!("cannot resume `{}`: its scene", file.display()))?;
    let reached = old.messages.iter().map(|m| m.iteration()).max().unwrap_or(0);
    let checkpoints: Vec<proto::Checkpoint> = old.decode("/checkpoint").map_err(format)?;
    let Some(checkpoint) = checkpoints.into_iter().rfind(|c| c.iteration as usize <= reached) else {
        return Err(format("it has no checkpoint (record the `checkpoint` topic to be able to resume)".into()));
    };
    let requested = match iterations {
        Some(n) => usize::try_from(n).context("--iterations is too large")?,
        None => info.iterations as usize,
    };
    let complete =
        old.complete && old.metadata("foamflow.end").is_some_and(|m| m.get("status").is_some_and(|s| s == "complete"));
    if complete && reached >= requested {
        bail!(
            "`{}` is a complete run of {reached} iterations: nothing to resume (use --iterations N with N > {reached} to extend it)",
            file.display()
        );
    }
    if requested < reached {
        bail!("--iterations {requested} is below the {reached} iterations `{}` already holds", file.display());
    }
    let mut spec = scene.flow_spec();
    spec.iterations = requested;
    spec.transient = if requested == info.iterations as usize {
        info.transient as usize
    } else {
        effective_transient(scene.run_settings().transient, requested)
    };
    let stop = Stop::install()?;
    let start = Instant::now();
    let mut progress = Progress::new(quiet, requested);
    let mut flow = no_panic("preparing the flow", || Flow::prepare(&spec))
        .and_then(|r| Ok(r?))
        .inspect_err(|_| progress.bar.finish_and_clear())
        .with_context(|| format!("cannot prepare the flow of scene `{}`", info.scene_name))?;
    let state = recording::convert::state_from(&checkpoint, &flow.net).map_err(|e| format(e.to_string()))?;
    flow.restore(state).map_err(|e| format(e.to_string()))?;
    let c = flow.iteration();
    // The file beside the original, renamed over it once it holds at least as much.
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file.file_name().context("the recording is not a file name")?);
    tmp_name.push(format!(".resume-{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let info = proto::RunInfo { iterations: requested as u32, transient: spec.transient as u32, ..info };
    let metadata = old.metadata("foamflow").cloned().unwrap_or_default();
    let mut rec = RunRecorder::create(&tmp, false, &info, metadata)?;
    let boundary = recording::writer::log_time(c);
    let (earlier, later): (Vec<_>, Vec<_>) = old.messages.iter().cloned().partition(|m| m.log_time <= boundary);
    rec.copy(&earlier, &later)?;
    rec.resumed_from = Some(c);
    let mut records = match records_from(&old, c, flow.net.obstacle.is_some())? {
        Some(r) => r,
        None => {
            eprintln!(
                "note: `{}` lacks `/solver` or `/forces` before iteration {c}: the summary covers the resumed iterations only",
                file.display()
            );
            Vec::new()
        }
    };
    let prepare_seconds = start.elapsed().as_secs_f64();
    progress.start_iterations();
    progress.bar.set_position(c as u64);
    if !quiet {
        eprintln!("resuming `{}` from its checkpoint at iteration {c} (it reached {reached})", file.display());
    }
    let mut recorder = Some(rec);
    let done = iterate(&mut flow, requested, &info.scene_name, &mut recorder, &mut records, &mut progress, &stop);
    progress.bar.finish_and_clear();
    let mut rec = recorder.expect("still recording");
    if !rec.mismatches.is_empty() {
        eprintln!(
            "warning: {} regenerated messages differ from the recorded ones (first: {})",
            rec.mismatches.len(),
            rec.mismatches[0]
        );
    }
    let reached_again = flow.iteration() >= reached;
    rec.mismatches.clear();
    let report = RunSummary {
        name: info.scene_name.clone(),
        obstacle: scene.obstacle.as_ref().map(|o| o.shape.kind()),
        transient_requested: spec.transient,
        recording: Some(file.to_path_buf()),
    };
    // The resumed file replaces the original only if it has everything the original had.
    let tmp_path = tmp.clone();
    let code = report.finish(json, &spec, start, prepare_seconds, &records, flow, Some(rec), done);
    if reached_again && tmp_path.exists() {
        std::fs::rename(&tmp_path, file)
            .with_context(|| format!("cannot rename `{}` to `{}`", tmp_path.display(), file.display()))?;
        eprintln!("`{}` now holds the resumed run", file.display());
    } else if tmp_path.exists() {
        let _ = std::fs::remove_file(&tmp_path);
        eprintln!("`{}` is unchanged (the resumed run stopped before reaching iteration {reached})", file.display());
    }
    code
}

fn run(cli: Cli) -> Result<ExitCode> {
    let done = |r: Result<()>| r.map(|()| ExitCode::SUCCESS);
    match cli.command {
        Command::Relax { scene, json, output, force } => done(relax(scene, json, output, force)),
        Command::Run { scene, json, iterations, quiet, output, force, no_record } => {
            let output = (!no_record).then_some(Output { path: output, force });
            run_flow(scene, json, iterations, quiet, output)
        }
        Command::Resume { file, iterations, json, quiet } => resume(&file, iterations, json, quiet),
        Command::ExportEvolver { scene, output, segments, force } => {
            done(export_evolver(scene, output, segments, force))
        }
        Command::Bench { sizes, repeats, json } => done(bench(&sizes, repeats, json)),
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

/// The messages of an error and its causes, leaving out a cause that its predecessor's message
/// already quotes (errors such as `iteration 3 failed: {source}` that also expose the source).
fn messages(err: &anyhow::Error) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for cause in err.chain() {
        let message = cause.to_string();
        if !out.last().is_some_and(|previous| previous.ends_with(&message)) {
            out.push(message);
        }
    }
    out
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            let messages = messages(&err);
            eprintln!("error: {}", messages[0]);
            for cause in &messages[1..] {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foamflow::forces::ObstacleForces;
    use foamflow::topology::PassCounts;

    fn record(iteration: usize, with_obstacle: bool) -> IterationRecord {
        let drag = 2.0 + (iteration as f64 * 0.7).sin();
        IterationRecord {
            iteration,
            forces: with_obstacle.then(|| ObstacleForces {
                network: [0.7 * drag, 0.01],
                pressure_paper: [0.3 * drag, -0.02],
                pressure_exact: [0.3 * drag, -0.02],
                drag,
                lift: -0.01,
                drag_paper: drag,
                lift_paper: -0.01,
                torque_network: 0.0,
                torque_pressure: 1e-3,
                torque: 1e-3,
            }),
            push_pressure_jump: drag / 0.8,
            momentum_residual: with_obstacle.then_some(2e-12),
            topology: PassCounts { t1: iteration % 2, foot_on: 0, foot_off: 1, pinch_off: 0, events: Vec::new() },
            pieces: 1,
            newton_steps: 5,
            energy: 45.1,
            force_residual: 1e-11,
            area_residual: 1e-14,
            seconds: 0.04,
            ..Default::default()
        }
    }

    fn report(with_obstacle: bool) -> RunReport {
        let records: Vec<IterationRecord> = (1..=40).map(|i| record(i, with_obstacle)).collect();
        RunReport {
            scene: "scenes/x.toml".into(),
            obstacle: with_obstacle.then_some("circle"),
            iterations_requested: 40,
            iterations_done: 40,
            transient_requested: 10,
            prepare_seconds: 0.5,
            wall_seconds: 2.1,
            error: None,
            summary: Some(Summary::of(&records, 10).unwrap()),
            summary_error: None,
        }
    }

    #[test]
    fn the_text_report_lists_every_quantity() {
        let mut out = Vec::new();
        report(true).write_text(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        for needle in [
            "scene:       scenes/x.toml (circle)",
            "iterations:  40 of 40",
            "averaged:    iterations 11 to 40 (30; transient 10)",
            "momentum:    max |W * push pressure jump - drag| = 2.000e-12",
            "drag (paper)",
            "pressure lift (paper)",
            "torque",
            "T1s per iteration",
            " ± ",
        ] {
            assert!(text.contains(needle), "`{needle}` missing in:\n{text}");
        }
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");

        let mut out = Vec::new();
        report(false).write_text(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.contains("(no obstacle)") && text.contains("no obstacle: no forces."), "{text}");
        assert!(!text.contains("drag (paper)") && !text.contains("momentum:"), "{text}");
    }

    #[test]
    fn the_json_report_has_the_fields() {
        let v = serde_json::to_value(report(true)).unwrap();
        assert_eq!(v["scene"], "scenes/x.toml");
        assert_eq!(v["iterations_done"], 40);
        assert!(v["wall_seconds"].is_f64() && v["error"].is_null());
        let drag = &v["summary"]["forces"]["drag"];
        for key in ["mean", "std", "stderr", "stderr_naive"] {
            assert!(drag[key].as_f64().is_some_and(f64::is_finite), "{key}: {drag}");
        }
        assert_eq!(drag["count"], 30);
    }

    #[test]
    fn short_runs_average_their_second_half() {
        assert_eq!(effective_transient(600, 1500), 600);
        assert_eq!(effective_transient(600, 602), 600);
        assert_eq!(effective_transient(600, 601), 300);
        assert_eq!(effective_transient(20, 5), 2);
        assert_eq!(effective_transient(0, 1), 0);
        assert_eq!(effective_transient(usize::MAX, 3), 1);
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(2.0345678), "2.03457");
        assert_eq!(fmt_num(-45.123456), "-45.1235");
        assert_eq!(fmt_num(0.0123456), "0.0123456");
        assert_eq!(fmt_num(3.2e-12), "3.2000e-12");
        assert_eq!(fmt_num(1.5e7), "1.5000e7");
    }

    #[test]
    fn quoted_causes_are_not_repeated() {
        #[derive(Debug, thiserror::Error)]
        #[error("iteration 3 failed: {source}")]
        struct Outer {
            source: std::io::Error,
        }
        let inner = std::io::Error::other("no convergence");
        let e = anyhow::Error::new(Outer { source: inner }).context("the run stopped");
        assert_eq!(messages(&e), ["the run stopped", "iteration 3 failed: no convergence"]);
        let e = anyhow::anyhow!("cause").context("context");
        assert_eq!(messages(&e), ["context", "cause"]);
    }

    #[test]
    fn a_panic_becomes_an_error() {
        let e = no_panic("iteration 7", || -> usize { panic!("boom") }).unwrap_err();
        assert_eq!(e.to_string(), "internal error (a bug) in iteration 7: boom");
        assert_eq!(no_panic("x", || 3).unwrap(), 3);
    }
}
