//! Scene files: what to simulate, as TOML.
//!
//! A scene is one TOML document whose top-level tables are sections, each its own struct:
//! `[channel]` and `[foam]` are required, `[solver]` and `[topology]` are optional (their keys
//! take documented defaults). Every struct denies unknown keys, so a misspelt key is an error that
//! names it, and every value is checked after parsing ([`Scene::validate`]): an impossible value is
//! an error naming its key path (`foam.bubbles = 1: need at least 2 bubbles`) and the file.
//!
//! New sections (obstacle, push, run, record, ...) are added as further optional fields of
//! [`Scene`], so existing scene files stay valid.
//!
//! The JSON schema in `schemas/scene.schema.json` is generated from these types
//! ([`json_schema`]); doc comments become its descriptions.
use crate::generate::{AreaDistribution, FoamSpec};
use crate::geometry::domain::{Domain, YBoundary};
use crate::solver::SolverOptions;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// The embedded default scene (`scenes/default.toml`).
pub const DEFAULT_SCENE_TOML: &str = include_str!("../scenes/default.toml");

/// Source name of the embedded default scene in messages.
pub const DEFAULT_SCENE_NAME: &str = "<embedded default scene>";

/// Most bubbles a scene may ask for (a guard against typos that would exhaust memory).
pub const MAX_BUBBLES: usize = 1_000_000;

/// A foamflow scene: the channel, the foam that fills it and how to relax it.
///
/// Lengths are in the scene's length unit (the paper's channel has length 1), areas in its
/// square, film tension in tension units (the paper: gamma = 1), energies in tension times length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "foamflow scene")]
pub struct Scene {
    /// The channel the foam flows in. Required.
    pub channel: Channel,
    /// The foam that fills the channel. Required.
    pub foam: Foam,
    /// Tolerances and limits of each relaxation. Optional: when absent, every key takes its
    /// default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Solver")]
    pub solver: Option<Solver>,
    /// Topological changes (T1 neighbour swaps). Optional: when absent, every key takes its
    /// default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Topology")]
    pub topology: Option<Topology>,
}

/// The channel: periodic in x, bounded in y by two free-slip walls (films meet them at 90
/// degrees) or periodic in y as well.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// Period of the channel in x (the flow direction), in length units. Required; must be
    /// positive. The paper: 1.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub length: f64,
    /// Width of the channel in y, in length units: the walls are at y = 0 and y = width, or, with
    /// `y_boundary = "periodic"`, the period in y. Required; must be positive. The paper: 0.8.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub width: f64,
    /// What bounds the channel in y: `"walls"` (free-slip walls at y = 0 and y = width) or
    /// `"periodic"` (a torus). Default: `"walls"`.
    #[serde(default)]
    pub y_boundary: YBoundaryKind,
}

/// The boundary of the channel in y.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum YBoundaryKind {
    /// Free-slip walls at y = 0 and y = width.
    #[default]
    Walls,
    /// Periodic in y with period `width`.
    Periodic,
}

fn default_seed() -> u64 {
    1
}
fn default_lloyd_steps() -> usize {
    2
}
fn default_gamma() -> f64 {
    1.0
}

/// The foam: a Voronoi tessellation of random seed points, smoothed by Lloyd steps, whose cells
/// become bubbles with target areas drawn from `areas` (scaled so they fill the channel).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Foam {
    /// Number of bubbles. Required; at least 2 and at most 1000000. The paper: 725 (about 22
    /// across the channel).
    #[schemars(range(min = 2, max = 1_000_000))]
    pub bubbles: usize,
    /// Seed of the random generator that places the Voronoi points; the same seed gives the same
    /// foam. Default: 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Number of Lloyd steps (move each point to its cell's centroid) before the cells become
    /// bubbles; more steps give more regular foams. Default: 2.
    #[serde(default = "default_lloyd_steps")]
    pub lloyd_steps: usize,
    /// Line tension of a film (twice the surface tension), in tension units. Default: 1; must be
    /// positive.
    #[serde(default = "default_gamma")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub gamma: f64,
    /// Distribution of the bubbles' target areas, as an inline table with a `kind` key.
    /// Default: `{ kind = "monodisperse" }`.
    #[serde(default)]
    pub areas: Areas,
}

