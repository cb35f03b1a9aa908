//! Scene files: what to simulate, as TOML.
//!
//! A scene is one TOML document whose top-level tables are sections, each its own struct:
//! `[channel]` and `[foam]` are required; `[solver]`, `[topology]`, `[obstacle]`, `[run]` and `[recording]` are
//! optional (their keys take documented defaults; without `[obstacle]` the foam flows through an
//! empty channel). Every struct denies unknown keys, so a misspelt key is an error that
//! names it, and every value is checked after parsing ([`Scene::validate`]): an impossible value is
//! an error naming its key path (`foam.bubbles = 1: need at least 2 bubbles`) and the file.
//!
//! New sections (like `[recording]`) are added as further optional fields of [`Scene`], so existing
//! scene files stay valid.
//!
//! The JSON schema in `schemas/scene.schema.json` is generated from these types
//! ([`json_schema`]); doc comments become its descriptions.
//!
//! This file holds the TOML types, their defaults and the loading; `validate` the checks and
//! their messages, `convert` what a scene gives the rest of foamflow (specs and options).

mod convert;
mod validate;

pub use validate::Problem;

use crate::solver::SolverOptions;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The embedded default scene (`scenes/default.toml`).
pub const DEFAULT_SCENE_TOML: &str = include_str!("../../scenes/default.toml");

/// Source name of the embedded default scene in messages.
pub const DEFAULT_SCENE_NAME: &str = "<embedded default scene>";

/// The embedded default scene of `foamflow run` (`scenes/circle.toml`: the paper's set-up with a
/// circular obstacle).
pub const DEFAULT_FLOW_SCENE_TOML: &str = include_str!("../../scenes/circle.toml");

/// Source name of the embedded default flow scene in messages.
pub const DEFAULT_FLOW_SCENE_NAME: &str = "<embedded circle scene>";

/// Most bubbles a scene may ask for: one Newton step at 100,000 bubbles holds 2.5 GB
/// (docs/benchmarks.md), so this keeps a run within about 5 GB of this machine's 23 GB; a million
/// took 4.5 GB and had not prepared after 45 s.
pub const MAX_BUBBLES: usize = 200_000;

/// Widest polydisperse spread (relative standard deviation of the log-normal areas): up to 2 the
/// 725-bubble foam relaxes from its Voronoi cells; at 3 and beyond it does not (measured).
pub const MAX_SPREAD: f64 = 2.0;

/// Largest bidisperse area ratio: up to 100 the 725-bubble foam relaxes; at 200 it does not.
pub const MAX_AREA_RATIO: f64 = 100.0;

/// Finest and coarsest ellipse tolerance (largest distance of the arcs from the exact ellipse,
/// relative to its semi-major axis): finer takes arcs without end (1e-300 took 17 s).
pub const ELLIPSE_TOLERANCE: [f64; 2] = [1e-8, 1e-1];

/// Shortest and longest channel side (`channel.length`, `channel.width`), in length units. The
/// unit is free, but the solver's tolerances are fixed and it forms products of lengths:
/// `scenes/small-flow.toml` scaled by s (with its T1 length and push) runs from s = 3e-5 to
/// 3e6 and fails at 1e-5 (width 3e-6) and 1e7 (length 4e6); at 1e-50 and 1e100 the foam cannot
/// even be triangulated, at 1e150 its obstacle not built (measured). These limits keep a factor
/// of about 30 from the failures.
pub const CHANNEL_EXTENT: [f64; 2] = [1e-4, 1e5];

/// Largest ellipse aspect (semi-major over semi-minor axis): scanned in steps of 0.25 (tolerances
/// 0.1 and 1e-4), the arcs first fail to close at 87 (then at 93.5, 97.25, 100, ...: `open
/// chain`), and the finest tolerance, 1e-8, is reached at 50 but not at 70 (measured).
pub const MAX_ELLIPSE_ASPECT: f64 = 50.0;

/// Largest |obstacle.incidence_degrees|: one full turn either way is every orientation; far
/// beyond, the turned outline loses its digits (1e300 degrees is no angle at all).
pub const MAX_INCIDENCE_DEGREES: f64 = 360.0;

