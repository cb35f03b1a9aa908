//! Inserting the obstacle into a relaxed foam and growing it to its final size, as in the paper:
//! the bubble at the obstacle's centre becomes a small copy of the outline, which then grows in
//! steps, each relaxed with T1s.
use super::{FlowError, ObstacleSpec};
use crate::geometry::Vec2;
use crate::geometry::arc;
use crate::geometry::domain::Domain;
use crate::geometry::outline::{self, Outline};
use crate::network::{Anchor, Boundary, BubbleId, FilmId, Network, Side, Vertex};
use crate::solver::{RelaxReport, SolverError, SolverOptions, relax};
use crate::topology;

/// Times one growth step may slide feet on and retry before it is halved instead: the relaxation
/// after a slide can slide them off again.
const FOOT_RETRIES: usize = 3;
/// The first copy of the obstacle is this fraction (linear) of the largest that fits in the
/// captured bubble.
const SMALL_COPY_MARGIN: f64 = 0.8;

/// Replace the network's obstacle by `outline`, a scaled and moved copy of it: every
/// obstacle vertex keeps its fraction of the perimeter. When a free vertex or film would end up
/// inside the new outline the network is unchanged and the error lists the films joining such a
/// vertex to the obstacle (their feet should slide on first; empty if none does).
fn set_obstacle(net: &mut Network, outline: Outline) -> Result<(), Vec<FilmId>> {
    let old = net.obstacle.as_ref().expect("growing an inserted obstacle");
    let ratio = outline.perimeter() / old.perimeter();
    let (lo, hi) = outline.bounds();
    let near = |p: Vec2| p.x > lo.x && p.x < hi.x && p.y > lo.y && p.y < hi.y;
    let mut moved = net.clone();
    for v in moved.vertices.iter_mut() {
        if let Anchor::Obstacle { s } = v.anchor {
            let s = outline.wrap(s * ratio);
            *v = Vertex { pos: outline.point(s), anchor: Anchor::Obstacle { s } };
        }
    }
    let swallowed: Vec<bool> =
        moved.vertices.iter().map(|v| v.anchor == Anchor::Free && near(v.pos) && outline.contains(v.pos)).collect();
    let mut bad = false;
    let mut feet = Vec::new();
    for (fi, f) in moved.films.iter().enumerate() {
        let mid = moved.vertices[f.ends[0]].pos + arc::point_at(moved.chord(fi), f.phi, 0.5);
        let inside = swallowed[f.ends[0]] || swallowed[f.ends[1]] || (near(mid) && outline.contains(mid));
        if inside {
            bad = true;
            let on_obstacle = f.ends.iter().any(|&v| moved.vertices[v].anchor.obstacle_s().is_some());
            if on_obstacle {
                feet.push(fi);
            }
        }
    }
    moved.obstacle = Some(outline);
    if bad || moved.validate().is_err() {
        return Err(feet);
    }
    *net = moved;
    Ok(())
}

/// The captured bubble's area while the obstacle is smaller than it: its neighbours keep the
/// wedge of it each gained at insertion and give it back as the obstacle grows over it, so that
/// no bubble has to change its area suddenly when the obstacle is put in.
#[derive(Clone)]
struct Hole {
    /// Target area of the captured bubble.
    area: f64,
    /// Per bubble, its share of the hole (they add up to 1; all 0 if the first copy of the
    /// obstacle already covers it).
    shares: Vec<f64>,
}

impl Hole {
    /// What is left of the hole around an obstacle of area `obstacle`.
    fn left(&self, obstacle: f64) -> f64 {
        (self.area - obstacle).max(0.0)
    }
}

/// What the bubbles' targets during growth are made of: their targets at insertion (scaled to
/// fill the channel at every step) and their shares of the hole.
#[derive(Clone)]
struct GrowthTargets {
    base: Vec<f64>,
    hole: Hole,
}

impl GrowthTargets {
    /// After the pinch-off of `parent` into itself and the last bubble `new`: the two share the
    /// parent's base target and hole share in proportion to the targets the pinch-off gave them.
    fn split(&mut self, net: &Network, parent: BubbleId, new: BubbleId) {
        let (tp, tn) = (net.bubbles[parent].target_area, net.bubbles[new].target_area);
        let fraction = tn / (tp + tn);
        for values in [&mut self.base, &mut self.hole.shares] {
            let moved = values[parent] * fraction;
            values[parent] -= moved;
            values.push(moved);
        }
    }
}