/// Distribution of the bubbles' target areas. The areas are scaled so that they add up to the
/// area of the channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Areas {
    /// Every bubble has the same area: the channel area over the number of bubbles.
    Monodisperse {},
    /// Areas spread about their mean.
    Polydisperse {
        /// Relative spread of the areas (standard deviation over mean, dimensionless). Required;
        /// must be at least 0 (0 is monodisperse).
        #[schemars(range(min = 0))]
        spread: f64,
    },
    /// Two bubble sizes, small and large.
    Bidisperse {
        /// Area of a large bubble over the area of a small one (dimensionless). Required; must be
        /// at least 1.
        #[schemars(range(min = 1))]
        ratio: f64,
        /// Fraction of the bubbles (by number) that are large. Required; strictly between 0 and 1.
        #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 1))]
        large_fraction: f64,
    },
}

impl Default for Areas {
    fn default() -> Self {
        Areas::Monodisperse {}
    }
}

fn default_force_tolerance() -> f64 {
    SolverOptions::default().force_tolerance
}
fn default_area_tolerance() -> f64 {
    SolverOptions::default().area_tolerance
}
fn default_max_newton_steps() -> usize {
    SolverOptions::default().max_newton_steps
}
fn default_t1_length() -> f64 {
    SolverOptions::default().t1_length
}

/// Tolerances and limits of a relaxation (Newton's method on the KKT system).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// Converged when the largest component of the gradient of the Lagrangian is below this, in
    /// tension units (gamma). Default: 1e-10; must be positive.
    #[serde(default = "default_force_tolerance")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub force_tolerance: f64,
    /// Converged when every bubble's |area - target| / target is below this (dimensionless), or
    /// below the round-off floor of the coordinates (8 eps times the domain extent over
    /// the square root of the smallest target area), whichever is larger. Default: 1e-13; must be
    /// positive.
    #[serde(default = "default_area_tolerance")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub area_tolerance: f64,
    /// Give up after this many Newton steps in one relaxation (steps around T1s included).
    /// Default: 500; at least 1.
    #[serde(default = "default_max_newton_steps")]
    #[schemars(range(min = 1))]
    pub max_newton_steps: usize,
}

impl Default for Solver {
    fn default() -> Self {
        Solver {
            force_tolerance: default_force_tolerance(),
            area_tolerance: default_area_tolerance(),
            max_newton_steps: default_max_newton_steps(),
        }
    }
}

/// Topological changes of the film network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Topology {
    /// A film shorter than this undergoes a T1 (neighbour swap), in length units; 0 disables T1s.
    /// Default: 0.001 (the paper's l_c); must be at least 0.
    #[serde(default = "default_t1_length")]
    #[schemars(range(min = 0))]
    pub t1_length: f64,
}

impl Default for Topology {
    fn default() -> Self {
        Topology { t1_length: default_t1_length() }
    }
}

/// One impossible value in a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Dotted key path, e.g. `foam.bubbles`.
    pub key: String,
    /// The value as written in the scene.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.key, self.value, self.reason)
    }
}

/// Why a scene could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file `{}`", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("scene `{source_name}`: {location}{message}")]
    Parse {
        source_name: String,
        /// `line L, column C: ` when known, else empty.
        location: String,
        message: String,
    },
    #[error("scene `{source_name}`: {}", problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid { source_name: String, problems: Vec<Problem> },
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    // Back off to a character boundary.
    let mut offset = offset;
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..offset].chars().count() + 1;
    (line, column)
}

struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn fail(&mut self, key: &str, value: impl fmt::Display, reason: &str) {
        self.problems.push(Problem { key: key.to_string(), value: value.to_string(), reason: reason.to_string() });
    }

    fn positive(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.fail(key, x, "must be a finite positive number");
        }
    }

    fn at_least(&mut self, key: &str, x: f64, min: f64) {
        if !(x.is_finite() && x >= min) {
            self.fail(key, x, &format!("must be a finite number at least {min}"));
        }
    }
}

