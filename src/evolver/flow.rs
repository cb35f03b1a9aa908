//! The flow in the Surface Evolver, for the side-by-side benchmark (`foamflow bench --scale N
//! --evolver`): a prepared flow's foam written with its obstacle and its push, and the script
//! that runs the same quasistatic iterations there, one timed report per iteration.
//!
//! - **Obstacle**: a circle only (`constraint 3`, `(x - cx)^2 + (y - cy)^2 = R^2`), on which the
//!   obstacle vertices slide. An obstacle contact becomes one straight `density 0` edge on it, so
//!   a bubble's facet runs along the contact's chord: its body volume is its target area plus
//!   the obstacle's bulge into those chords ([`evolver_volume`]), and every body is fixed (with
//!   chords the areas no longer sum to a constant, so none is redundant). Straight films at
//!   foamflow's equilibrium are not at Evolver's (the chords' angles are not 120 degrees, their
//!   areas not the arcs'): [`flow_script`] relaxes first, untimed.
//! - **Push**: the x-moment of the fundamental domain that foamflow fixes (see
//!   [`crate::push::moment::film_seam_weights`]) is, up to a constant, a sum over the films on the
//!   seam of `D integral x dy + E c_y`. Each seam edge carries a method instance
//!   (`edge_vector_integral` of `(0, D x + E)`, one instance per distinct pair), and the quantity
//!   `push`, their sum, is `fixed`: raising its target by `lx dA` pushes the foam by the area `dA`
//!   across the seam, as foamflow's push does.
//! - **T1s**: Evolver's `t1_edgeswap` on films shorter than the T1 length, the swapped film then
//!   stretched to foamflow's new film length (Evolver's swap keeps the length), but only interior
//!   films away from the seam (both ends free, every bubble at both ends of one period offset):
//!   an edge swap at a wall, at the obstacle or on the seam would need the contact edges or the
//!   push's instances rebuilt, which Evolver does not do.
//! - **Iteration**: raise the target, at most [`MAX_PASSES`] `hessian_seek` passes (fewer when
//!   the energy changes by less than [`CONVERGED`] relative), then the edge swaps; `clock` times
//!   it.
use super::{ExportOptions, write_datafile};
use crate::geometry::Vec2;
use crate::geometry::outline::Piece;
use crate::network::{Anchor, Boundary, Network, Side};
use crate::push::moment;
use crate::topology::NEW_FILM_FACTOR;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The constraint number of the circular obstacle (1 and 2 are the walls).
pub const OBSTACLE_CONSTRAINT: usize = 3;

/// Most `hessian_seek` passes per iteration in Evolver.
pub const MAX_PASSES: usize = 4;

/// The relative energy change below which Evolver's preparation and passes stop.
pub const CONVERGED: f64 = 1e-12;

/// Most chunks (`g 25` and `hessian_seek`) of Evolver's untimed preparation.
pub const PREPARATION_CHUNKS: usize = 200;

/// Why a flow cannot be written for Evolver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlowExportError {
    #[error("the flow has no obstacle: the Evolver benchmark pushes a foam past one")]
    NoObstacle,
    #[error(
        "the obstacle is not a circle ({pieces} outline pieces): the Evolver benchmark writes only a circular \
         obstacle as an Evolver constraint"
    )]
    NotACircle { pieces: usize },
    #[error("the seam reaches the obstacle (bubbles touching it have different period offsets)")]
    SeamAtObstacle,
    #[error("the push offsets name {offsets} bubbles, the foam has {bubbles}")]
    Offsets { offsets: usize, bubbles: usize },
}

/// What the flow adds to the datafile: the circle, each film's seam weights `(D, E)` and
/// whether Evolver may swap it.
pub(super) struct FlowParts {
    centre: Vec2,
    radius: f64,
    seam: Vec<(f64, f64)>,
    swappable: Vec<bool>,
    /// Method instance of each distinct `(D, E)`, numbered from 1, keyed by their bits.
    instances: BTreeMap<(u64, u64), usize>,
    /// The push quantity's value at export (the sum of the seam edges' integrals).
    push_value: f64,
}

