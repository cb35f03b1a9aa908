//! The `foamreplay` command line: `view`, `shot`, `stats`, `field`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use foamreplay::colouring::ColourBy;
use foamreplay::field::{FieldOptions, Quantity, RestTexture, field};
use foamreplay::histogram::{Histograms, PLOT_FILES};
use foamreplay::layers::Layer;
use foamreplay::series::{self, McapFile, Series};
use foamreplay::shot::Look;
use foamreplay::stats::Report;
use foamreplay::view::{self, Options, Target};

#[derive(Parser)]
#[command(
    name = "foamreplay",
    version,
    about = "Replay a foamflow MCAP recording in the rerun viewer, and summarise it"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Open the run in the rerun viewer (spawned, or `--connect` to a running one), or `--save` it
    /// as an .rrd file.
    View {
        file: PathBuf,
        /// Write a rerun recording (.rrd) instead of opening a viewer.
        #[arg(long, value_name = "RUN.rrd", conflicts_with = "connect")]
        save: Option<PathBuf>,
        /// Stream to a running viewer (default URL: rerun+http://127.0.0.1:9876/proxy).
        #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = rerun::DEFAULT_CONNECT_URL)]
        connect: Option<String>,
        /// The port of the viewer to spawn: a viewer already listening there is streamed to
        /// instead of starting another (rerun's default port 9876).
        #[arg(long, value_name = "PORT", default_value_t = 9876, conflicts_with_all = ["save", "connect"])]
        port: u16,
        /// Send every N-th frame only.
        #[arg(long, value_name = "N", default_value_t = 1)]
        frame_step: usize,
        /// Open at this iteration: everything after it is left out (rerun's time cursor cannot
        /// be set from outside).
        #[arg(long, value_name = "N")]
        iteration: Option<u32>,
        /// What the bubbles are coloured by.
        #[arg(long, value_enum, default_value_t = ColourBy::Pressure)]
        colour_by: ColourBy,
        /// Field layers drawn over the foam, comma-separated: velocity (arrows), strain (texture
        /// ellipses), t1 (T1 events, fading).
        #[arg(long, value_enum, value_delimiter = ',', value_name = "LAYER,...")]
        layers: Vec<Layer>,
        /// Overwrite an existing --save file.
        #[arg(long)]
        force: bool,
    },
    /// A screenshot of the viewer at one iteration, taken by a headless rerun viewer (needs the
    /// rerun CLI and a Vulkan driver, no display).
    Shot {
        file: PathBuf,
        /// The iteration shown (default: the last): its frame, and the series up to it.
        #[arg(long, value_name = "N")]
        iteration: Option<u32>,
        /// The PNG to write (default: the recording's name with `-shot.png`).
        #[arg(short, long, value_name = "SHOT.png")]
        output: Option<PathBuf>,
        /// The viewer's window size.
        #[arg(long, value_name = "WIDTHxHEIGHT", default_value = "1280x800", value_parser = foamreplay::shot::parse_size)]
        size: (u32, u32),
        /// What the bubbles are coloured by.
        #[arg(long, value_enum, default_value_t = ColourBy::Pressure)]
        colour_by: ColourBy,
        /// Field layers drawn over the foam, comma-separated: velocity (arrows), strain (texture
        /// ellipses), t1 (T1 events, fading).
        #[arg(long, value_enum, value_delimiter = ',', value_name = "LAYER,...")]
        layers: Vec<Layer>,
        /// Overwrite an existing output.
        #[arg(long)]
        force: bool,
    },
    /// Averages after the transient with blocked standard errors, T1 rate and avalanches, energy,
    /// solver convergence.
    Stats {
        file: PathBuf,
        /// Iterations to discard (default: the scene's `run.transient`).
        #[arg(long, value_name = "N")]
        transient: Option<u32>,
        /// One JSON object on stdout.
        #[arg(long, conflicts_with = "csv")]
        json: bool,
        /// CSV on stdout: one row per quantity.
        #[arg(long)]
        csv: bool,
        /// Also draw the histograms (bubble pressure, side number, avalanche size, T1 rate
        /// against iteration) as PNGs into DIR (created if missing).
        #[arg(long, value_name = "DIR")]
        plots: Option<PathBuf>,
        /// Overwrite existing PNGs in the --plots directory.
        #[arg(long, requires = "plots")]
        force: bool,
    },
    /// A continuum field averaged after the transient on a grid of boxes (pressure, velocity,
    /// texture and elastic strain, T1 density, side number), as CSV and a PNG map.
    Field {
        file: PathBuf,
        /// The quantity to map.
        #[arg(short, long, value_enum, default_value_t = Quantity::Pressure)]
        quantity: Quantity,
        /// Iterations to discard (default: the scene's `run.transient`).
        #[arg(long, value_name = "N")]
        transient: Option<u32>,
        /// Boxes along the channel (default: 80 for pressure and sides, 25 for the others).
        #[arg(long)]
        nx: Option<usize>,
        /// Boxes across it (default: square boxes).
        #[arg(long)]
        ny: Option<usize>,
        /// Pixels per box in the PNG (default: a map about 640 pixels wide).
        #[arg(long)]
        pixels: Option<usize>,
        /// The rest texture of `texture`'s elastic strain, from the first frame: one isotropic
        /// texture (default) or each row of boxes' own (takes out the walls' layering).
        #[arg(long, value_enum)]
        rest: Option<RestTexture>,
        /// Output prefix: writes PREFIX.csv and PREFIX.png (default: the recording's name with
        /// `-QUANTITY`, in the current directory).
        #[arg(short, long, value_name = "PREFIX")]
        output: Option<PathBuf>,
        /// Overwrite existing output files.
        #[arg(long)]
        force: bool,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

/// The notes of ignored channels, and a warning if the file is not complete (saying whether
/// every message was read all the same).
fn warn_incomplete(status: &series::ReadStatus, file: &Path, what: &str) {
    for note in &status.notes {
        eprintln!("note: {}: {note}", file.display());
    }
    if !status.complete() {
        eprintln!("warning: {}: {}", file.display(), series::describe(status, what));
    }
}

/// The PNG paths of `stats --plots DIR`, DIR created if missing; an error if DIR cannot be a
/// directory or a PNG exists (without `force`), before anything is computed.
fn plot_paths(dir: &Path, force: bool) -> Result<Vec<PathBuf>> {
    if dir.exists() && !dir.is_dir() {
        bail!("--plots {}: exists and is not a directory", dir.display());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("--plots {}: cannot create the directory", dir.display()))?;
    let paths: Vec<PathBuf> = PLOT_FILES.iter().map(|f| dir.join(f)).collect();
    for p in &paths {
        foamfiles::refuse_existing(p, force)?;
    }
    Ok(paths)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Shot { file, iteration, output, size, colour_by, layers, force } => {
            let out = output.unwrap_or_else(|| {
                let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("run".into());
                PathBuf::from(format!("{stem}-shot.png"))
            });
            foamfiles::refuse_existing(&out, force)?;
            let mcap = McapFile::open(&file)?;
            let start = std::time::Instant::now();
            let (png, sent) =
                foamreplay::shot::shot(&mcap, iteration, size, Look { colour_by, layers }, &std::env::temp_dir())?;
            foamfiles::write_new(&out, &png, force)?;
            eprintln!(
                "shot iteration {} ({}x{} window) in {:.2} s; wrote {}",
                sent.last_frame.unwrap_or(0),
                size.0,
                size.1,
                start.elapsed().as_secs_f64(),
                out.display()
            );
        }
        Command::View { file, save, connect, port, frame_step, iteration, colour_by, layers, force } => {
            if frame_step == 0 {
                bail!("--frame-step must be at least 1");
            }
            // A save is written under a temporary name beside the output and put in place once
            // the viewer's stream has been flushed, holding the output's name meanwhile.
            let mut saving = None;
            let target = match (&save, connect) {
                (Some(path), _) => {
                    let lock = foamfiles::OutputLock::acquire(path)?;
                    foamfiles::refuse_existing(path, force)?;
                    let tmp = foamfiles::Temporary::new(path, "tmp")?;
                    let target = Target::Save(tmp.path().to_path_buf());
                    saving = Some((lock, tmp));
                    target
                }
                (None, Some(url)) => Target::Connect(url),
                (None, None) => Target::Spawn { port },
            };
            let mcap = McapFile::open(&file)?;
            let start = std::time::Instant::now();
            let sent = view::view(
                &mcap,
                &Options { target, frame_step, until: iteration, last_frame_only: false, colour_by, layers },
            )?;
            if let (Some(path), Some((_lock, tmp))) = (&save, saving) {
                tmp.place(path, force)?;
            }
            warn_incomplete(&sent.series_status, &file, "all topics");
            if sent.frames_status != sent.series_status {
                warn_incomplete(&sent.frames_status, &file, "frames");
            }
            eprintln!(
                "sent {} frames, {} force and {} solver messages, {} event messages in {:.2} s (bubbles coloured by {}: white at {}, saturating {} either side)",
                sent.frames,
                sent.forces,
                sent.solver,
                sent.events,
                start.elapsed().as_secs_f64(),
                sent.colouring.by.name(),
                foamreplay::number::plain(sent.colouring.centre, 4),
                foamreplay::number::plain(sent.colouring.half, 4)
            );
        }
        Command::Stats { file, transient, json, csv, plots, force } => {
            let outputs = match &plots {
                Some(dir) => plot_paths(dir, force)?,
                None => Vec::new(),
            };
            let mcap = McapFile::open(&file)?;
            let series = Series::read(&mcap)?;
            let mut report = Report::of(&series, &file.display().to_string(), transient)?;
            warn_incomplete(&series.status, &file, "all topics");
            if json || plots.is_some() {
                let h = Histograms::of(&mcap, &series, &report)?;
                if h.frames_status != series.status {
                    warn_incomplete(&h.frames_status, &file, "frames");
                }
                report.histograms = Some(h);
            }
            if let Some(h) = &report.histograms
                && !outputs.is_empty()
            {
                let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                let charts = h.charts(&name, &report);
                for (file_name, chart) in &charts {
                    let path = outputs.iter().find(|p| p.ends_with(file_name)).expect("a path for every plot");
                    foamfiles::write_new(path, &chart.png()?, force)?;
                    eprintln!("wrote {}", path.display());
                }
                for missing in PLOT_FILES.iter().filter(|f| !charts.iter().any(|(c, _)| c == *f)) {
                    eprintln!("note: no {missing}: nothing to count (no frame, T1 or /events in the window)");
                }
            }
            if let Some(n) = &report.note {
                eprintln!("note: {n}");
            }
            if let Some(w) = &report.warning {
                eprintln!("warning: {w}");
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else if csv {
                print!("{}", report.to_csv());
            } else {
                print!("{}", report.to_table());
            }
        }
        Command::Field { file, quantity, transient, nx, ny, pixels, rest, output, force } => {
            if rest.is_some() && quantity != Quantity::Texture {
                bail!("--rest is the rest texture of `-q texture`'s strain, not of `-q {}`", quantity.name());
            }
            let prefix = output.unwrap_or_else(|| {
                let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("run".into());
                PathBuf::from(format!("{stem}-{}", quantity.name()))
            });
            let csv_path = PathBuf::from(format!("{}.csv", prefix.display()));
            let png_path = PathBuf::from(format!("{}.png", prefix.display()));
            // Checked before the averaging, and again as each file is written.
            foamfiles::refuse_existing(&csv_path, force)?;
            foamfiles::refuse_existing(&png_path, force)?;
            let mcap = McapFile::open(&file)?;
            let start = std::time::Instant::now();
            let map =
                field(&mcap, &FieldOptions { quantity, transient, nx, ny, pixels, rest: rest.unwrap_or_default() })?;
            warn_incomplete(&map.status, &file, "frames");
            let png = map.png()?;
            foamfiles::write_new(&csv_path, map.to_csv().as_bytes(), force)?;
            foamfiles::write_new(&png_path, &png, force)?;
            let [what, window] = map.title();
            eprintln!(
                "{}: {what}; {window}; in {:.2} s; wrote {} and {}",
                quantity.name(),
                start.elapsed().as_secs_f64(),
                csv_path.display(),
                png_path.display()
            );
        }
    }
    Ok(())
}