impl Scene {
    /// Parse and check a scene. `source_name` (a path, or a name such as
    /// [`DEFAULT_SCENE_NAME`]) is used in error messages only.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => {
                    let (line, column) = line_column(text, span.start);
                    format!("line {line}, column {column}: ")
                }
                None => String::new(),
            };
            SceneError::Parse {
                source_name: source_name.to_string(),
                location,
                message: e.message().trim_end().to_string(),
            }
        })?;
        let problems = scene.validate();
        if problems.is_empty() {
            Ok(scene)
        } else {
            Err(SceneError::Invalid { source_name: source_name.to_string(), problems })
        }
    }

    /// Read, parse and check a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let text =
            std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.to_path_buf(), source })?;
        Scene::from_toml_str(&text, &path.display().to_string())
    }

    /// The embedded default scene: the channel of Boulogne & Cox (2011) without obstacle (length
    /// 1, periodic in x, walls at y = 0 and y = 0.8, 725 monodisperse bubbles, seed 1).
    pub fn default_scene() -> Scene {
        Scene::from_toml_str(DEFAULT_SCENE_TOML, DEFAULT_SCENE_NAME)
            .expect("the embedded default scene is valid (checked by a test)")
    }

    /// Every impossible value of the scene, in key order; empty when the scene is usable.
    pub fn validate(&self) -> Vec<Problem> {
        let mut c = Checker { problems: Vec::new() };
        c.positive("channel.length", self.channel.length);
        c.positive("channel.width", self.channel.width);

        let foam = &self.foam;
        if foam.bubbles < 2 {
            c.fail("foam.bubbles", foam.bubbles, "need at least 2 bubbles");
        } else if foam.bubbles > MAX_BUBBLES {
            c.fail("foam.bubbles", foam.bubbles, &format!("at most {MAX_BUBBLES} bubbles are supported"));
        }
        c.positive("foam.gamma", foam.gamma);
        match foam.areas {
            Areas::Monodisperse {} => {}
            Areas::Polydisperse { spread } => c.at_least("foam.areas.spread", spread, 0.0),
            Areas::Bidisperse { ratio, large_fraction } => {
                c.at_least("foam.areas.ratio", ratio, 1.0);
                if !(large_fraction > 0.0 && large_fraction < 1.0) {
                    c.fail("foam.areas.large_fraction", large_fraction, "must be strictly between 0 and 1");
                }
            }
        }

        if let Some(s) = &self.solver {
            c.positive("solver.force_tolerance", s.force_tolerance);
            c.positive("solver.area_tolerance", s.area_tolerance);
            if s.max_newton_steps < 1 {
                c.fail("solver.max_newton_steps", s.max_newton_steps, "need at least 1 Newton step");
            }
        }
        if let Some(t) = &self.topology {
            c.at_least("topology.t1_length", t.t1_length, 0.0);
        }
        c.problems
    }

    /// The simulation domain of the channel.
    pub fn domain(&self) -> Domain {
        let y = match self.channel.y_boundary {
            YBoundaryKind::Walls => YBoundary::Walls { width: self.channel.width },
            YBoundaryKind::Periodic => YBoundary::Periodic { ly: self.channel.width },
        };
        Domain { lx: self.channel.length, y }
    }

    /// What the foam generator needs to build the initial foam.
    pub fn foam_spec(&self) -> FoamSpec {
        let areas = match self.foam.areas {
            Areas::Monodisperse {} => AreaDistribution::Monodisperse,
            Areas::Polydisperse { spread } => AreaDistribution::Polydisperse { spread },
            Areas::Bidisperse { ratio, large_fraction } => AreaDistribution::Bidisperse { ratio, large_fraction },
        };
        FoamSpec {
            domain: self.domain(),
            bubbles: self.foam.bubbles,
            seed: self.foam.seed,
            lloyd_steps: self.foam.lloyd_steps,
            areas,
            gamma: self.foam.gamma,
        }
    }

    /// Solver options: the `[solver]` and `[topology]` keys, defaults for what is absent.
    pub fn solver_options(&self) -> SolverOptions {
        let solver = self.solver.clone().unwrap_or_default();
        let topology = self.topology.clone().unwrap_or_default();
        SolverOptions {
            force_tolerance: solver.force_tolerance,
            area_tolerance: solver.area_tolerance,
            max_newton_steps: solver.max_newton_steps,
            t1_length: topology.t1_length,
            push: None,
        }
    }
}