/// Targets of the bubbles around an obstacle of area `obstacle`: what is left of the hole goes
/// to the captured bubble's neighbours (their shares), and the base targets are scaled to fill
/// the rest of the channel. The scaled targets add up to the free area only to ~n ulps, and the
/// geometric sum of the areas (any state) differs from `domain - obstacle` by round-off: the last
/// bubble, whose constraint the solver drops as implied, takes what the others leave of the
/// geometric sum, so that the constraints are consistent to the last digit.
fn fit_targets(net: &mut Network, base: &[f64], hole: &Hole, obstacle: f64) {
    let left = hole.left(obstacle);
    let free = net.domain.area() - obstacle - left;
    let sum: f64 = base.iter().sum();
    for ((b, t), share) in net.bubbles.iter_mut().zip(base).zip(&hole.shares) {
        b.target_area = t * free / sum + share * left;
    }
    let n = net.bubbles.len();
    let geometric: f64 = (0..n).map(|b| net.area(b)).sum();
    let others: f64 = net.bubbles[..n - 1].iter().map(|b| b.target_area).sum();
    net.bubbles[n - 1].target_area = geometric - others;
}

/// Insertion as in the paper: the bubble containing the obstacle's centre becomes the obstacle
/// (its corners move onto a small copy of the outline, one coordinate each, and its films go),
/// then the obstacle grows in steps to its final area, each relaxed with T1s. The final area is
/// `a_r` times the mean bubble area left around it: `a_r * A / (N - 1 + a_r)` for a channel of
/// area `A` and `N` bubbles before insertion. Returns the final pressures.
pub(super) fn insert_obstacle(
    net: &mut Network,
    spec: &ObstacleSpec,
    opts: &SolverOptions,
) -> Result<Vec<f64>, FlowError> {
    let fail = |m: String| FlowError::Obstacle(m);
    if !(spec.area_ratio.is_finite() && spec.area_ratio > 0.0) {
        return Err(fail(format!("the area ratio must be positive, not {}", spec.area_ratio)));
    }
    let nb = net.bubbles.len();
    if nb < 3 {
        return Err(fail(format!("a foam of {nb} bubbles is too small for an obstacle")));
    }
    let final_area = spec.area_ratio * net.domain.area() / (nb as f64 - 1.0 + spec.area_ratio);
    let final_outline =
        outline::build(&spec.shape, final_area, spec.centre, spec.incidence).map_err(|e| fail(e.to_string()))?;
    check_fits(&final_outline, &net.domain)?;
    let centre = final_outline.centroid();
    let Some((b0, corners)) = bubble_at(net, centre) else {
        return Err(fail(format!("no bubble contains the obstacle centre ({}, {})", centre.x, centre.y)));
    };
    if net.bubbles[b0].sides.iter().any(|s| matches!(s, Side::Contact { .. })) {
        return Err(fail(format!(
            "the bubble at the obstacle centre ({}, {}) touches a wall: move the obstacle away from the walls",
            centre.x, centre.y
        )));
    }
    let mut growth = Growth {
        final_outline,
        final_area,
        centre,
        start_centre: centre,
        start_area: 0.0,
        targets: GrowthTargets { base: Vec::new(), hole: Hole { area: 0.0, shares: Vec::new() } },
    };
    let (small, s_corner) = growth.first_copy(net, b0, &corners)?;
    let b0_area = capture(net, b0, &corners, small, &s_corner)?;
    growth.share_hole(net, b0_area);
    growth.grow(net, spec.growth_steps, opts, nb)
}

/// The obstacle's growth from its first copy to its final outline.
struct Growth {
    final_outline: Outline,
    final_area: f64,
    /// The final outline's centroid, and where the first copy is centred (it moves to the
    /// centroid while it grows).
    centre: Vec2,
    start_centre: Vec2,
    /// The first copy's area.
    start_area: f64,
    targets: GrowthTargets,
}

impl Growth {
    /// The final outline scaled by `scale` (linear) and centred at `c`.
    fn copy_at(&self, scale: f64, c: Vec2) -> Outline {
        self.final_outline.scaled(scale, self.centre).translated(c - self.centre)
    }