/// Largest scene file read (a scene is a few kB; a file of keys of 50 MB used 1.3 GB).
pub const MAX_SCENE_BYTES: u64 = 1 << 20;

/// Most Lloyd steps of a generated foam: each is a Delaunay triangulation of every bubble, and
/// the cells stop changing measurably after a few tens (the paper's foam uses 2).
pub const MAX_LLOYD_STEPS: usize = 100;

/// Most growth steps of the obstacle: each is a relaxation of the whole foam, and the bundled
/// scenes grow in 10 (a step is halved by itself where it would swallow films).
pub const MAX_GROWTH_STEPS: usize = 1000;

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
    /// The obstacle the foam flows around (`foamflow run`). Optional: when absent the foam flows
    /// through an empty channel and no forces are reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Obstacle")]
    pub obstacle: Option<Obstacle>,
    /// Length of the run and size of the push (`foamflow run`). Optional: when absent, every key
    /// takes its default (the paper's run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Run")]
    pub run: Option<Run>,
    /// What `foamflow run` (and `relax -o`) records in its MCAP file. Optional: when absent,
    /// every topic is recorded, a frame every iteration, a checkpoint every 100.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Recording")]
    pub recording: Option<Recording>,
}

/// The channel: periodic in x, bounded in y by two free-slip walls (films meet them at 90
/// degrees) or periodic in y as well.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// Period of the channel in x (the flow direction), in length units. Required; from 1e-4 to
    /// 1e5. The paper: 1.
    #[schemars(range(min = CHANNEL_EXTENT[0], max = CHANNEL_EXTENT[1]))]
    pub length: f64,
    /// Width of the channel in y, in length units: the walls are at y = 0 and y = width, or, with
    /// `y_boundary = "periodic"`, the period in y. Required; from 1e-4 to 1e5. The paper: 0.8.
    #[schemars(range(min = CHANNEL_EXTENT[0], max = CHANNEL_EXTENT[1]))]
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
    /// Number of bubbles. Required; at least 2 and at most 200000. The paper: 725 (about 22
    /// across the channel).
    #[schemars(range(min = 2, max = 200_000))]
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
        /// from 0 (monodisperse) to 2.
        #[schemars(range(min = 0, max = MAX_SPREAD))]
        spread: f64,
    },
    /// Two bubble sizes, small and large.
    Bidisperse {
        /// Area of a large bubble over the area of a small one (dimensionless). Required; from 1
        /// to 100.
        #[schemars(range(min = 1, max = MAX_AREA_RATIO))]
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

fn default_corner_fraction() -> f64 {
    0.125
}
fn default_ellipse_tolerance() -> f64 {
    1e-4
}
fn default_growth_steps() -> usize {
    10
}

/// The obstacle: a bubble near `centre` is captured, constrained to `shape` and grown to
/// `area_ratio` mean bubble areas, then held fixed while the foam flows past it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Shape of the outline, as an inline table with a `kind` key, e.g. `{ kind = "circle" }`.
    /// Lengths in it are in any unit: the outline is scaled to the area `area_ratio * A_b`.
    /// Required.
    pub shape: ObstacleShape,
    /// Obstacle area over the mean bubble area, `a_r = A_obs / A_b` with `A_b = length * width /
    /// bubbles` (dimensionless). Required; must be positive, and the grown obstacle must fit in
    /// the channel. The paper: 10 (2 to 30).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub area_ratio: f64,
    /// Centroid of the obstacle, `[x, y]` in length units. Default: the centre of the channel,
    /// `[length / 2, width / 2]` (the paper's reference place; it also tries y = 0.25 and 0.75
    /// width).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "[f64; 2]")]
    pub centre: Option<[f64; 2]>,
    /// Angle of incidence: the shape is turned counter-clockwise by this about its centroid, in
    /// degrees (the flow runs along +x). Default: 0 (the paper's; Dollet et al.'s ellipse has its
    /// largest lift near 45); from -360 to 360.
    #[serde(default)]
    #[schemars(range(min = -MAX_INCIDENCE_DEGREES, max = MAX_INCIDENCE_DEGREES))]
    pub incidence_degrees: f64,
    /// Number of steps in which the captured bubble grows to the obstacle's area, each relaxed
    /// with T1s. Default: 10; at least 1.
    #[serde(default = "default_growth_steps")]
    #[schemars(range(min = 1))]
    pub growth_steps: usize,
}

