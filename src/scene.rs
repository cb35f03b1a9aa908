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
use crate::flow::{FlowSpec, ObstacleSpec};
use crate::generate::{AreaDistribution, FoamSpec};
use crate::geometry::Vec2;
use crate::geometry::domain::{Domain, YBoundary};
use crate::geometry::outline::{self, Piece, Shape};
use crate::solver::SolverOptions;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// The embedded default scene (`scenes/default.toml`).
pub const DEFAULT_SCENE_TOML: &str = include_str!("../scenes/default.toml");

/// Source name of the embedded default scene in messages.
pub const DEFAULT_SCENE_NAME: &str = "<embedded default scene>";

/// The embedded default scene of `foamflow run` (`scenes/circle.toml`: the paper's set-up with a
/// circular obstacle).
pub const DEFAULT_FLOW_SCENE_TOML: &str = include_str!("../scenes/circle.toml");

/// Source name of the embedded default flow scene in messages.
pub const DEFAULT_FLOW_SCENE_NAME: &str = "<embedded circle scene>";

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
    /// largest lift near 45).
    #[serde(default)]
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
        /// Semi-major over semi-minor axis (dimensionless). Required; at least 1.
        #[schemars(range(min = 1))]
        aspect: f64,
        /// Largest distance from the arcs to the true ellipse, relative to the semi-major axis.
        /// Default: 1e-4; positive.
        #[serde(default = "default_ellipse_tolerance")]
        #[schemars(extend("exclusiveMinimum" = 0))]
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