    /// The first copy of the outline inside the polygon `corners` of bubble `b0`: the largest
    /// that fits (by bisection on its linear scale), shrunk by SMALL_COPY_MARGIN to keep clear
    /// of the corners, with the places of the corners on it. The obstacle centre can lie near
    /// the bubble's edge, where only a tiny copy fits, whose contacts are shorter than l_c and
    /// whose spokes nearly meet: then the copy starts at the polygon's centroid instead and
    /// moves to the obstacle centre while it grows.
    fn first_copy(&mut self, net: &Network, b0: BubbleId, corners: &[Vec2]) -> Result<(Outline, Vec<f64>), FlowError> {
        let fail = |m: String| FlowError::Obstacle(m);
        let largest_copy = |c: Vec2| {
            let samples = 64;
            let fits = |scale: f64| {
                let candidate = self.copy_at(scale, c);
                let perimeter = candidate.perimeter();
                (0..samples).all(|k| polygon_contains(corners, candidate.point(perimeter * k as f64 / samples as f64)))
                    && corners.iter().all(|&q| !candidate.contains(q))
            };
            let (mut lo, mut hi) = (0.0, (net.area(b0) / self.final_area).sqrt());
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if fits(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let centre = self.centre;
        let (start_centre, largest) = [centre, polygon_centroid(corners)]
            .into_iter()
            .map(|c| (c, largest_copy(c)))
            .fold((centre, 0.0), |best, c| if c.1 > best.1 { c } else { best });
        if largest < 1e-6 {
            return Err(fail("no copy of the outline fits inside the bubble at its centre".into()));
        }
        self.start_centre = start_centre;
        let small = self.copy_at(SMALL_COPY_MARGIN * largest, start_centre);
        // The corners' places on the outline must keep their counter-clockwise order.
        let s_corner: Vec<f64> = corners.iter().map(|&q| small.project(q)).collect();
        let n = s_corner.len();
        let descents = (0..n).filter(|&k| s_corner[(k + 1) % n] <= s_corner[k]).count();
        if descents != 1 {
            return Err(fail(
                "the captured bubble's corners do not project onto the outline in order: move the obstacle centre"
                    .into(),
            ));
        }
        Ok((small, s_corner))
    }

    /// The targets at insertion, and each bubble's share of the hole: its area now less its
    /// scaled target with the whole hole (the captured bubble's target `b0_area`) filled, over
    /// the hole (the shares add up to 1; the neighbours hold nearly all of it).
    fn share_hole(&mut self, net: &Network, b0_area: f64) {
        let base: Vec<f64> = net.bubbles.iter().map(|b| b.target_area).collect();
        let start_area = net.obstacle.as_ref().map_or(0.0, |o| o.area());
        let mut hole = Hole { area: b0_area, shares: vec![0.0; base.len()] };
        let left = hole.left(start_area);
        let scale = (net.domain.area() - start_area - left) / base.iter().sum::<f64>();
        if left > 0.0 {
            hole.shares = (0..base.len()).map(|b| (net.area(b) - base[b] * scale) / left).collect();
        }
        (self.targets, self.start_area) = (GrowthTargets { base, hole }, start_area);
    }

    /// Grow geometrically in area in `growth_steps` steps, each relaxed; a step that would
    /// swallow a vertex or fails to relax is halved (at most six times in a row), and doubles
    /// back after each step that succeeds. Returns the final pressures (`nb`: the
    /// bubbles before insertion, which bound the forced contact changes).
    fn grow(
        &mut self,
        net: &mut Network,
        growth_steps: usize,
        opts: &SolverOptions,
        nb: usize,
    ) -> Result<Vec<f64>, FlowError> {
        let fail = |m: String| FlowError::Obstacle(m);
        let (final_area, start_area, centre, start_centre) =
            (self.final_area, self.start_area, self.centre, self.start_centre);
        let steps = growth_steps.max(1) as f64;
        let (mut done, mut step) = (0.0f64, 1.0 / steps);
        let mut area = start_area;
        let mut pressures;
        let relax_at = |net: &mut Network, targets: &mut GrowthTargets, area: f64| {
            relax_grown(net, targets, opts).map_err(|source| FlowError::Growth { area, target: final_area, source })
        };
        pressures = relax_at(net, &mut self.targets, area)?.pressures;
        let (mut forced_changes, mut retries, mut pinches) = (0, 0, 0);
        let l_c = opts.t1_length.max(1e-9);
        while done < 1.0 {
            let next = (done + step).min(1.0);
            let next_area = if next >= 1.0 { final_area } else { start_area * (final_area / start_area).powf(next) };
            let saved = (net.clone(), self.targets.clone());
            let outline = if next >= 1.0 {
                self.final_outline.clone()
            } else {
                self.copy_at((next_area / final_area).sqrt(), start_centre + (centre - start_centre) * next)
            };
            let grown = match set_obstacle(net, outline) {
                Ok(()) => true,
                Err(feet) if !feet.is_empty() => {
                    // Films about to be swallowed at their foot: slide them on to the obstacle
                    // (the contact change they would get on shrinking below l_c) and retry this
                    // step.
                    let changed = topology::change_films(net, &feet, opts.t1_length.max(1e-9));
                    forced_changes += changed.total();
                    retries += 1;
                    let room = forced_changes <= 4 * nb && retries <= FOOT_RETRIES;
                    if changed.total() > 0 && room && net.validate().is_ok() {
                        relax_at(net, &mut self.targets, area)?;
                        continue;
                    }
                    (*net, self.targets) = saved.clone();
                    false
                }
                // A film in the way, pressed against the outline: cut the bubble it presses (at
                // most MAX_PINCHES times per step) and retry the step.
                Err(_) if pinches < super::MAX_PINCHES && pinch_pressed(net, &mut self.targets, l_c) => {
                    pinches += 1;
                    relax_at(net, &mut self.targets, area)?;
                    continue;
                }
                Err(_) => false,
            };
            let relaxed = if grown { Some(relax_at(net, &mut self.targets, next_area)) } else { None };
            match relaxed {
                Some(Ok(report)) => {
                    pressures = report.pressures;
                    done = next;
                    area = next_area;
                    // A step halved at a hard place grows back once past it.
                    step = (2.0 * step).min(1.0 / steps);
                    (retries, pinches) = (0, 0);
                }
                other => {
                    (*net, self.targets) = saved;
                    step *= 0.5;
                    (retries, pinches) = (0, 0);
                    if step < 1.0 / (64.0 * steps) {
                        return Err(match other {
                            Some(Err(e)) => e,
                            _ => fail(format!(
                                "growing the obstacle beyond area {area:.6e} (target {final_area:.6e}) would swallow films"
                            )),
                        });
                    }
                }
            }
        }
        Ok(pressures)
    }
}

/// Relax at the current obstacle with the targets of `targets`. A relaxation whose line search is
/// blocked where the grown outline presses a film against a thin bubble is retried after that
/// bubble's pinch-off (as in the flow, at most [`super::MAX_PINCHES`] per growth step).
fn relax_grown(
    net: &mut Network,
    targets: &mut GrowthTargets,
    opts: &SolverOptions,
) -> Result<RelaxReport, SolverError> {
    let l_c = opts.t1_length.max(1e-9);
    let mut pinches = 0;
    loop {
        fit_targets(net, &targets.base, &targets.hole, net.obstacle.as_ref().map_or(0.0, |o| o.area()));
        match relax(net, opts) {
            Err(e @ SolverError::LineSearch { .. }) => {
                if !(pinches < super::MAX_PINCHES && pinch_pressed(net, targets, l_c)) {
                    return Err(e);
                }
                pinches += 1;
            }
            other => return other,
        }
    }
}

/// Cut the bubble that a film within `l_c` of the outline presses against the obstacle (the
/// closest such film), sharing its growth targets between the two parts: whether one was cut.
fn pinch_pressed(net: &mut Network, targets: &mut GrowthTargets, l_c: f64) -> bool {
    let candidates = topology::pinch::pinch_candidates(net, l_c);
    let pinched = candidates.iter().find_map(|c| topology::pinch::pinch_off(net, c, topology::NEW_FILM_FACTOR * l_c));
    if let Some(done) = &pinched {
        targets.split(net, done.parent, done.new);
    }
    pinched.is_some()
}

/// Bubble `b0` (whose polygon is `corners`) becomes the obstacle `small`: its corners move onto
/// the outline at `s_corner`, its films go, and its neighbours' sides with it become obstacle
/// contacts. Returns the captured bubble's target area.
fn capture(
    net: &mut Network,
    b0: BubbleId,
    corners: &[Vec2],
    small: Outline,
    s_corner: &[f64],
) -> Result<f64, FlowError> {
    let fail = |m: String| FlowError::Obstacle(m);
    let sides = net.bubbles[b0].sides.clone();
    let b0_films: Vec<FilmId> = sides
        .iter()
        .map(|s| match s {
            Side::Film { film, .. } => *film,
            Side::Contact { .. } => unreachable!("checked by the caller"),
        })
        .collect();
    // Each corner's third film (the spoke), with its far end in the cell frame of the corners.
    let mut spokes = Vec::with_capacity(s_corner.len());
    for (k, &side) in sides.iter().enumerate() {
        let u = net.side(side).from;
        let spoke = (0..net.films.len())
            .find(|&g| !b0_films.contains(&g) && net.films[g].ends.contains(&u))
            .ok_or_else(|| fail("the captured bubble's corner has no film leaving it".into()))?;
        let c = net.chord(spoke);
        let far = if net.films[spoke].ends[0] == u { corners[k] + c } else { corners[k] - c };
        spokes.push((u, spoke, far));
    }
    // Neighbours: their film sides with b0 become obstacle contacts (same direction).
    for &f in &b0_films {
        let film = net.films[f];
        let neighbour = if film.bubbles[0] == b0 { film.bubbles[1] } else { film.bubbles[0] };
        if neighbour == b0 {
            return Err(fail("the captured bubble borders itself".into()));
        }
        let sides = net.bubbles[neighbour].sides.clone();
        for (i, side) in sides.iter().enumerate() {
            if matches!(side, Side::Film { film, .. } if *film == f) {
                let d = net.side(*side);
                net.bubbles[neighbour].sides[i] =
                    Side::Contact { boundary: Boundary::Obstacle, from: d.from, to: d.to, shift: [0, 0] };
            }
        }
    }
    for (k, &(u, spoke, far)) in spokes.iter().enumerate() {
        let s = s_corner[k];
        net.vertices[u] = Vertex { pos: small.point(s), anchor: Anchor::Obstacle { s } };
        topology::reattach(net, spoke, u, u, far);
    }
    let mut doomed = b0_films.clone();
    doomed.sort_unstable_by(|a, b| b.cmp(a));
    for f in doomed {
        topology::remove_film(net, f);
    }
    let b0_area = net.bubbles[b0].target_area;
    net.bubbles.remove(b0);
    for f in net.films.iter_mut() {
        for b in f.bubbles.iter_mut() {
            if *b > b0 {
                *b -= 1;
            }
        }
    }
    net.obstacle = Some(small);
    net.validate().map_err(|e| fail(format!("inserting the obstacle left an invalid network: {e}")))?;
    Ok(b0_area)
}

/// The obstacle must lie strictly inside the fundamental cell (and between the walls).
fn check_fits(outline: &Outline, domain: &Domain) -> Result<(), FlowError> {
    let (lo, hi) = outline.bounds();
    let inside_x = lo.x > 0.0 && hi.x < domain.lx;
    let inside_y = lo.y > 0.0 && hi.y < domain.height();
    if inside_x && inside_y {
        Ok(())
    } else {
        Err(FlowError::Obstacle(format!(
            "the obstacle spans x {:.4}..{:.4}, y {:.4}..{:.4}: it must lie inside the channel cell 0..{} x 0..{}",
            lo.x,
            hi.x,
            lo.y,
            hi.y,
            domain.lx,
            domain.height()
        )))
    }
}

/// Whether `p` lies inside the closed polygon `poly`.
fn polygon_contains(poly: &[Vec2], p: Vec2) -> bool {
    let mut inside = false;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
            inside = !inside;
        }
    }
    inside
}

/// The area centroid of the closed polygon `poly` (counter-clockwise or not).
fn polygon_centroid(poly: &[Vec2]) -> Vec2 {
    let (mut twice_area, mut moment) = (0.0, Vec2::zeros());
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        let cross = a.x * b.y - a.y * b.x;
        twice_area += cross;
        moment += (a + b) * cross;
    }
    moment / (3.0 * twice_area)
}

/// The bubble whose polygon (some periodic image of it) contains `p`, with that image's corners.
fn bubble_at(net: &Network, p: Vec2) -> Option<(BubbleId, Vec<Vec2>)> {
    for b in 0..net.bubbles.len() {
        let poly = net.polygon(b);
        for i in -1..=1 {
            for j in -1..=1 {
                let off = net.domain.offset([i, j]);
                let image: Vec<Vec2> = poly.iter().map(|q| q + off).collect();
                if polygon_contains(&image, p) {
                    return Some((b, image));
                }
            }
        }
    }
    None
}