/// Obstacle shapes (Boulogne & Cox 2011, figure 1, and Dollet et al.'s ellipse). Every shape is a
/// closed chain of circular arcs and straight segments with rounded corners; lengths in these
/// tables are relative (the outline is scaled to the obstacle's area).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleShape {
    /// Circle of radius R: cross-section H = 2R.
    Circle {},
    /// Square of side 2R with a semicircle of radius R on its left and right (upstream and
    /// downstream): H = 2R.
    HorizontalStadium {},
    /// The same standing up, semicircles above and below: H = 4R.
    VerticalStadium {},
    /// Square of side L with corners rounded to the radius `corner_fraction * L`: H = L.
    RoundedSquare {
        /// Corner radius over side length (dimensionless). Default: 0.125 (the paper's R = L/8);
        /// strictly between 0 and 0.5.
        #[serde(default = "default_corner_fraction")]
        #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 0.5))]
        corner_fraction: f64,
    },
    /// The rounded square turned by 45 degrees, a corner pointing upstream: H about sqrt(2) L.
    Diamond {
        /// Corner radius over side length (dimensionless). Default: 0.125 (the paper's R = L/8);
        /// strictly between 0 and 0.5.
        #[serde(default = "default_corner_fraction")]
        #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 0.5))]
        corner_fraction: f64,
    },
    /// The paper's interpolation between the diamond and a circle (its figure 8a): a diamond of
    /// side L whose upstream half is replaced by its inscribed circle (radius L/2), the corner
    /// of the downstream half rounded to `corner_fraction * L` and pointing downstream: H = L.
    /// `incidence_degrees = 180` turns the sharp tip upstream.
    DiamondCircle {
        /// Corner radius of the tip over the diamond's side (dimensionless). Default: 0.125 (the
        /// paper's R = L/8); strictly between 0 and 0.5.
        #[serde(default = "default_corner_fraction")]
        #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 0.5))]
        corner_fraction: f64,
    },
    /// Up-down symmetric aerofoil: a leading circle of radius `r1` (upstream) and a trailing
    /// circle of radius `r2`, centres `l` apart on the axis, joined by tangent lines:
    /// H = 2 max(r1, r2).
    SymmetricAerofoil {
        /// Radius of the leading (upstream) circle, relative length. Required; positive.
        #[schemars(extend("exclusiveMinimum" = 0))]
        r1: f64,
        /// Radius of the trailing (downstream) circle, relative length. Required; positive.
        #[schemars(extend("exclusiveMinimum" = 0))]
        r2: f64,
        /// Distance between the two centres, relative length. Required; must exceed |r1 - r2|.
        #[schemars(extend("exclusiveMinimum" = 0))]
        l: f64,
    },
    /// Up-down asymmetric aerofoil, a bent stadium: the annular sector between radii `r1` and
    /// `r1 + 2 r2` spanning `2 theta1`, capped by semicircles of radius `r2`, concave side down:
    /// H = (r1 + r2)(1 - cos theta1) + 2 r2. The paper's figure 6b: r1 = 3, r2 = 0.75, theta1 =
    /// 30 degrees.
    AsymmetricAerofoil {
        /// Inner radius of the bend, relative length. Required; positive.
        #[schemars(extend("exclusiveMinimum" = 0))]
        r1: f64,
        /// Radius of the end caps (half the thickness), relative length. Required; positive.
        #[schemars(extend("exclusiveMinimum" = 0))]
        r2: f64,
        /// Half the angle the bend spans, in degrees. Required; strictly between 0 and 180 (the
        /// caps must not overlap).
        #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 180))]
        theta1_degrees: f64,
    },
    /// Flat-bottomed aerofoil: a flat underside, round leading and trailing edges and an upper
    /// arc of large radius. The paper's figure 7b (units of d_b, with area_ratio = 9): leading
    /// 0.41, trailing 0.17, upper 3.46, height 1.59.
    FlatBottomedAerofoil {
        /// Radius of the leading (upstream) edge, relative length. Required; positive.
        #[schemars(extend("exclusiveMinimum" = 0))]
        leading: f64,
        /// Radius of the trailing edge, relative length. Required; positive.
        #[schemars(extend("exclusiveMinimum" = 0))]
        trailing: f64,
        /// Radius of the upper arc, relative length. Required; must exceed both edge radii.
        #[schemars(extend("exclusiveMinimum" = 0))]
        upper: f64,
        /// Total height (the cross-section H), relative length. Required; above both edge
        /// diameters and below the upper diameter.
        #[schemars(extend("exclusiveMinimum" = 0))]
        height: f64,
    },
    /// Convex polygon whose corners are rounded by arcs of `radius` tangent to both sides.
    RoundedPolygon {
        /// Corners `[[x, y], ...]`, counter-clockwise, relative lengths. Required; at least 3,
        /// convex.
        #[schemars(length(min = 3))]
        corners: Vec<[f64; 2]>,
        /// Radius of the rounded corners, relative length. Required; positive, and it must fit on
        /// every side.
        #[schemars(extend("exclusiveMinimum" = 0))]
        radius: f64,
    },
    /// Ellipse with semi-axes `aspect : 1`, long axis along x before incidence (Dollet et al.
    /// 2006, whose lift is largest at 45 degrees incidence), approximated by circular arcs.
    Ellipse {
        /// Semi-major over semi-minor axis (dimensionless). Required; from 1 to 50.
        #[schemars(range(min = 1, max = MAX_ELLIPSE_ASPECT))]
        aspect: f64,
        /// Largest distance from the arcs to the true ellipse, relative to the semi-major axis.
        /// Default: 1e-4; from 1e-8 to 0.1.
        #[serde(default = "default_ellipse_tolerance")]
        #[schemars(range(min = ELLIPSE_TOLERANCE[0], max = ELLIPSE_TOLERANCE[1]))]
        tolerance: f64,
    },
    /// Any outline made of straight segments and circular arcs, in any length unit (it is
    /// rescaled to `area_ratio`, turned by the incidence and centred on `centre`). It must be
    /// closed, tangent-continuous at every joint, counter-clockwise and not self-intersecting;
    /// what is wrong is named with the piece's index.
    Custom {
        /// The pieces in counter-clockwise order, each `{ segment = { from = [x, y], to = [x, y]
        /// } }` or `{ arc = { centre = [x, y], radius = r, start_degrees = a, sweep_degrees = s }
        /// }` (the arc runs from angle `a` to `a + s`; `s > 0` counter-clockwise, convex; `s < 0`
        /// concave). Required; at least one piece.
        #[schemars(length(min = 1))]
        pieces: Vec<OutlinePiece>,
    },
}

