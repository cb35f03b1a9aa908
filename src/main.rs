//! The `foamflow` command line.
use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use foamflow::diagnostics::{self, Residuals};
use foamflow::evolver::{self, ExportOptions};
use foamflow::scene::{self, Scene};
use foamflow::{generate, solver};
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

fn relax(scene_path: Option<PathBuf>, json: bool) -> Result<()> {
    let (scene, name) = match &scene_path {
        Some(path) => (Scene::load(path)?, path.display().to_string()),
        None => (Scene::default_scene(), scene::DEFAULT_SCENE_NAME.to_string()),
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
    let (scene, name) = match &scene_path {
        Some(path) => (Scene::load(path)?, path.display().to_string()),
        None => (Scene::default_scene(), scene::DEFAULT_SCENE_NAME.to_string()),
    };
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Relax { scene, json } => relax(scene, json),
        Command::ExportEvolver { scene, output, segments, force } => export_evolver(scene, output, segments, force),
        Command::Bench { sizes, repeats, json } => bench(&sizes, repeats, json),
        Command::Schema => {
            let mut out = std::io::stdout().lock();
            out.write_all(scene::json_schema().as_bytes()).and_then(|()| out.flush()).context("cannot write the schema")
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