impl FlowParts {
    /// The obstacle's constraint, the T1 attribute and the push's method instances and quantity.
    pub(super) fn write_top(&self, s: &mut String) {
        let (c, r) = (self.centre, self.radius);
        let _ = writeln!(
            s,
            "constraint {OBSTACLE_CONSTRAINT} // the circular obstacle\nformula: (x - {:.17e})^2 + (y - {:.17e})^2 = \
             {:.17e}\n",
            c.x,
            c.y,
            r * r
        );
        s.push_str("define edge attribute ff_swap integer // 1: a film Evolver may swap (T1)\n\n");
        s.push_str("// The push: (D x + E) dy along each seam edge (see foamflow's src/evolver/flow.rs).\n");
        for (&(d, e), &i) in &self.instances {
            let _ = writeln!(
                s,
                "method_instance seam_{i} method edge_vector_integral\nvector_integrand:\nq1: 0\nq2: ({:.17e}) * x + \
                 ({:.17e})",
                f64::from_bits(d),
                f64::from_bits(e)
            );
        }
        let _ = write!(s, "quantity push fixed = {:.17e}", self.push_value);
        for i in self.instances.values() {
            let _ = write!(s, " method seam_{i}");
        }
        s.push_str("\n\n");
    }

    /// The extra attributes of film `film`'s edge: its push instance and whether it may swap.
    pub(super) fn edge_attributes(&self, film: usize) -> String {
        let mut out = String::new();
        let (d, e) = self.seam[film];
        if d != 0.0 {
            let _ = write!(out, " seam_{}", self.instances[&(d.to_bits(), e.to_bits())]);
        }
        let _ = write!(out, " ff_swap {}", u8::from(self.swappable[film]));
        out
    }
}

/// Evolver's volume of bubble `b`: its target area, plus the bulges of the obstacle into its
/// contacts' chords (Evolver's facet runs along the chord, so it counts them as the bubble's).
pub fn evolver_volume(net: &Network, b: usize) -> f64 {
    let mut a = net.bubbles[b].target_area;
    for &side in &net.bubbles[b].sides {
        if let Side::Contact { boundary: Boundary::Obstacle, from, to, .. } = side {
            a += net.obstacle_contact_area(from, to);
        }
    }
    a
}

/// The circle an outline is, if it is one: every piece an arc of one centre and radius.
fn circle(net: &Network) -> Result<(Vec2, f64), FlowExportError> {
    let outline = net.obstacle.as_ref().ok_or(FlowExportError::NoObstacle)?;
    let pieces = outline.pieces();
    let not_circle = FlowExportError::NotACircle { pieces: pieces.len() };
    let Some(&Piece::Arc { centre, radius, .. }) = pieces.first() else { return Err(not_circle) };
    let same = |p: &Piece| match *p {
        Piece::Arc { centre: c, radius: r, .. } => {
            (c - centre).norm() <= 1e-12 * radius && (r - radius).abs() <= 1e-12 * radius
        }
        Piece::Segment { .. } => false,
    };
    if pieces.iter().all(same) { Ok((centre, radius)) } else { Err(not_circle) }
}

/// The flow's foam `net` with the push's period `offsets` (those of its push constraint) as an
/// Evolver datafile, one straight edge per film: obstacle, push and swappable films as in the
/// module docs. One edge per film, as Evolver's foams are usually modelled: a film of several
/// edges would have 2-valent inner vertices, where an edge swap is no T1.
pub fn flow_datafile(net: &Network, offsets: &[i32]) -> Result<String, FlowExportError> {
    if offsets.len() != net.bubbles.len() {
        return Err(FlowExportError::Offsets { offsets: offsets.len(), bubbles: net.bubbles.len() });
    }
    let (centre, radius) = circle(net)?;
    // The writer wraps the network into the cell; the offsets follow the bubbles' first corners.
    let centroids = moment::unwrapped_centroids_x(net, offsets);
    let mut net = net.clone();
    net.wrap_into_cell();
    let offsets = moment::follow_offsets(&net, &centroids);
    let mut seam = Vec::new();
    if !moment::film_seam_weights(&net, &offsets, &mut seam) {
        return Err(FlowExportError::SeamAtObstacle);
    }
    let vertex_films = net.vertex_films();
    let swappable = net
        .films
        .iter()
        .enumerate()
        .map(|(fi, f)| {
            let interior = f.ends.iter().all(|&v| net.vertices[v].anchor == Anchor::Free);
            let one_offset = f
                .ends
                .iter()
                .flat_map(|&v| &vertex_films[v])
                .flat_map(|&g| net.films[g].bubbles)
                .all(|b| offsets[b] == offsets[f.bubbles[0]]);
            interior && one_offset && seam[fi].0 == 0.0
        })
        .collect();
    let mut parts = FlowParts { centre, radius, seam, swappable, instances: BTreeMap::new(), push_value: 0.0 };
    // Each seam edge's instance and integral of (D x + E) dy along its chord.
    for (fi, f) in net.films.iter().enumerate() {
        let (d, e) = parts.seam[fi];
        if d == 0.0 {
            continue;
        }
        let next = parts.instances.len() + 1;
        parts.instances.entry((d.to_bits(), e.to_bits())).or_insert(next);
        parts.push_value += moment::seam_term(net.vertices[f.ends[0]].pos, net.chord(fi), 0.0, (d, e));
    }
    let opts = ExportOptions { segments: 1, pin_translation: false };
    Ok(write_datafile(&net, &opts, Some(&parts)))
}

