//! Sweeps: many runs of one base scene with some keys varied (a grid of values, and lists varied
//! together), run N at a time as child processes, resumable, and collected into one table with
//! ensemble statistics over foams (docs/sweeps.md).
//!
//! `mod.rs` holds the sweep file's TOML types (serde + schemars: `schemas/sweep.schema.json`) and
//! its loading; `expand` turns it into named cases, each a validated scene; `state` reads what a
//! sweep folder holds for a case (pending, running, done, interrupted, failed); `local` runs the
//! cases on this machine; `slurm` submits them as a Slurm job array and runs one task; `collect` reads the recordings into the table.
pub mod collect;
pub mod expand;
pub mod local;
pub mod slurm;
pub mod state;

pub use expand::{Case, Expanded, expand};
pub use state::RunState;

use crate::scene::{SceneError, Topic};
use schemars::JsonSchema;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Most runs a sweep may expand into: each run is a process and a few files, and 10,000 is two
/// orders beyond the paper's whole study (about 100 runs per figure).
pub const MAX_RUNS: usize = 10_000;

/// Longest sweep name (a folder name).
pub const MAX_NAME: usize = 100;

/// A sweep file: a base scene, the keys to vary and the settings every run shares.
///
/// Keys are scene key paths (`obstacle.area_ratio`, `foam.seed`, `run.area_step`), written
/// quoted (`"foam.seed" = ...`) or as dotted keys; each is checked against the scene schema.
#[derive(Clone, Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "foamflow sweep")]
pub struct SweepFile {
    /// Name of the sweep: the default output folder (in the current directory). Letters,
    /// digits, `.`, `_` and `-`, not starting with `.`; at most 100 characters. Required.
    pub name: String,
    /// The base scene every run starts from. Required: exactly one of `file`, `embedded`,
    /// `scene`.
    pub base: Base,
    /// Keys varied as a grid: every combination of their values is a run. Each value is a list
    /// (`"obstacle.area_ratio" = [2, 4]`, `"obstacle.shape" = [{ kind = "circle" }, { kind =
    /// "diamond" }]`) or an inclusive integer range (`"foam.seed" = { range = [1, 3] }`, with an
    /// optional `step`). Optional.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, GridValues>")]
    pub grid: toml::Table,
    /// Keys varied together: lists of one length, the k-th values of every list make one case
    /// (`"obstacle.shape" = [...]`, `"obstacle.area_ratio" = [...]`). Combined with every point
    /// of the grid. Optional.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, Vec<serde_json::Value>>")]
    pub zip: toml::Table,
    /// Values set in every run (`"run.iterations" = 300`); a table is merged key by key (to
    /// replace a whole table such as an obstacle shape, give it as a one-value grid). Optional.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, serde_json::Value>")]
    pub fixed: toml::Table,
    /// What every run records: it replaces the base scene's `[recording]`. Optional; its keys
    /// default to what the sweep's analysis and resuming need.
    #[serde(default)]
    pub recording: SweepRecording,
}

/// A grid key's values (for the schema).
#[derive(JsonSchema)]
#[serde(untagged)]
#[allow(dead_code)]
pub enum GridValues {
    /// The values, in order.
    List(Vec<serde_json::Value>),
    /// An inclusive integer range.
    Range(RangeSpec),
}

/// `{ range = [first, last], step = k }`: first, first + k, ... up to last (inclusive).
#[derive(JsonSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct RangeSpec {
    /// First and last value, integers.
    pub range: [i64; 2],
    /// Step, a positive integer. Default: 1.
    pub step: Option<i64>,
}

/// The base scene of a sweep.
#[derive(Clone, Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Base {
    /// A scene file, relative to the sweep file's folder (`"../scenes/small-flow.toml"`).
    pub file: Option<PathBuf>,
    /// A scene embedded in the binary: `"circle"` (`scenes/circle.toml`, the paper's set-up) or
    /// `"default"` (`scenes/default.toml`, no obstacle).
    pub embedded: Option<EmbeddedScene>,
    /// A scene written in the sweep file itself (`[base.scene.channel]`, ...).
    #[schemars(with = "Option<crate::scene::Scene>")]
    pub scene: Option<toml::Table>,
}

/// The embedded scenes a sweep can start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum EmbeddedScene {
    Circle,
    Default,
}

fn default_topics() -> Vec<Topic> {
    vec![Topic::Frame, Topic::Forces, Topic::Solver, Topic::Events, Topic::Checkpoint]
}
fn default_frame_every() -> usize {
    100
}
fn default_checkpoint_every() -> usize {
    crate::flow::DEFAULT_CHECKPOINT_EVERY
}