/// One piece of a custom outline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum OutlinePiece {
    /// A straight segment from `from` to `to`.
    Segment { from: [f64; 2], to: [f64; 2] },
    /// A circular arc of `radius` about `centre`, from angle `start_degrees` through
    /// `sweep_degrees` (counter-clockwise positive; `0 < |sweep_degrees| < 360`).
    Arc { centre: [f64; 2], radius: f64, start_degrees: f64, sweep_degrees: f64 },
}

impl ObstacleShape {
    /// The `kind` of the shape as written in a scene.
    pub fn kind(&self) -> &'static str {
        match self {
            ObstacleShape::Circle {} => "circle",
            ObstacleShape::HorizontalStadium {} => "horizontal_stadium",
            ObstacleShape::VerticalStadium {} => "vertical_stadium",
            ObstacleShape::RoundedSquare { .. } => "rounded_square",
            ObstacleShape::Diamond { .. } => "diamond",
            ObstacleShape::DiamondCircle { .. } => "diamond_circle",
            ObstacleShape::SymmetricAerofoil { .. } => "symmetric_aerofoil",
            ObstacleShape::AsymmetricAerofoil { .. } => "asymmetric_aerofoil",
            ObstacleShape::FlatBottomedAerofoil { .. } => "flat_bottomed_aerofoil",
            ObstacleShape::RoundedPolygon { .. } => "rounded_polygon",
            ObstacleShape::Ellipse { .. } => "ellipse",
            ObstacleShape::Custom { .. } => "custom",
        }
    }
}