/// The Evolver script of `iterations` flow iterations pushing `area_step` each in a channel of
/// length `lx`, swapping films shorter than `t1_length`: first the untimed preparation (one
/// `@@PREP` line, see [`parse_preparation`]), then per iteration one `@@STEP` line (see
/// [`parse_steps`]).
pub fn flow_script(iterations: usize, area_step: f64, lx: f64, t1_length: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "ff_push := {:.17e}", lx * area_step);
    let _ = writeln!(s, "ff_lc := {t1_length:.17e}");
    let _ = writeln!(s, "ff_new := {:.17e}", NEW_FILM_FACTOR * t1_length);
    // A swapped edge keeps its length: it is stretched about its midpoint to foamflow's new film
    // length, so that it does not swap straight back.
    let _ = writeln!(
        s,
        "ff_step := {{ push.target := push.target + ff_push; ff_t0 := clock; ff_n := 0; ff_change := 1e30; \
         while (ff_n < {MAX_PASSES} and ff_change > {CONVERGED:e} * total_energy) do {{ ff_old := total_energy; \
         hessian_seek; ff_change := abs(ff_old - total_energy); ff_n += 1 }}; ff_swaps := 0; \
         foreach edge ee where ee.ff_swap == 1 and ee.length < ff_lc do {{ t1_edgeswap ee; ff_swaps += 1; \
         ff_s := (ff_new / ee.length - 1) / 2; ff_ex := ee.x; ff_ey := ee.y; \
         ee.vertex[1].x := ee.vertex[1].x - ff_s * ff_ex; ee.vertex[1].y := ee.vertex[1].y - ff_s * ff_ey; \
         ee.vertex[2].x := ee.vertex[2].x + ff_s * ff_ex; ee.vertex[2].y := ee.vertex[2].y + ff_s * ff_ey }}; \
         printf \"@@STEP %.17g %.17g %d %.17g %d %.17g %.17g\\n\", clock - ff_t0, total_energy, ff_n, ff_change, \
         ff_swaps, push.value - push.target, push.pressure }}"
    );
    // The preparation: conjugate gradient chunks with a Hessian line search each, as the
    // equilibrium study relaxes, to a relative energy change below CONVERGED (at most
    // PREPARATION_CHUNKS chunks), with the push free (foamflow prepares its foam without one),
    // then fixed where it is.
    let _ = writeln!(
        s,
        "U\nunfix push\nff_t0 := clock; ff_n := 0; ff_change := 1e30; while (ff_n < {PREPARATION_CHUNKS} and \
         ff_change > {CONVERGED:e} * total_energy) do {{ ff_old := total_energy; g 25; hessian_seek; ff_change := \
         abs(ff_old - total_energy); ff_n += 1 }}; printf \"@@PREP %.17g %.17g %d %.17g\\n\", clock - ff_t0, \
         total_energy, ff_n, ff_change\npush.target := push.value\nfix push"
    );
    for _ in 0..iterations {
        s.push_str("ff_step\n");
    }
    s
}

/// One Evolver iteration's report.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EvolverStep {
    /// CPU seconds of the iteration (Evolver's `clock`).
    pub seconds: f64,
    /// Total energy after it.
    pub energy: f64,
    /// `hessian_seek` passes taken (at most [`MAX_PASSES`]).
    pub passes: usize,
    /// The energy change of the last pass (relative convergence is `change / energy`).
    pub last_change: f64,
    /// Films swapped after the passes.
    pub swaps: usize,
    /// The push quantity's value minus its target after the passes.
    pub push_error: f64,
    /// The push quantity's Lagrange multiplier `dE / dQ` after the passes: `lx` times it is the
    /// pressure jump across the seam, and the channel width times that the drag.
    pub push_multiplier: f64,
}