impl OutlinePiece {
    fn to_piece(&self) -> Piece {
        match *self {
            OutlinePiece::Segment { from, to } => {
                Piece::Segment { from: Vec2::new(from[0], from[1]), to: Vec2::new(to[0], to[1]) }
            }
            OutlinePiece::Arc { centre, radius, start_degrees, sweep_degrees } => Piece::Arc {
                centre: Vec2::new(centre[0], centre[1]),
                radius,
                start_angle: start_degrees.to_radians(),
                sweep: sweep_degrees.to_radians(),
            },
        }
    }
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
            ObstacleShape::SymmetricAerofoil { .. } => "symmetric_aerofoil",
            ObstacleShape::AsymmetricAerofoil { .. } => "asymmetric_aerofoil",
            ObstacleShape::FlatBottomedAerofoil { .. } => "flat_bottomed_aerofoil",
            ObstacleShape::RoundedPolygon { .. } => "rounded_polygon",
            ObstacleShape::Ellipse { .. } => "ellipse",
            ObstacleShape::Custom { .. } => "custom",
        }
    }

    /// The outline shape of the geometry module (angles in radians there).
    pub fn to_shape(&self) -> Shape {
        match *self {
            ObstacleShape::Circle {} => Shape::Circle,
            ObstacleShape::HorizontalStadium {} => Shape::HorizontalStadium,
            ObstacleShape::VerticalStadium {} => Shape::VerticalStadium,
            ObstacleShape::RoundedSquare { corner_fraction } => Shape::RoundedSquare { corner_fraction },
            ObstacleShape::Diamond { corner_fraction } => Shape::Diamond { corner_fraction },
            ObstacleShape::SymmetricAerofoil { r1, r2, l } => Shape::SymmetricAerofoil { r1, r2, l },
            ObstacleShape::AsymmetricAerofoil { r1, r2, theta1_degrees } => {
                Shape::AsymmetricAerofoil { r1, r2, theta1: theta1_degrees.to_radians() }
            }
            ObstacleShape::FlatBottomedAerofoil { leading, trailing, upper, height } => {
                Shape::FlatBottomedAerofoil { leading, trailing, upper, height }
            }
            ObstacleShape::RoundedPolygon { ref corners, radius } => {
                Shape::RoundedPolygon { corners: corners.iter().map(|&[x, y]| Vec2::new(x, y)).collect(), radius }
            }
            ObstacleShape::Ellipse { aspect, tolerance } => Shape::Ellipse { aspect, tolerance },
            ObstacleShape::Custom { ref pieces } => {
                Shape::Custom { pieces: pieces.iter().map(OutlinePiece::to_piece).collect() }
            }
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
        match self {
            Topic::Frame => "/frame",
            Topic::Forces => "/forces",
            Topic::Solver => "/solver",
            Topic::Events => "/events",
            Topic::Checkpoint => "/checkpoint",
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

    /// The embedded default scene of `foamflow run` (`scenes/circle.toml`): the paper's channel
    /// and foam with a circular obstacle of area ratio 10, pushed 1500 times by 5e-4.
    pub fn default_flow_scene() -> Scene {
        Scene::from_toml_str(DEFAULT_FLOW_SCENE_TOML, DEFAULT_FLOW_SCENE_NAME)
            .expect("the embedded flow scene is valid (checked by a test)")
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
        if let Some(run) = &self.run {
            if run.iterations < 1 {
                c.fail("run.iterations", run.iterations, "need at least 1 iteration");
            }
            if run.transient >= run.iterations {
                c.fail(
                    "run.transient",
                    run.transient,
                    &format!("must be below run.iterations = {} (some iterations must be averaged)", run.iterations),
                );
            }
            c.positive("run.area_step", run.area_step);
        }
        if let Some(r) = &self.recording {
            let mut seen = Vec::new();
            for t in &r.topics {
                if seen.contains(t) {
                    c.fail("recording.topics", format!("{:?}", t.name().trim_start_matches('/')), "is listed twice");
                }
                seen.push(*t);
            }
            if r.frame_every < 1 {
                c.fail("recording.frame_every", r.frame_every, "must be at least 1");
            }
            if r.checkpoint_every < 1 {
                c.fail("recording.checkpoint_every", r.checkpoint_every, "must be at least 1");
            }
        }
        if let Some(obstacle) = &self.obstacle {
            // The outline is only built when the channel and foam are sound (it needs A_b).
            let channel_ok = c.problems.is_empty();
            self.check_obstacle(&mut c, obstacle, channel_ok);
        }
        c.problems
    }

    /// Checks of `[obstacle]`: each shape parameter by its key, then the outline itself (built at
    /// its real size) and its fit in the channel.
    fn check_obstacle(&self, c: &mut Checker, obstacle: &Obstacle, channel_ok: bool) {
        let before = c.problems.len();
        match &obstacle.shape {
            ObstacleShape::Circle {} | ObstacleShape::HorizontalStadium {} | ObstacleShape::VerticalStadium {} => {}
            ObstacleShape::RoundedSquare { corner_fraction } | ObstacleShape::Diamond { corner_fraction } => {
                if !(*corner_fraction > 0.0 && *corner_fraction < 0.5) {
                    c.fail("obstacle.shape.corner_fraction", corner_fraction, "must be strictly between 0 and 0.5");
                }
            }
            ObstacleShape::SymmetricAerofoil { r1, r2, l } => {
                c.positive("obstacle.shape.r1", *r1);
                c.positive("obstacle.shape.r2", *r2);
                c.positive("obstacle.shape.l", *l);
                if *l > 0.0 && *l <= (r1 - r2).abs() {
                    c.fail(
                        "obstacle.shape.l",
                        l,
                        &format!("must exceed |r1 - r2| = {} (else one circle contains the other)", (r1 - r2).abs()),
                    );
                }
            }
            ObstacleShape::AsymmetricAerofoil { r1, r2, theta1_degrees } => {
                c.positive("obstacle.shape.r1", *r1);
                c.positive("obstacle.shape.r2", *r2);
                if !(*theta1_degrees > 0.0 && *theta1_degrees < 180.0) {
                    c.fail("obstacle.shape.theta1_degrees", theta1_degrees, "must be strictly between 0 and 180");
                }
            }
            ObstacleShape::FlatBottomedAerofoil { leading, trailing, upper, height } => {
                c.positive("obstacle.shape.leading", *leading);
                c.positive("obstacle.shape.trailing", *trailing);
                c.positive("obstacle.shape.upper", *upper);
                c.positive("obstacle.shape.height", *height);
            }
            ObstacleShape::RoundedPolygon { corners, radius } => {
                if corners.len() < 3 {
                    c.fail("obstacle.shape.corners", format!("{corners:?}"), "need at least 3 corners");
                }
                if let Some(bad) = corners.iter().find(|p| !(p[0].is_finite() && p[1].is_finite())) {
                    c.fail("obstacle.shape.corners", format!("{bad:?}"), "every coordinate must be finite");
                }
                c.positive("obstacle.shape.radius", *radius);
            }
            ObstacleShape::Ellipse { aspect, tolerance } => {
                c.at_least("obstacle.shape.aspect", *aspect, 1.0);
                c.positive("obstacle.shape.tolerance", *tolerance);
            }
            ObstacleShape::Custom { pieces } => {
                if pieces.is_empty() {
                    c.fail("obstacle.shape.pieces", "[]", "need at least one piece");
                }
            }
        }
        c.positive("obstacle.area_ratio", obstacle.area_ratio);
        if let Some(centre) = obstacle.centre
            && !(centre[0].is_finite() && centre[1].is_finite())
        {
            c.fail("obstacle.centre", format!("{centre:?}"), "both coordinates must be finite");
        }
        if !obstacle.incidence_degrees.is_finite() {
            c.fail("obstacle.incidence_degrees", obstacle.incidence_degrees, "must be finite");
        }
        if obstacle.growth_steps < 1 {
            c.fail("obstacle.growth_steps", obstacle.growth_steps, "need at least 1 growth step");
        }
        if !channel_ok || c.problems.len() > before {
            return;
        }

        let spec = self.obstacle_spec(obstacle);
        let area = obstacle.area_ratio * self.mean_bubble_area();
        let outline = match outline::build(&spec.shape, area, spec.centre, spec.incidence) {
            Ok(o) => o,
            Err(e) => {
                c.fail("obstacle.shape", shape_value(&obstacle.shape), &format!("cannot build the outline: {e}"));
                return;
            }
        };
        // Films need room between the obstacle and a wall, and the outline must lie inside one
        // period in x (and in y on a torus): at least one T1 length on every side.
        let margin = self.solver_options().t1_length;
        let (lo, hi) = outline.bounds();
        let (length, width) = (self.channel.length, self.channel.width);
        let inside = lo.x > margin && hi.x < length - margin && lo.y > margin && hi.y < width - margin;
        if !inside {
            c.fail(
                "obstacle.area_ratio",
                obstacle.area_ratio,
                &format!(
                    "the obstacle (x from {:.6} to {:.6}, y from {:.6} to {:.6}, centre [{}, {}]) does not fit inside \
                     the channel (0, {length}) x (0, {width}) with a margin of topology.t1_length = {margin}: lower \
                     obstacle.area_ratio or move obstacle.centre",
                    lo.x, hi.x, lo.y, hi.y, spec.centre.x, spec.centre.y
                ),
            );
        }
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

    /// Mean bubble area `A_b`: the channel's area over the number of bubbles (the unit of
    /// `obstacle.area_ratio`).
    pub fn mean_bubble_area(&self) -> f64 {
        self.channel.length * self.channel.width / self.foam.bubbles as f64
    }

    /// The `[recording]` keys, defaults for what is absent.
    pub fn recording_settings(&self) -> Recording {
        self.recording.clone().unwrap_or_default()
    }

    /// The `[run]` keys, defaults for what is absent.
    pub fn run_settings(&self) -> Run {
        self.run.clone().unwrap_or_default()
    }

    /// The obstacle of `[obstacle]` with its defaults filled in and angles in radians.
    fn obstacle_spec(&self, obstacle: &Obstacle) -> ObstacleSpec {
        let [x, y] = obstacle.centre.unwrap_or([0.5 * self.channel.length, 0.5 * self.channel.width]);
        ObstacleSpec {
            shape: obstacle.shape.to_shape(),
            area_ratio: obstacle.area_ratio,
            centre: Vec2::new(x, y),
            incidence: obstacle.incidence_degrees.to_radians(),
            growth_steps: obstacle.growth_steps,
        }
    }

    /// Everything `foamflow run` needs: the foam, the solver options, the obstacle (if any) and
    /// the run's length and push.
    pub fn flow_spec(&self) -> FlowSpec {
        let run = self.run_settings();
        FlowSpec {
            foam: self.foam_spec(),
            solver: self.solver_options(),
            obstacle: self.obstacle.as_ref().map(|o| self.obstacle_spec(o)),
            area_step: run.area_step,
            iterations: run.iterations,
            transient: run.transient,
            checkpoint_every: self.recording_settings().checkpoint_every,
        }
    }
}

/// A shape as written in a scene (an inline TOML table), for messages.
fn shape_value(shape: &ObstacleShape) -> String {
    match toml::Value::try_from(shape) {
        Ok(toml::Value::Table(t)) => {
            let mut items = vec![format!("kind = \"{}\"", shape.kind())];
            items.extend(t.iter().filter(|(k, _)| *k != "kind").map(|(k, v)| format!("{k} = {v}")));
            format!("{{ {} }}", items.join(", "))
        }
        _ => format!("{{ kind = \"{}\" }}", shape.kind()),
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

    /// A custom outline builds when it is valid; its defects are errors naming the key and the
    /// piece.
    #[test]
    fn custom_outlines_are_validated() {
        let scene = |pieces: &str| {
            format!(
                "[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = 300\n[obstacle]\narea_ratio = 4.0\n\
                 shape = {{ kind = \"custom\", pieces = [{pieces}] }}\n"
            )
        };
        let seg = |a: [f64; 2], b: [f64; 2]| format!("{{ segment = {{ from = {a:?}, to = {b:?} }} }}");
        let arc = |c: [f64; 2], start: f64, sweep: f64| {
            format!(
                "{{ arc = {{ centre = {c:?}, radius = 1.0, start_degrees = {start:?}, sweep_degrees = {sweep:?} }} }}"
            )
        };
        // A capsule (a horizontal stadium of side 2): bottom, right cap, top, left cap.
        let capsule = [
            seg([-1.0, -1.0], [1.0, -1.0]),
            arc([1.0, 0.0], -90.0, 180.0),
            seg([1.0, 1.0], [-1.0, 1.0]),
            arc([-1.0, 0.0], 90.0, 180.0),
        ];
        let spec = parse(&scene(&capsule.join(", "))).unwrap().flow_spec();
        let o = spec.obstacle.unwrap();
        let built = outline::build(&o.shape, 0.01, o.centre, o.incidence).unwrap();
        let stadium = outline::build(&Shape::HorizontalStadium, 0.01, o.centre, o.incidence).unwrap();
        // The same shape as the named stadium (perimeter to rounding).
        assert!((built.perimeter() - stadium.perimeter()).abs() < 1e-12 * stadium.perimeter());
        // A "D" (flat side and half circle) has corners: not tangent-continuous.
        let d = [seg([0.0, 1.0], [0.0, -1.0]), arc([0.0, 0.0], -90.0, 180.0)].join(", ");
        let e = err(&scene(&d));
        assert!(e.contains("obstacle.shape") && e.contains("piece"), "{e}");
        // Not closed: the capsule without its left cap.
        let e = err(&scene(&capsule[..3].join(", ")));
        assert!(e.contains("obstacle.shape") && e.contains("piece"), "{e}");
        // Clockwise: the capsule run backwards is an error too.
        let backwards = [
            arc([-1.0, 0.0], 270.0, -180.0),
            seg([-1.0, 1.0], [1.0, 1.0]),
            arc([1.0, 0.0], 90.0, -180.0),
            seg([1.0, -1.0], [-1.0, -1.0]),
        ];
        let e = err(&scene(&backwards.join(", ")));
        assert!(e.contains("obstacle.shape"), "{e}");
        // Too long for the channel (a_r = 250 of 300 bubbles in a 1 x 0.8 channel: 1.2 long).
        let e = err(&scene(&capsule.join(", ")).replace("area_ratio = 4.0", "area_ratio = 250.0"));
        assert!(e.contains("obstacle"), "{e}");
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
    fn obstacle_and_run_defaults() {
        let s = parse(MINIMAL).unwrap();
        let f = s.flow_spec();
        assert!(f.obstacle.is_none());
        assert_eq!((f.iterations, f.transient, f.area_step), (1500, 600, 5e-4));
        let s =
            parse(&format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"circle\" }}\narea_ratio = 2\n[run]\n")).unwrap();
        let o = s.flow_spec().obstacle.unwrap();
        // The centre of the channel, no incidence, 10 growth steps.
        assert_eq!((o.area_ratio, o.centre, o.incidence, o.growth_steps), (2.0, Vec2::new(0.5, 0.4), 0.0, 10));
        assert_eq!(s.run_settings(), Run::default());
        for (shape, expected) in [
            ("{ kind = \"rounded_square\" }", Shape::square()),
            ("{ kind = \"diamond\" }", Shape::diamond()),
            ("{ kind = \"ellipse\", aspect = 2 }", Shape::Ellipse { aspect: 2.0, tolerance: 1e-4 }),
        ] {
            let s = parse(&format!("{MINIMAL}[obstacle]\nshape = {shape}\narea_ratio = 2\n")).unwrap();
            assert_eq!(s.flow_spec().obstacle.unwrap().shape, expected, "{shape}");
        }
    }

    #[test]
    fn every_obstacle_and_run_key_reaches_the_flow_spec() {
        let s = parse(&format!(
            "{MINIMAL}[obstacle]\nshape = {{ kind = \"asymmetric_aerofoil\", r1 = 3, r2 = 0.75, theta1_degrees = 30 }}\n\
             area_ratio = 2\ncentre = [0.45, 0.3]\nincidence_degrees = -90\ngrowth_steps = 3\n\
             [run]\niterations = 40\ntransient = 39\narea_step = 1e-3\n"
        ))
        .unwrap();
        let f = s.flow_spec();
        assert_eq!((f.iterations, f.transient, f.area_step), (40, 39, 1e-3));
        let o = f.obstacle.unwrap();
        assert_eq!(o.shape, Shape::AsymmetricAerofoil { r1: 3.0, r2: 0.75, theta1: 30f64.to_radians() });
        assert_eq!((o.area_ratio, o.centre, o.growth_steps), (2.0, Vec2::new(0.45, 0.3), 3));
        assert!((o.incidence + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        // The foam and solver keys reach the flow spec as they reach foam_spec and solver_options.
        assert_eq!(f.foam.bubbles, 30);
        assert_eq!(f.solver.max_newton_steps, s.solver_options().max_newton_steps);

        for (shape, expected) in [
            ("{ kind = \"circle\" }", Shape::Circle),
            ("{ kind = \"horizontal_stadium\" }", Shape::HorizontalStadium),
            ("{ kind = \"vertical_stadium\" }", Shape::VerticalStadium),
            ("{ kind = \"rounded_square\", corner_fraction = 0.25 }", Shape::RoundedSquare { corner_fraction: 0.25 }),
            ("{ kind = \"diamond\", corner_fraction = 0.2 }", Shape::Diamond { corner_fraction: 0.2 }),
            (
                "{ kind = \"symmetric_aerofoil\", r1 = 1, r2 = 0.5, l = 3.4 }",
                Shape::SymmetricAerofoil { r1: 1.0, r2: 0.5, l: 3.4 },
            ),
            (
                "{ kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = 0.17, upper = 3.46, height = 1.59 }",
                Shape::flat_bottomed_figure_7b(),
            ),
            (
                "{ kind = \"rounded_polygon\", corners = [[0, 0], [2, 0], [1, 1.5]], radius = 0.1 }",
                Shape::RoundedPolygon {
                    corners: vec![Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(1.0, 1.5)],
                    radius: 0.1,
                },
            ),
            ("{ kind = \"ellipse\", aspect = 3, tolerance = 1e-3 }", Shape::Ellipse { aspect: 3.0, tolerance: 1e-3 }),
        ] {
            let s = parse(&format!("{MINIMAL}[obstacle]\nshape = {shape}\narea_ratio = 2\n")).unwrap();
            assert_eq!(s.flow_spec().obstacle.unwrap().shape, expected, "{shape}");
            assert_eq!(s.obstacle.as_ref().unwrap().shape.to_shape(), expected);
        }
    }

    #[test]
    fn bad_obstacle_and_run_values_are_named_with_their_key_path() {
        let obstacle = |body: &str| format!("{MINIMAL}[obstacle]\n{body}\n");
        let circle = "shape = { kind = \"circle\" }";
        let cases: Vec<(String, &str)> = vec![
            (obstacle(&format!("{circle}\narea_ratio = 0")), "obstacle.area_ratio = 0:"),
            (obstacle(&format!("{circle}\narea_ratio = nan")), "obstacle.area_ratio = NaN:"),
            // 200 bubble areas: a circle of diameter 0.71 in a channel 0.8 wide, 1 long but 30
            // bubbles, so A_b = 0.0267 and the circle is far too big.
            (obstacle(&format!("{circle}\narea_ratio = 20")), "obstacle.area_ratio = 20: the obstacle (x from"),
            (obstacle(&format!("{circle}\narea_ratio = 1\ncentre = [0.5, 0.05]")), "move obstacle.centre"),
            (obstacle(&format!("{circle}\narea_ratio = 1\ncentre = [0.01, 0.4]")), "obstacle.area_ratio = 1:"),
            (obstacle(&format!("{circle}\narea_ratio = 1\ncentre = [inf, 0.4]")), "obstacle.centre = [inf, 0.4]:"),
            (
                obstacle(&format!("{circle}\narea_ratio = 1\nincidence_degrees = nan")),
                "obstacle.incidence_degrees = NaN:",
            ),
            (obstacle(&format!("{circle}\narea_ratio = 1\ngrowth_steps = 0")), "obstacle.growth_steps = 0:"),
            (
                obstacle("shape = { kind = \"rounded_square\", corner_fraction = 0.5 }\narea_ratio = 1"),
                "obstacle.shape.corner_fraction = 0.5:",
            ),
            (
                obstacle("shape = { kind = \"diamond\", corner_fraction = 0 }\narea_ratio = 1"),
                "obstacle.shape.corner_fraction = 0:",
            ),
            (
                obstacle("shape = { kind = \"symmetric_aerofoil\", r1 = -1, r2 = 1, l = 3 }\narea_ratio = 1"),
                "obstacle.shape.r1 = -1:",
            ),
            (
                obstacle("shape = { kind = \"symmetric_aerofoil\", r1 = 2, r2 = 0.5, l = 1 }\narea_ratio = 1"),
                "obstacle.shape.l = 1: must exceed |r1 - r2| = 1.5",
            ),
            (
                obstacle(
                    "shape = { kind = \"asymmetric_aerofoil\", r1 = 3, r2 = 0.75, theta1_degrees = 180 }\narea_ratio = 1",
                ),
                "obstacle.shape.theta1_degrees = 180:",
            ),
            (
                obstacle(
                    "shape = { kind = \"asymmetric_aerofoil\", r1 = 3, r2 = 0, theta1_degrees = 30 }\narea_ratio = 1",
                ),
                "obstacle.shape.r2 = 0:",
            ),
            (
                obstacle(
                    "shape = { kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = 0.17, upper = 0.3, height = 1.59 }\n\
                     area_ratio = 1",
                ),
                // The shape as written (keys after `kind` in the TOML library's order), then why.
                "obstacle.shape = { kind = \"flat_bottomed_aerofoil\", ",
            ),
            (
                obstacle(
                    "shape = { kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = -0.17, upper = 3, height = 1 }\n\
                     area_ratio = 1",
                ),
                "obstacle.shape.trailing = -0.17:",
            ),
            (
                obstacle(
                    "shape = { kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = 0.17, upper = 0.3, height = 1.59 }\n\
                     area_ratio = 1",
                ),
                "}: cannot build the outline: impossible shape: the upper radius must exceed both edge radii",
            ),
            (
                obstacle(
                    "shape = { kind = \"rounded_polygon\", corners = [[0, 0], [1, 0]], radius = 0.1 }\narea_ratio = 1",
                ),
                "obstacle.shape.corners = [[0.0, 0.0], [1.0, 0.0]]: need at least 3 corners",
            ),
            (
                obstacle(
                    "shape = { kind = \"rounded_polygon\", corners = [[0, 0], [1, 0], [0, 1]], radius = 0 }\narea_ratio = 1",
                ),
                "obstacle.shape.radius = 0:",
            ),
            (
                // Clockwise corners.
                obstacle(
                    "shape = { kind = \"rounded_polygon\", corners = [[0, 0], [0, 1], [1, 0]], radius = 0.1 }\narea_ratio = 1",
                ),
                "cannot build the outline: impossible shape: corner 0 is not convex",
            ),
            (obstacle("shape = { kind = \"ellipse\", aspect = 0.5 }\narea_ratio = 1"), "obstacle.shape.aspect = 0.5:"),
            (
                obstacle("shape = { kind = \"ellipse\", aspect = 2, tolerance = 0 }\narea_ratio = 1"),
                "obstacle.shape.tolerance = 0:",
            ),
            (format!("{MINIMAL}[run]\niterations = 0\n"), "run.iterations = 0:"),
            (
                format!("{MINIMAL}[run]\niterations = 10\ntransient = 10\n"),
                "run.transient = 10: must be below run.iterations = 10",
            ),
            (format!("{MINIMAL}[run]\niterations = 100\n"), "run.transient = 600:"),
            (format!("{MINIMAL}[run]\narea_step = 0\n"), "run.area_step = 0:"),
            (format!("{MINIMAL}[run]\narea_step = -5e-4\n"), "run.area_step = -0.0005:"),
        ];
        for (text, expected) in cases {
            let e = err(&text);
            assert!(e.contains(expected), "expected `{expected}` in: {e}");
            assert!(e.contains("test.toml"), "{e}");
        }
        // A bad channel is reported, and the obstacle is not built on it.
        let e = err(
            "[channel]\nlength = -1.0\nwidth = 0.8\n[foam]\nbubbles = 30\n[obstacle]\nshape = { kind = \"circle\" }\narea_ratio = 1\n",
        );
        assert!(e.contains("channel.length = -1:") && !e.contains("obstacle"), "{e}");
        // The margin is one T1 length: a circle touching the wall zone fails with the default
        // t1_length and fits with t1_length = 0.
        let near = "[obstacle]\nshape = { kind = \"circle\" }\narea_ratio = 1\ncentre = [0.5, 0.0927]\n";
        // Radius sqrt(0.8 / 30 / pi) = 0.09213: the bottom is at 0.00057, inside 1e-3 of the wall.
        assert!(err(&format!("{MINIMAL}{near}")).contains("topology.t1_length = 0.001"));
        assert!(parse(&format!("{MINIMAL}{near}[topology]\nt1_length = 0\n")).is_ok());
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

    /// The cross-sections quoted in the scenes' comments, in units of the bubble diameter
    /// `d_b = sqrt(4 A_b / pi)`.
    #[test]
    fn the_scenes_cross_sections_are_as_their_comments_say() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let height = |name: &str| {
            let s = Scene::load(dir.join(name)).unwrap();
            let o = s.flow_spec().obstacle.unwrap();
            let outline = outline::build(&o.shape, o.area_ratio * s.mean_bubble_area(), o.centre, o.incidence).unwrap();
            let (lo, hi) = outline.bounds();
            (hi.y - lo.y) / (4.0 * s.mean_bubble_area() / std::f64::consts::PI).sqrt()
        };
        for (name, expected) in [
            ("circle.toml", 10f64.sqrt()),
            ("horizontal-stadium.toml", 2.10),
            ("vertical-stadium.toml", 4.19),
            ("rounded-square.toml", 2.82),
            ("diamond.toml", 3.70),
            ("ellipse-45.toml", 4.61),
            ("symmetric-aerofoil.toml", 2.10),
            ("asymmetric-aerofoil.toml", 2.00),
            ("flat-bottomed-aerofoil.toml", 1.68),
        ] {
            let h = height(name);
            assert!((h - expected).abs() < 0.006, "{name}: H/d_b = {h}, the comment says {expected}");
        }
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