/// The JSON schema of scene files, pretty-printed, with a final newline: exactly the content of
/// `schemas/scene.schema.json`.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(Scene);
    let mut text = serde_json::to_string_pretty(&schema).expect("a schema serialises to JSON");
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scene, SceneError> {
        Scene::from_toml_str(text, "test.toml")
    }

    fn err(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    const MINIMAL: &str = "[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = 30\n";

    #[test]
    fn default_scene_is_the_papers_channel() {
        let s = Scene::default_scene();
        assert_eq!(s.channel.length, 1.0);
        assert_eq!(s.channel.width, 0.8);
        assert_eq!(s.channel.y_boundary, YBoundaryKind::Walls);
        assert_eq!(s.foam.bubbles, 725);
        assert_eq!(s.foam.seed, 1);
        assert_eq!(s.foam.gamma, 1.0);
        assert_eq!(s.foam.areas, Areas::Monodisperse {});
        assert_eq!(s.domain(), Domain { lx: 1.0, y: YBoundary::Walls { width: 0.8 } });
        let spec = s.foam_spec();
        assert_eq!(spec.bubbles, 725);
        assert_eq!(spec.seed, 1);
        assert!(matches!(spec.areas, AreaDistribution::Monodisperse));
        assert_eq!(s.solver_options().t1_length, 1e-3);
    }

    #[test]
    fn minimal_scene_takes_defaults() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.solver, None);
        assert_eq!(s.topology, None);
        assert_eq!(s.foam.seed, 1);
        assert_eq!(s.foam.lloyd_steps, 2);
        assert_eq!(s.foam.gamma, 1.0);
        let o = s.solver_options();
        let d = SolverOptions::default();
        assert_eq!(
            (o.force_tolerance, o.area_tolerance, o.max_newton_steps, o.t1_length),
            (d.force_tolerance, d.area_tolerance, d.max_newton_steps, d.t1_length)
        );
    }

    #[test]
    fn every_key_reaches_the_options_and_spec() {
        let s = parse(
            "[channel]\nlength = 2.0\nwidth = 0.5\ny_boundary = \"periodic\"\n\
             [foam]\nbubbles = 40\nseed = 7\nlloyd_steps = 5\ngamma = 2.5\n\
             areas = { kind = \"bidisperse\", ratio = 100, large_fraction = 0.1 }\n\
             [solver]\nforce_tolerance = 1e-8\narea_tolerance = 1e-11\nmax_newton_steps = 50\n\
             [topology]\nt1_length = 0.0\n",
        )
        .unwrap();
        let spec = s.foam_spec();
        assert_eq!(spec.domain, Domain { lx: 2.0, y: YBoundary::Periodic { ly: 0.5 } });
        assert_eq!((spec.bubbles, spec.seed, spec.lloyd_steps, spec.gamma), (40, 7, 5, 2.5));
        assert!(matches!(
            spec.areas,
            AreaDistribution::Bidisperse { ratio, large_fraction } if ratio == 100.0 && large_fraction == 0.1
        ));
        let o = s.solver_options();
        assert_eq!((o.force_tolerance, o.area_tolerance, o.max_newton_steps, o.t1_length), (1e-8, 1e-11, 50, 0.0));

        let s = parse(&format!("{MINIMAL}areas = {{ kind = \"polydisperse\", spread = 0.3 }}\n")).unwrap();
        assert!(matches!(s.foam_spec().areas, AreaDistribution::Polydisperse { spread } if spread == 0.3));
    }

    #[test]
    fn unknown_keys_are_named() {
        for (text, key) in [
            (format!("{MINIMAL}bubles = 3\n"), "bubles"),
            (format!("{MINIMAL}[obstacel]\nradius = 1\n"), "obstacel"),
            ("[channel]\nlength = 1.0\nwidth = 0.8\nperiodic = true\n[foam]\nbubbles = 30\n".to_string(), "periodic"),
            (format!("{MINIMAL}[solver]\nforce_tol = 1e-3\n"), "force_tol"),
            (format!("{MINIMAL}[topology]\nt1 = 1e-3\n"), "t1"),
            (format!("{MINIMAL}areas = {{ kind = \"polydisperse\", spread = 0.1, sigma = 2 }}\n"), "sigma"),
            (format!("{MINIMAL}areas = {{ kind = \"monodisperse\", spread = 0.1 }}\n"), "spread"),
        ] {
            let e = err(&text);
            assert!(e.contains(&format!("`{key}`")), "{e}");
            assert!(e.contains("test.toml"), "{e}");
            assert!(e.contains("line "), "{e}");
        }
    }

    #[test]
    fn bad_kinds_and_types_are_errors() {
        let e = err(&format!("{MINIMAL}areas = {{ kind = \"tridisperse\" }}\n"));
        assert!(e.contains("tridisperse"), "{e}");
        let e = err("[channel]\nlength = 1.0\nwidth = 0.8\ny_boundary = \"open\"\n[foam]\nbubbles = 30\n");
        assert!(e.contains("open"), "{e}");
        let e = err("[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = -3\n");
        assert!(e.contains("test.toml"), "{e}");
        let e = err("[channel]\nlength = 1.0\nwidth = 0.8\n");
        assert!(e.contains("foam"), "{e}");
        let e = err("[channel]\nlength = 1.0\n[foam]\nbubbles = 3\n");
        assert!(e.contains("width"), "{e}");
        let e = err("this is = not toml =");
        assert!(e.contains("test.toml"), "{e}");
    }

    #[test]
    fn impossible_values_are_named_with_their_key_path() {
        let cases: Vec<(String, &str)> = vec![
            (
                "[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = 1\n".into(),
                "foam.bubbles = 1: need at least 2 bubbles",
            ),
            ("[channel]\nlength = 0.0\nwidth = 0.8\n[foam]\nbubbles = 3\n".into(), "channel.length = 0:"),
            ("[channel]\nlength = 1.0\nwidth = -0.8\n[foam]\nbubbles = 3\n".into(), "channel.width = -0.8:"),
            ("[channel]\nlength = nan\nwidth = 0.8\n[foam]\nbubbles = 3\n".into(), "channel.length = NaN:"),
            ("[channel]\nlength = inf\nwidth = 0.8\n[foam]\nbubbles = 3\n".into(), "channel.length = inf:"),
            (format!("{MINIMAL}gamma = 0\n"), "foam.gamma = 0:"),
            (format!("{MINIMAL}bubbles = 2000000\n").replace("bubbles = 30\n", ""), "foam.bubbles = 2000000:"),
            (format!("{MINIMAL}areas = {{ kind = \"polydisperse\", spread = -0.1 }}\n"), "foam.areas.spread = -0.1:"),
            (
                format!("{MINIMAL}areas = {{ kind = \"bidisperse\", ratio = 0.5, large_fraction = 0.1 }}\n"),
                "foam.areas.ratio = 0.5:",
            ),
            (
                format!("{MINIMAL}areas = {{ kind = \"bidisperse\", ratio = 10, large_fraction = 1 }}\n"),
                "foam.areas.large_fraction = 1:",
            ),
            (format!("{MINIMAL}[solver]\nforce_tolerance = 0\n"), "solver.force_tolerance = 0:"),
            (format!("{MINIMAL}[solver]\narea_tolerance = -1e-3\n"), "solver.area_tolerance = -0.001:"),
            (format!("{MINIMAL}[solver]\nmax_newton_steps = 0\n"), "solver.max_newton_steps = 0:"),
            (format!("{MINIMAL}[topology]\nt1_length = -1e-3\n"), "topology.t1_length = -0.001:"),
        ];
        for (text, expected) in cases {
            let e = err(&text);
            assert!(e.contains(expected), "expected `{expected}` in: {e}");
            assert!(e.contains("test.toml"), "{e}");
        }
        // Several problems are all reported.
        let e = err("[channel]\nlength = -1.0\nwidth = 0.0\n[foam]\nbubbles = 0\n");
        for key in ["channel.length", "channel.width", "foam.bubbles"] {
            assert!(e.contains(key), "{e}");
        }
    }

    #[test]
    fn every_file_in_scenes_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 1, "no scene in {}", dir.display());
    }

    #[test]
    fn missing_file_is_named() {
        let e = Scene::load("/nonexistent/scene.toml").unwrap_err();
        assert!(matches!(e, SceneError::Io { .. }));
        assert!(e.to_string().contains("/nonexistent/scene.toml"), "{e}");
    }

    #[test]
    fn a_scene_round_trips_through_toml() {
        let s = Scene::default_scene();
        let text = toml::to_string(&s).unwrap();
        assert_eq!(parse(&text).unwrap(), s);
    }

    /// Regenerate with `FOAMFLOW_BLESS=1 cargo test schema` or
    /// `cargo run -- schema > schemas/scene.schema.json`.
    #[test]
    fn committed_schema_is_up_to_date() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/scene.schema.json");
        let fresh = json_schema();
        if std::env::var_os("FOAMFLOW_BLESS").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &fresh).unwrap();
            return;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == fresh,
            "{} is stale or missing: regenerate it with `cargo run -- schema > schemas/scene.schema.json` \
             or `FOAMFLOW_BLESS=1 cargo test schema`, and commit it",
            path.display()
        );
    }
}