/// Evolver's untimed preparation (the `@@PREP` line).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EvolverPreparation {
    pub seconds: f64,
    pub energy: f64,
    /// Chunks (`g 25` and `hessian_seek`) taken, at most [`PREPARATION_CHUNKS`].
    pub chunks: usize,
    /// The energy change of the last chunk.
    pub last_change: f64,
}

/// The numbers of the first output line tagged `tag` (echoed command lines are skipped).
fn tagged<'a>(stdout: &'a str, tag: &'a str) -> impl Iterator<Item = Vec<&'a str>> + 'a {
    stdout.lines().filter_map(move |line| {
        let rest = &line[line.find(tag)? + tag.len()..];
        (!rest.contains('%')).then(|| rest.split_whitespace().collect())
    })
}

/// The `@@PREP` line of Evolver's output.
pub fn parse_preparation(stdout: &str) -> Option<EvolverPreparation> {
    tagged(stdout, "@@PREP ").find_map(|t| {
        let [seconds, energy, chunks, last_change] = t.as_slice() else { return None };
        Some(EvolverPreparation {
            seconds: seconds.parse().ok()?,
            energy: energy.parse().ok()?,
            chunks: chunks.parse().ok()?,
            last_change: last_change.parse().ok()?,
        })
    })
}

/// Every `@@STEP` line of Evolver's output, in order.
pub fn parse_steps(stdout: &str) -> Vec<EvolverStep> {
    tagged(stdout, "@@STEP ")
        .filter_map(|t| {
            let [seconds, energy, passes, last_change, swaps, push_error, push_multiplier] = t.as_slice() else {
                return None;
            };
            Some(EvolverStep {
                seconds: seconds.parse().ok()?,
                energy: energy.parse().ok()?,
                passes: passes.parse().ok()?,
                last_change: last_change.parse().ok()?,
                swaps: swaps.parse().ok()?,
                push_error: push_error.parse().ok()?,
                push_multiplier: push_multiplier.parse().ok()?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Echoed command lines (their format strings) are skipped; short or unparsable lines too.
    #[test]
    fn the_reports_are_read_from_evolvers_output() {
        let out = "Enter command: ff_step := { printf \"@@STEP %.17g %.17g\\n\" }\n\
                   @@PREP 1.5 45.25 3 2e-12\n\
                   @@STEP 0.125 45.5 3 1e-15 2 -5e-17 0.75\n\
                   @@STEP 0.25 45.75 4\n\
                   @@STEP x 45.75 4 0 0 0 0\n\
                   noise @@STEP 0.5 46 4 3e-6 1 0 1.25\n";
        let prep = parse_preparation(out).unwrap();
        assert_eq!((prep.seconds, prep.energy, prep.chunks, prep.last_change), (1.5, 45.25, 3, 2e-12));
        let steps = parse_steps(out);
        assert_eq!(steps.len(), 2, "{steps:?}");
        assert_eq!(
            steps[0],
            EvolverStep {
                seconds: 0.125,
                energy: 45.5,
                passes: 3,
                last_change: 1e-15,
                swaps: 2,
                push_error: -5e-17,
                push_multiplier: 0.75
            }
        );
        assert_eq!((steps[1].passes, steps[1].swaps, steps[1].push_multiplier), (4, 1, 1.25));
        assert!(parse_preparation("@@STEP 1 2 3 4 5 6 7\n").is_none());
    }

    /// The script pushes `lx dA` per iteration, runs one step per iteration after the
    /// preparation, and bounds the passes and chunks.
    #[test]
    fn the_script_runs_each_iteration_once_after_its_preparation() {
        let s = flow_script(3, 5e-4, 2.0, 1e-3);
        assert!(s.starts_with("ff_push := 1.00000000000000002e-3\n"), "{s}");
        assert_eq!(s.lines().filter(|l| *l == "ff_step").count(), 3, "{s}");
        let prep = s.find("@@PREP").unwrap();
        assert!(s[prep..].find("fix push").is_some() && s.find("unfix push").unwrap() < prep, "{s}");
        assert!(s.contains(&format!("ff_n < {MAX_PASSES}")) && s.contains(&format!("ff_n < {PREPARATION_CHUNKS}")));
    }
}