fn default_iterations() -> usize {
    1500
}
fn default_transient() -> usize {
    600
}
fn default_area_step() -> f64 {
    5e-4
}

/// The run: how far the foam is pushed, and which iterations are averaged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Number of push iterations (push, relax with T1s, forces). Default: 1500 (the paper's);
    /// at least 1.
    #[serde(default = "default_iterations")]
    #[schemars(range(min = 1))]
    pub iterations: usize,
    /// Iterations discarded as transient before averaging (the foam's memory of its initial
    /// state). Default: 600 (the paper's); must be below `iterations`.
    #[serde(default = "default_transient")]
    pub transient: usize,
    /// Area pushed across the seam per iteration, dA, in area units. Default: 5e-4 (the paper's,
    /// about half a bubble in its channel); must be positive.
    #[serde(default = "default_area_step")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub area_step: f64,
}

impl Default for Run {
    fn default() -> Self {
        Run { iterations: default_iterations(), transient: default_transient(), area_step: default_area_step() }
    }
}

/// A topic of a recording besides `/run` (which is always written).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Topic {
    /// `/frame`: the whole film network and the bubbles (area, pressure, centroid, sides).
    Frame,
    /// `/forces`: forces on the obstacle every iteration (scenes with an obstacle only; ignored
    /// without).
    Forces,
    /// `/solver`: Newton steps, residuals, energy, topological counts, wall time per iteration.
    Solver,
    /// `/events`: every topological change (kind, position, bubbles), per iteration.
    Events,
    /// `/checkpoint`: the exact state every `checkpoint_every` iterations (needed by
    /// `foamflow resume`).
    Checkpoint,
}

impl Topic {
    pub const ALL: [Topic; 5] = [Topic::Frame, Topic::Forces, Topic::Solver, Topic::Events, Topic::Checkpoint];

    /// The MCAP topic name, e.g. `/frame`.
    pub fn name(self) -> &'static str {
        use foamproto::topics;
        match self {
            Topic::Frame => topics::FRAME,
            Topic::Forces => topics::FORCES,
            Topic::Solver => topics::SOLVER,
            Topic::Events => topics::EVENTS,
            Topic::Checkpoint => topics::CHECKPOINT,
        }
    }
}

fn default_topics() -> Vec<Topic> {
    Topic::ALL.to_vec()
}
fn default_frame_every() -> usize {
    1
}
fn default_checkpoint_every() -> usize {
    crate::flow::DEFAULT_CHECKPOINT_EVERY
}

/// The recording (an MCAP file of protobuf messages, see `proto/`): which topics, how often.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Recording {
    /// Topics to record, a list of `"frame"`, `"forces"`, `"solver"`, `"events"`,
    /// `"checkpoint"`, each at most once (`/run` is always written). Default: all five.
    #[serde(default = "default_topics")]
    pub topics: Vec<Topic>,
    /// A full frame (`/frame`) is written at iteration 0, every `frame_every` iterations, and at
    /// the last iteration done. Default: 1 (every iteration); at least 1.
    #[serde(default = "default_frame_every")]
    #[schemars(range(min = 1))]
    pub frame_every: usize,
    /// A checkpoint (`/checkpoint`) is written at iteration 0 and every `checkpoint_every`
    /// iterations; `foamflow resume` continues from the last one. At these iterations every run
    /// drops the solver's kept analysis (recorded or not, so results depend on the scene only).
    /// Default: 100; at least 1.
    #[serde(default = "default_checkpoint_every")]
    #[schemars(range(min = 1))]
    pub checkpoint_every: usize,
}

