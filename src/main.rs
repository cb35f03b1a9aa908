//! The `foamflow` command line.
use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use foamflow::diagnostics::{self, Residuals};
use foamflow::scene::{self, Scene};
use foamflow::{generate, solver};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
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
    /// Print the JSON schema of scene files (the content of schemas/scene.schema.json).
    Schema,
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
    /// Largest |area - target| / mean area reported by the solver.
    area_residual: f64,
    newton_steps: usize,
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
        writeln!(out, "T1s:               {}", self.t1_count)?;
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
        t1_count: report.t1_count,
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Relax { scene, json } => relax(scene, json),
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