/// The `[recording]` of every run of a sweep. `collect` needs `forces` and `solver`, a sweep
/// resumes from `checkpoint`; a frame every 100 iterations keeps fields possible at about a
/// hundredth of the disk of every frame.
#[derive(Clone, Debug, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepRecording {
    /// Topics to record (as in a scene); must hold `"forces"`, `"solver"` and `"checkpoint"`.
    /// Default: all five.
    #[serde(default = "default_topics")]
    pub topics: Vec<Topic>,
    /// A frame every this many iterations (and the first and last). Default: 100; at least 1.
    #[serde(default = "default_frame_every")]
    pub frame_every: usize,
    /// A checkpoint every this many iterations (resuming starts from the last). Default: 100;
    /// at least 1.
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: usize,
}

impl Default for SweepRecording {
    fn default() -> Self {
        SweepRecording {
            topics: default_topics(),
            frame_every: default_frame_every(),
            checkpoint_every: default_checkpoint_every(),
        }
    }
}

/// Why a sweep cannot be expanded, run, shown or collected.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("cannot read sweep file `{}`", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("sweep file `{}` is larger than {limit} bytes: not a sweep", path.display())]
    TooLarge { path: PathBuf, limit: u64 },
    #[error("sweep `{file}`: {location}{message}")]
    Parse { file: String, location: String, message: String },
    /// A problem of the sweep file itself, named by its key.
    #[error("sweep `{file}`: {key}: {message}")]
    Invalid { file: String, key: String, message: String },
    #[error("sweep `{file}`: the base scene")]
    Base {
        file: String,
        #[source]
        source: Box<SceneError>,
    },
    /// A case whose scene is not valid: the case's name and values, and the scene's error.
    #[error("sweep `{file}`, case `{case}` ({values})")]
    Case {
        file: String,
        case: String,
        values: String,
        #[source]
        source: Box<SceneError>,
    },
    #[error("sweep `{file}` expands into {runs} runs, more than the limit of {limit}", limit = MAX_RUNS)]
    TooMany { file: String, runs: String },
    #[error("cannot use the sweep folder `{}`", dir.display())]
    Folder {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "`{}` differs from case `{case}` of the sweep as it now expands (the sweep or its base scene changed): \
         write the sweep to another folder with -o, or remove the folder",
        path.display()
    )]
    Changed { path: PathBuf, case: String },
    #[error("another `foamflow sweep` is running in `{}` (it holds `{}`)", dir.display(), lock.display())]
    Busy { dir: PathBuf, lock: PathBuf },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error(transparent)]
    Slurm(#[from] slurm::SlurmError),
    #[error("cannot start `{}`", exe.display())]
    Spawn {
        exe: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read `{}`", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl SweepFile {
    /// Parse a sweep file's text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<SweepFile, SweepError> {
        toml::from_str(text).map_err(|e| {
            let location = e.span().map_or(String::new(), |span| {
                let (line, column) = crate::scene::line_column(text, span.start);
                format!("line {line}, column {column}: ")
            });
            SweepError::Parse { file: file.to_string(), location, message: e.message().trim_end().to_string() }
        })
    }
}

/// A sweep file read from disk, with the folder its relative paths start from.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub file: SweepFile,
    /// The path as given, for messages.
    pub path: PathBuf,
}

/// Read and parse the sweep file at `path` (at most [`crate::scene::MAX_SCENE_BYTES`]).
pub fn load(path: &Path) -> Result<Loaded, SweepError> {
    let text = crate::scene::read_scene_file(path).map_err(|e| match e {
        SceneError::TooLarge { path, limit } => SweepError::TooLarge { path, limit },
        SceneError::Io { path, source } => SweepError::Read { path, source },
        other => SweepError::Read { path: path.to_path_buf(), source: std::io::Error::other(other.to_string()) },
    })?;
    let file = SweepFile::from_toml_str(&text, &path.display().to_string())?;
    Ok(Loaded { file, path: path.to_path_buf() })
}

/// The default folder of a sweep's runs: its name, in the current directory.
pub fn default_dir(name: &str) -> PathBuf {
    PathBuf::from(name)
}

/// The JSON schema of sweep files, pretty-printed, with a final newline: exactly the content of
/// `schemas/sweep.schema.json`.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(SweepFile);
    let mut text = serde_json::to_string_pretty(&schema).expect("a schema serialises to JSON");
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regenerate with `FOAMFLOW_BLESS=1 cargo test schema` or
    /// `cargo run -- sweep schema > schemas/sweep.schema.json`.
    #[test]
    fn committed_sweep_schema_is_up_to_date() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/sweep.schema.json");
        let fresh = json_schema();
        if std::env::var_os("FOAMFLOW_BLESS").is_some() {
            std::fs::write(&path, &fresh).unwrap();
            return;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == fresh,
            "{} is stale or missing: regenerate it with `cargo run -- sweep schema > schemas/sweep.schema.json` \
             or `FOAMFLOW_BLESS=1 cargo test schema`, and commit it",
            path.display()
        );
    }
}