impl Default for Recording {
    fn default() -> Self {
        Recording {
            topics: default_topics(),
            frame_every: default_frame_every(),
            checkpoint_every: default_checkpoint_every(),
        }
    }
}

impl Recording {
    pub fn has(&self, topic: Topic) -> bool {
        self.topics.contains(&topic)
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
    #[error("scene file `{}` is larger than {limit} bytes: not a scene (a scene is a few kB)", path.display())]
    TooLarge { path: PathBuf, limit: u64 },
}

/// The text of the scene file at `path`, read up to [`MAX_SCENE_BYTES`] (a larger file, or one
/// without end such as `/dev/zero`, is an error).
pub fn read_scene_file(path: &Path) -> Result<String, SceneError> {
    use std::io::Read;
    let io = |source| SceneError::Io { path: path.to_path_buf(), source };
    let mut bytes = Vec::new();
    std::fs::File::open(path).map_err(io)?.take(MAX_SCENE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_SCENE_BYTES {
        return Err(SceneError::TooLarge { path: path.to_path_buf(), limit: MAX_SCENE_BYTES });
    }
    String::from_utf8(bytes).map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

/// 1-based line and column (in characters) of a byte offset.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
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
        let text = read_scene_file(path)?;
        Scene::from_toml_str(&text, &path.display().to_string())
    }

    /// The embedded default scene: the channel of Boulogne & Cox (2011) without obstacle (length
    /// 1, periodic in x, walls at y = 0 and y = 0.8, 725 monodisperse bubbles, seed 1).
    pub fn default_scene() -> Scene {
        Scene::from_toml_str(DEFAULT_SCENE_TOML, DEFAULT_SCENE_NAME)
            .expect("the embedded default scene is valid (checked by a test)")
    }

    /// The embedded default scene of `foamflow run` (`scenes/circle.toml`): the paper's channel
    /// and foam with a circular obstacle of area ratio 10, pushed 1500 times by 5e-4.
    pub fn default_flow_scene() -> Scene {
        Scene::from_toml_str(DEFAULT_FLOW_SCENE_TOML, DEFAULT_FLOW_SCENE_NAME)
            .expect("the embedded flow scene is valid (checked by a test)")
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
    use crate::generate::AreaDistribution;
    use crate::geometry::Vec2;
    use crate::geometry::domain::{Domain, YBoundary};
    use crate::geometry::outline::Shape;

    pub(super) fn parse(text: &str) -> Result<Scene, SceneError> {
        Scene::from_toml_str(text, "test.toml")
    }

    pub(super) fn err(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    pub(super) const MINIMAL: &str = "[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = 30\n";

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
        // The paper's obstacles, each in its own ready scene.
        for name in [
            "circle",
            "horizontal-stadium",
            "vertical-stadium",
            "rounded-square",
            "diamond",
            "symmetric-aerofoil",
            "asymmetric-aerofoil",
            "flat-bottomed-aerofoil",
            "ellipse-45",
            "small-flow",
        ] {
            let s = Scene::load(dir.join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.obstacle.is_some() && s.run.is_some(), "{name}.toml has [obstacle] and [run]");
        }
    }

    #[test]
    fn default_flow_scene_is_the_papers_set_up() {
        let s = Scene::default_flow_scene();
        assert_eq!(s, Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/circle.toml")).unwrap());
        let f = s.flow_spec();
        assert_eq!(f.foam.bubbles, 725);
        assert_eq!(f.foam.domain, Domain { lx: 1.0, y: YBoundary::Walls { width: 0.8 } });
        assert_eq!((f.iterations, f.transient, f.area_step), (1500, 600, 5e-4));
        assert_eq!(f.solver.t1_length, 1e-3);
        assert!(f.solver.push.is_none());
        let o = f.obstacle.unwrap();
        assert_eq!(o.shape, Shape::Circle);
        assert_eq!((o.area_ratio, o.centre, o.incidence, o.growth_steps), (10.0, Vec2::new(0.5, 0.4), 0.0, 10));
    }

    #[test]
    fn unknown_obstacle_and_run_keys_are_named() {
        for (text, key) in [
            (format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"circle\" }}\narea_ratio = 2\nradius = 1\n"), "radius"),
            (format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"circle\", radius = 1 }}\narea_ratio = 2\n"), "radius"),
            (
                format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"ellipse\", aspect = 2, tol = 1 }}\narea_ratio = 2\n"),
                "tol",
            ),
            (
                format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"circle\" }}\narea_ratio = 2\nincidence = 45\n"),
                "incidence",
            ),
            (format!("{MINIMAL}[run]\niteration = 5\n"), "iteration"),
            (format!("{MINIMAL}[run]\ndA = 5e-4\n"), "dA"),
        ] {
            let e = err(&text);
            assert!(e.contains(&format!("`{key}`")), "{e}");
            assert!(e.contains("test.toml") && e.contains("line "), "{e}");
        }
        let e = err(&format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"triangle\" }}\narea_ratio = 2\n"));
        assert!(e.contains("triangle"), "{e}");
        let e = err(&format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"circle\" }}\n"));
        assert!(e.contains("area_ratio"), "{e}");
        let e = err(&format!("{MINIMAL}[obstacle]\narea_ratio = 2\n"));
        assert!(e.contains("shape"), "{e}");
        let e = err(&format!(
            "{MINIMAL}[obstacle]\nshape = {{ kind = \"symmetric_aerofoil\", r1 = 1, r2 = 1 }}\narea_ratio = 2\n"
        ));
        assert!(e.contains("`l`"), "{e}");
    }

    #[test]
    fn a_flow_scene_round_trips_through_toml() {
        for name in ["circle.toml", "ellipse-45.toml", "asymmetric-aerofoil.toml"] {
            let s = Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap();
            let text = toml::to_string(&s).unwrap();
            assert_eq!(parse(&text).unwrap(), s, "{name}:\n{text}");
        }
        let s = parse(&format!(
            "{MINIMAL}[obstacle]\nshape = {{ kind = \"rounded_polygon\", corners = [[0, 0], [2, 0], [1, 1.5]], radius = 0.1 }}\n\
             area_ratio = 2\n"
        ))
        .unwrap();
        assert_eq!(parse(&toml::to_string(&s).unwrap()).unwrap(), s);
    }

    #[test]
    fn the_recording_table_takes_defaults_and_names_bad_keys() {
        let s = parse(MINIMAL).unwrap();
        let r = s.recording_settings();
        assert_eq!(r.topics, Topic::ALL.to_vec());
        assert_eq!((r.frame_every, r.checkpoint_every), (1, 100));
        assert_eq!(s.flow_spec().checkpoint_every, 100);
        let s = parse(&format!(
            "{MINIMAL}[recording]\ntopics = [\"solver\", \"forces\"]\nframe_every = 10\ncheckpoint_every = 50\n"
        ))
        .unwrap();
        let r = s.recording_settings();
        assert_eq!(r.topics, [Topic::Solver, Topic::Forces]);
        assert!(r.has(Topic::Solver) && !r.has(Topic::Frame));
        assert_eq!((r.frame_every, r.checkpoint_every), (10, 50));
        assert_eq!(s.flow_spec().checkpoint_every, 50, "the checkpoints are part of the flow");
        for (text, expected) in [
            (format!("{MINIMAL}[recording]\nframe_every = 0\n"), "recording.frame_every = 0: must be at least 1"),
            (format!("{MINIMAL}[recording]\ncheckpoint_every = 0\n"), "recording.checkpoint_every = 0:"),
            (
                format!("{MINIMAL}[recording]\ntopics = [\"frame\", \"frame\"]\n"),
                "recording.topics = \"frame\": is listed twice",
            ),
            (format!("{MINIMAL}[recording]\ntopics = [\"frames\"]\n"), "frames"),
            (format!("{MINIMAL}[recording]\nevery = 3\n"), "`every`"),
        ] {
            let e = err(&text);
            assert!(e.contains(expected), "expected `{expected}` in: {e}");
            assert!(e.contains("test.toml"), "{e}");
        }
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
