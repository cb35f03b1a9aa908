//! The paper's experiment: grow an obstacle in a relaxed foam, then push the foam past it in
//! quasistatic steps (push, relax with T1s, forces), one iteration at a time.
//!
//! The push is the x-moment constraint of [`crate::solver::PushConstraint`] (REFERENCE section 6):
//! each iteration its target rises by `lx * area_step`, so the foam moves by `area_step` across the
//! seam of the fundamental domain, which is kept opposite the obstacle.
use crate::forces::{ObstacleContact, ObstacleForces, obstacle_forces};
use crate::generate::{FoamSpec, voronoi_foam};
use crate::geometry::Vec2;
use crate::geometry::arc;
use crate::geometry::domain::{Domain, YBoundary};
use crate::geometry::outline::{self, Outline, Shape};
use crate::network::{Anchor, Boundary, BubbleId, FilmId, Network, Side, Vertex};
use crate::solver::dofs::State;
use crate::solver::{PushConstraint, RelaxReport, SolverError, SolverOptions, Workspace, moment, relax, relax_in};
use crate::topology::{self, PassCounts};
use serde::Serialize;
use std::time::Instant;

/// Most pieces a push is split into when its relaxation fails (see [`Flow::step`]).
pub const MAX_SPLIT: usize = 8;
/// The first copy of the obstacle is this fraction (linear) of the largest that fits in the
/// captured bubble.
const SMALL_COPY_MARGIN: f64 = 0.8;
/// Most pinch-offs in one relaxation.
const MAX_PINCHES: usize = 4;

/// The obstacle: its shape, size, place and orientation, and how it is grown.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleSpec {
    pub shape: Shape,
    /// Obstacle area over the mean area of the bubbles around it once it is grown,
    /// `a_r = A_obs / A_b` (so `A_obs = a_r A / (N - 1 + a_r)` for a channel of area `A` and `N`
    /// bubbles before insertion).
    pub area_ratio: f64,
    /// Centroid of the obstacle.
    pub centre: Vec2,
    /// Angle of incidence: rotation of the shape, counter-clockwise, radians.
    pub incidence: f64,
    /// Number of growth steps (geometric in area) from a small copy inside the captured bubble to
    /// the final size, each relaxed with T1s (a step is halved when it would swallow films).
    pub growth_steps: usize,
}

/// Everything a run needs.
#[derive(Clone, Debug)]
pub struct FlowSpec {
    pub foam: FoamSpec,
    /// Options of every relaxation (`push` is set by the run itself).
    pub solver: SolverOptions,
    /// `None`: the foam flows through an empty channel (no forces).
    pub obstacle: Option<ObstacleSpec>,
    /// Area pushed across the seam per iteration, dA (paper: 5e-4).
    pub area_step: f64,
    /// Number of push iterations (paper: 1500).
    pub iterations: usize,
    /// Iterations discarded as transient before averaging (paper: 600).
    pub transient: usize,
    /// At every multiple of this iteration the solver's kept KKT analysis is dropped, so that the
    /// state after it is exactly a recorded checkpoint's (a reused fill order changes round-off);
    /// 0: never. Part of the spec, not of the recording, so that results depend on the scene only.
    pub checkpoint_every: usize,
}

/// Default of [`FlowSpec::checkpoint_every`] (the scene's `recording.checkpoint_every`).
pub const DEFAULT_CHECKPOINT_EVERY: usize = 100;

/// What one iteration produced.
#[derive(Clone, Debug, Serialize)]
pub struct IterationRecord {
    /// 1-based iteration number.
    pub iteration: usize,
    /// Forces on the obstacle (absent without obstacle).
    pub forces: Option<ObstacleForces>,
    /// Jump of the pressure across the push seam, upstream minus downstream (`lx * mu`).
    pub push_pressure_jump: f64,
    /// Momentum check `W * push_pressure_jump - drag` (exact pressure force); absent without
    /// obstacle or with a y-periodic channel.
    pub momentum_residual: Option<f64>,
    /// Topological changes during this iteration's relaxation (each one in `topology.events`).
    pub topology: PassCounts,
    pub newton_steps: usize,
    /// Pieces the push was split into (1 unless its relaxation failed and was retried).
    pub pieces: usize,
    /// gamma * total film length at the end of the iteration.
    pub energy: f64,
    pub force_residual: f64,
    pub area_residual: f64,
    /// Wall-clock seconds of the iteration.
    pub seconds: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum FlowError {
    #[error("foam: {0}")]
    Foam(String),
    #[error("obstacle: {0}")]
    Obstacle(String),
    #[error("relaxing the initial foam failed: {0}")]
    InitialRelaxation(SolverError),
    #[error("growing the obstacle failed at area {area:.6e} (target {target:.6e}): {source}")]
    Growth { area: f64, target: f64, source: SolverError },
    #[error("iteration {iteration} failed: {source}")]
    Iteration { iteration: usize, source: SolverError },
}

/// The whole state of a run between iterations, as a checkpoint holds it (see
/// [`FlowSpec::checkpoint_every`]); the domain, gamma and obstacle outline of `net` are the
/// prepared flow's.
#[derive(Clone, Debug)]
pub struct FlowState {
    pub iteration: usize,
    pub net: Network,
    pub push: PushConstraint,
    pub multipliers: Vec<f64>,
    pub seam_x: f64,
    pub history: Vec<Equilibrium>,
}

/// A run in progress: the foam with its obstacle, and the push state.
pub struct Flow {
    pub net: Network,
    spec: FlowSpec,
    iteration: usize,
    push: PushConstraint,
    /// Multipliers of the last equilibrium (pressures, then the push multiplier): the warm start
    /// of the next relaxation.
    multipliers: Vec<f64>,
    /// The seam is kept at bubbles whose centroids are near `x_cut` (modulo lx), opposite the
    /// obstacle.
    x_cut: f64,
    /// The equilibria before the current one (oldest first, at most [`PREDICTOR_ORDER`]), for
    /// the predictor.
    history: Vec<Equilibrium>,
    /// Bubbles moved across the seam in this iteration, with the x shift of their images.
    seam_moves: Vec<(BubbleId, f64)>,
    /// Solver state shared by the iterations (the KKT analysis survives while the topology does).
    workspace: Workspace,
}

impl Flow {
    /// Generate and relax the foam, insert and grow the obstacle: the state before iteration 1.
    pub fn prepare(spec: &FlowSpec) -> Result<Flow, FlowError> {
        if !(spec.area_step.is_finite() && spec.area_step > 0.0) {
            return Err(FlowError::Foam(format!("the push area step must be positive, not {}", spec.area_step)));
        }
        let net = voronoi_foam(&spec.foam).map_err(|e| FlowError::Foam(e.to_string()))?;
        Self::from_foam(net, spec)
    }

    /// [`Flow::prepare`] from a given foam (`spec.foam` is not used): relax it, insert and grow
    /// the obstacle.
    pub fn from_foam(mut net: Network, spec: &FlowSpec) -> Result<Flow, FlowError> {
        let opts = SolverOptions { push: None, ..spec.solver.clone() };
        let mut multipliers = relax(&mut net, &opts).map_err(FlowError::InitialRelaxation)?.pressures;
        let x_cut = match &spec.obstacle {
            Some(obstacle) => {
                multipliers = insert_obstacle(&mut net, obstacle, &opts)?;
                obstacle.centre.x - 0.5 * net.domain.lx
            }
            None => 0.0,
        };
        let offsets = moment::offsets_with_cut(&net, x_cut);
        let target = moment::x_moment(&net, &offsets);
        multipliers.push(0.0);
        Ok(Flow {
            net,
            spec: spec.clone(),
            iteration: 0,
            push: PushConstraint { offsets, target },
            multipliers,
            x_cut,
            history: Vec::new(),
            seam_moves: Vec::new(),
            workspace: Workspace::default(),
        })
    }

    /// One iteration: push by `area_step`, relax with T1s, compute the forces. A push whose
    /// relaxation fails (a stiff avalanche of T1s) is retried as two half pushes, then four, up
    /// to [`MAX_SPLIT`] pieces; if that fails too the foam is left at the previous iteration's
    /// equilibrium and the error names the iteration.
    pub fn step(&mut self) -> Result<IterationRecord, FlowError> {
        let start = Instant::now();
        let iteration = self.iteration + 1;
        let saved = (self.net.clone(), self.push.clone(), self.multipliers.clone(), std::mem::take(&mut self.history));
        let mut pieces = 1;
        self.seam_moves.clear();
        let mut history = saved.3;
        let (report, newton_steps, topology) = loop {
            // Moved, not cloned: a failed relaxation has not touched it (the carrying across
            // seam moves follows a relaxation that succeeded, and there is only one piece).
            self.history = if pieces == 1 { std::mem::take(&mut history) } else { Vec::new() };
            match self.push_in_pieces(pieces) {
                Ok(done) => break done,
                Err(source) => {
                    (self.net, self.push, self.multipliers) = (saved.0.clone(), saved.1.clone(), saved.2.clone());
                    if pieces == 1 {
                        history = std::mem::take(&mut self.history);
                    }
                    if pieces >= MAX_SPLIT {
                        self.history = history;
                        return Err(FlowError::Iteration { iteration, source });
                    }
                    pieces *= 2;
                }
            }
        };
        // The predictor extrapolates whole iterations only (the history is empty after pieces,
        // and was carried across the seam moves of this iteration).
        if pieces == 1 {
            let mut multipliers = saved.2;
            for &(b, dx) in &self.seam_moves {
                carry_seam_move(&mut multipliers, b, dx);
            }
            self.history.push(Equilibrium { net: saved.0, multipliers });
            if self.history.len() > PREDICTOR_ORDER {
                self.history.remove(0);
            }
        }
        self.iteration = iteration;
        if self.spec.checkpoint_every > 0 && iteration.is_multiple_of(self.spec.checkpoint_every) {
            self.workspace = Workspace::default();
        }
        let forces = network_obstacle_forces(&self.net, &report.pressures);
        let jump = report.push_pressure_jump.unwrap_or(0.0);
        let momentum_residual = match (forces, self.net.domain.y) {
            (Some(f), YBoundary::Walls { width }) => Some(width * jump - f.drag),
            _ => None,
        };
        Ok(IterationRecord {
            iteration,
            forces,
            push_pressure_jump: jump,
            momentum_residual,
            topology,
            newton_steps,
            pieces,
            energy: report.energy,
            force_residual: report.force_residual,
            area_residual: report.area_residual,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Cut the bubble that a film presses against the obstacle ([`topology::pinch`]), at the
    /// closest such film within the T1 length; the push offsets follow the bubbles (the new one
    /// where its parent was) and the new bubble starts from its parent's pressure.
    fn pinch(&mut self, push: &mut PushConstraint) -> Option<topology::ChangeEvent> {
        let l_c = self.spec.solver.t1_length.max(1e-9);
        for c in topology::pinch::pinch_candidates(&self.net, l_c) {
            let mut before = moment::unwrapped_centroids_x(&self.net, &push.offsets);
            if let Some(done) = topology::pinch::pinch_off(&mut self.net, &c, topology::NEW_FILM_FACTOR * l_c) {
                before.push(before[done.parent]);
                push.offsets = moment::follow_offsets(&self.net, &before);
                let mu = self.multipliers.pop().unwrap_or(0.0);
                self.multipliers.push(self.multipliers[done.parent]);
                self.multipliers.push(mu);
                return Some(done.event);
            }
        }
        None
    }

    /// Push by `area_step` in `pieces` equal parts, relaxing after each; the last report, and the
    /// Newton steps and topological changes of all of them.
    fn push_in_pieces(&mut self, pieces: usize) -> Result<(RelaxReport, usize, PassCounts), SolverError> {
        let lx = self.net.domain.lx;
        let (mut steps, mut counts, mut last) = (0, PassCounts::default(), None);
        for _ in 0..pieces {
            predict(&mut self.net, &mut self.multipliers, &self.history);
            let mut push = self.push.clone();
            push.target += lx * self.spec.area_step / pieces as f64;
            let mut pinches = 0;
            let mut report = loop {
                let opts = SolverOptions { push: Some(push.clone()), ..self.spec.solver.clone() };
                match relax_in(&mut self.net, &opts, Some(&self.multipliers), &mut self.workspace) {
                    Ok(report) => break report,
                    // Stuck against the obstacle: a thin bubble is being pinched in two.
                    Err(e @ SolverError::LineSearch { .. }) => {
                        let event = if pinches < MAX_PINCHES { self.pinch(&mut push) } else { None };
                        let Some(event) = event else { return Err(e) };
                        pinches += 1;
                        counts.push(event);
                    }
                    Err(e) => return Err(e),
                }
            };
            push.offsets = report.push_offsets.clone().expect("a pushed relaxation reports its offsets");
            // Keep the seam opposite the obstacle: a bubble carried across it moves to the other
            // end of the domain, which changes M by exactly lx times its area (nothing moves).
            let centroids = moment::unwrapped_centroids_x(&self.net, &push.offsets);
            self.multipliers.clear();
            self.multipliers.extend_from_slice(&report.pressures);
            self.multipliers.push(report.push_multiplier.unwrap_or(0.0));
            for (b, c) in centroids.iter().enumerate() {
                let periods = ((c - self.x_cut) / lx).floor() as i32;
                if periods != 0 {
                    push.offsets[b] -= periods;
                    push.target -= periods as f64 * lx * self.net.area(b);
                    self.seam_moves.push((b, periods as f64 * lx));
                    for m in self.history.iter_mut().map(|h| &mut h.multipliers).chain([&mut self.multipliers]) {
                        carry_seam_move(m, b, periods as f64 * lx);
                    }
                }
            }
            self.push = push;
            steps += report.newton_steps;
            counts.add(std::mem::take(&mut report.topology));
            last = Some(report);
        }
        Ok((last.expect("at least one piece"), steps, counts))
    }

    /// Iterations done so far.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    pub fn spec(&self) -> &FlowSpec {
        &self.spec
    }

    /// The pressures of the current equilibrium, one per bubble, shifted to mean zero. They are
    /// the area multipliers after this iteration's seam re-basing: a bubble carried across the
    /// seam takes the push's pressure jump (its multiplier is no longer the relaxation's), so the
    /// mean is taken again here.
    pub fn pressures(&self) -> Vec<f64> {
        let p = &self.multipliers[..self.net.bubbles.len()];
        let mean = p.iter().sum::<f64>() / p.len().max(1) as f64;
        p.iter().map(|x| x - mean).collect()
    }

    /// The state a checkpoint records (see [`FlowState`]).
    pub fn state(&self) -> FlowState {
        FlowState {
            iteration: self.iteration,
            net: self.net.clone(),
            push: self.push.clone(),
            multipliers: self.multipliers.clone(),
            seam_x: self.x_cut,
            history: self.history.clone(),
        }
    }

    /// Continue from a checkpoint's state (taken at a multiple of `checkpoint_every`, or 0): the
    /// same flow, prepared from the same scene, then behaves exactly as the run that wrote it.
    /// The state must fit this flow (valid networks with its domain, gamma and obstacle; one
    /// push offset per bubble; one multiplier per bubble plus the push's).
    pub fn restore(&mut self, state: FlowState) -> Result<(), FlowError> {
        let bad = |m: String| Err(FlowError::Foam(format!("the checkpoint of iteration {}: {m}", state.iteration)));
        let nb = state.net.bubbles.len();
        for (what, net) in
            std::iter::once(("network", &state.net)).chain(state.history.iter().map(|h| ("history", &h.net)))
        {
            if net.domain != self.net.domain || net.gamma != self.net.gamma || net.obstacle != self.net.obstacle {
                return bad(format!("its {what} is not of this scene's channel and obstacle"));
            }
            if let Err(e) = net.validate() {
                return bad(format!("its {what} is invalid: {e}"));
            }
        }
        if state.push.offsets.len() != nb || state.multipliers.len() != nb + 1 {
            return bad(format!(
                "{} push offsets and {} multipliers do not fit {nb} bubbles",
                state.push.offsets.len(),
                state.multipliers.len()
            ));
        }
        if let Some(h) = state
            .history
            .iter()
            .find(|h| h.multipliers.len() != h.net.bubbles.len() + 1 || !h.multipliers.iter().all(|x| x.is_finite()))
        {
            return bad(format!(
                "an earlier equilibrium has {} multipliers for {} bubbles, or one is not finite",
                h.multipliers.len(),
                h.net.bubbles.len()
            ));
        }
        if state.history.len() > PREDICTOR_ORDER {
            return bad(format!("{} earlier equilibria, at most {PREDICTOR_ORDER} are kept", state.history.len()));
        }
        let finite = state.multipliers.iter().all(|x| x.is_finite()) && state.push.target.is_finite();
        if !finite || !state.seam_x.is_finite() {
            return bad("a multiplier, the push target or the seam is not finite".into());
        }
        self.iteration = state.iteration;
        self.net = state.net;
        self.push = state.push;
        self.multipliers = state.multipliers;
        self.x_cut = state.seam_x;
        self.history = state.history;
        self.workspace = Workspace::default();
        Ok(())
    }
}

/// Most equilibria the predictor extrapolates from (3: cubic).
pub const PREDICTOR_ORDER: usize = 3;

/// An equilibrium of the run, for the predictor: the network and its multipliers (pressures,
/// then the push multiplier), kept consistent with the current push offsets.
#[derive(Clone, Debug, PartialEq)]
pub struct Equilibrium {
    pub net: Network,
    pub multipliers: Vec<f64>,
}

/// Carry multipliers (pressures, then the push multiplier mu) across the move of bubble `b`'s
/// image by `dx` in x (a whole number of periods, the domain's end moving with it): the
/// Lagrangian is unchanged when `p_b` takes up the change of `-mu (M - T)`, `-mu dx (A_b - t_b)`.
fn carry_seam_move(multipliers: &mut [f64], b: BubbleId, dx: f64) {
    if let Some(&mu) = multipliers.last()
        && b + 1 < multipliers.len()
    {
        multipliers[b] += dx * mu;
    }
}

/// Whether two networks have the same topology (same films between the same vertices and
/// bubbles, same kinds of vertices), so that their states can be compared entry by entry.
fn same_topology(a: &Network, b: &Network) -> bool {
    a.vertices.len() == b.vertices.len()
        && a.films.len() == b.films.len()
        && a.films.iter().zip(&b.films).all(|(f, g)| f.ends == g.ends && f.bubbles == g.bubbles)
        && a.vertices
            .iter()
            .zip(&b.vertices)
            .all(|(u, v)| std::mem::discriminant(&u.anchor) == std::mem::discriminant(&v.anchor))
}

/// Predictor of a quasistatic sequence: extrapolate the state of `net` and its `multipliers`
/// from the equilibria before it (`history`, oldest first, those with `net`'s topology) by the
/// polynomial through them, so that Newton starts with an error of order k + 1 in the push from
/// k earlier equilibria (each push moves the foam by about the same amount). Cubic rather than
/// quadratic leaves residuals small enough for one Newton step to converge in most iterations;
/// the multipliers are extrapolated too, since their change per push shows as a force residual.
/// Displacements are unwrapped by periods (the equilibria are wrapped into the cell), obstacle
/// vertices extrapolated in arc length. Left unchanged when the prediction is not a move the
/// solver would accept.
fn predict(net: &mut Network, multipliers: &mut [f64], history: &[Equilibrium]) {
    let usable = history.iter().rev().take_while(|h| same_topology(net, &h.net)).count();
    if usable == 0 {
        return;
    }
    let dom = net.domain;
    let unwrap = |d: f64, period: f64| d - period * (d / period).round();
    let shift = |a: &Network, b: &Network, v: usize| -> (Vec2, f64) {
        let mut d = a.vertices[v].pos - b.vertices[v].pos;
        d.x = unwrap(d.x, dom.lx);
        if dom.is_periodic_y() {
            d.y = unwrap(d.y, dom.height());
        }
        let ds = match (a.vertices[v].anchor, b.vertices[v].anchor, &a.obstacle) {
            (Anchor::Obstacle { s }, Anchor::Obstacle { s: t }, Some(o)) => unwrap(s - t, o.perimeter()),
            _ => 0.0,
        };
        (d, ds)
    };
    // The next state minus the current one is sum_j coef[j] (x_{-j} - x_{-j-1}) (x_0 the current
    // state, x_{-j} the j-th equilibrium before it): the k-th order extrapolation's binomial
    // weights, (1), (2, -1), (3, -3, 1).
    let k = usable.min(PREDICTOR_ORDER);
    let past: Vec<&Equilibrium> = history.iter().rev().take(k).collect();
    let states: Vec<&Network> = std::iter::once(&*net).chain(past.iter().map(|h| &h.net)).collect();
    let mut coef = Vec::with_capacity(k);
    let mut binomial = 1.0;
    for j in 1..=k {
        binomial *= (k + 1 - j) as f64 / j as f64;
        coef.push(if j % 2 == 1 { binomial } else { -binomial });
    }
    let mut next = net.clone();
    for v in 0..next.vertices.len() {
        let (mut d, mut ds) = (Vec2::zeros(), 0.0);
        for (j, &c) in coef.iter().enumerate() {
            let (dj, sj) = shift(states[j], states[j + 1], v);
            d += dj * c;
            ds += sj * c;
        }
        let vertex = &mut next.vertices[v];
        match vertex.anchor {
            Anchor::Free => vertex.pos += d,
            Anchor::Wall(_) => vertex.pos.x += d.x,
            Anchor::Obstacle { s } => {
                let outline = net.obstacle.as_ref().expect("obstacle vertices need the obstacle");
                let s = outline.wrap(s + ds);
                *vertex = Vertex { pos: outline.point(s), anchor: Anchor::Obstacle { s } };
            }
        }
    }
    for (f, film) in next.films.iter_mut().enumerate() {
        film.phi += coef
            .iter()
            .enumerate()
            .map(|(j, c)| c * (states[j].films[f].phi - states[j + 1].films[f].phi))
            .sum::<f64>();
    }
    // The move keeps the topology, and `move_is_safe` checks the areas.
    if next.validate_structure().is_ok() && crate::solver::move_is_safe(&next, &State::save(net)) {
        *net = next;
        // The multipliers of the same bubbles (a topology without pinch-offs in between).
        if past.iter().all(|h| h.multipliers.len() == multipliers.len()) {
            let current = multipliers.to_vec();
            let values: Vec<&[f64]> =
                std::iter::once(&current[..]).chain(past.iter().map(|h| &h.multipliers[..])).collect();
            for (j, &c) in coef.iter().enumerate() {
                for ((m, x), y) in multipliers.iter_mut().zip(values[j]).zip(values[j + 1]) {
                    *m += c * (x - y);
                }
            }
        }
    }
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

/// Forces on the network's obstacle with bubble pressures `pressures`; `None` without obstacle.
pub fn network_obstacle_forces(net: &Network, pressures: &[f64]) -> Option<ObstacleForces> {
    let outline = net.obstacle.as_ref()?;
    let feet: Vec<f64> = net.vertices.iter().filter_map(|v| v.anchor.obstacle_s()).collect();
    let mut contacts = Vec::new();
    for (b, bubble) in net.bubbles.iter().enumerate() {
        for &side in &bubble.sides {
            if let Side::Contact { boundary: Boundary::Obstacle, from, to, .. } = side {
                let (_, s_from, s_to) = net.obstacle_contact(from, to);
                contacts.push(ObstacleContact { start: s_to, end: s_from, pressure: pressures[b] });
            }
        }
    }
    Some(obstacle_forces(outline, net.gamma, &feet, &contacts, outline.centroid()))
}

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
fn insert_obstacle(net: &mut Network, spec: &ObstacleSpec, opts: &SolverOptions) -> Result<Vec<f64>, FlowError> {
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
    let sides = net.bubbles[b0].sides.clone();
    if sides.iter().any(|s| matches!(s, Side::Contact { .. })) {
        return Err(fail(format!(
            "the bubble at the obstacle centre ({}, {}) touches a wall: move the obstacle away from the walls",
            centre.x, centre.y
        )));
    }
    // The first copy of the outline inside the bubble's polygon: the largest that fits (by
    // bisection on its linear scale), shrunk by SMALL_COPY_MARGIN to keep clear of the corners.
    // The obstacle centre can lie near the bubble's edge, where only a tiny copy fits, whose
    // contacts are shorter than l_c and whose spokes nearly meet: then the copy starts at the
    // polygon's centroid instead and moves to the obstacle centre while it grows.
    let copy_at = |scale: f64, c: Vec2| final_outline.scaled(scale, centre).translated(c - centre);
    let largest_copy = |c: Vec2| {
        let samples = 64;
        let fits = |scale: f64| {
            let candidate = copy_at(scale, c);
            let perimeter = candidate.perimeter();
            (0..samples).all(|k| polygon_contains(&corners, candidate.point(perimeter * k as f64 / samples as f64)))
                && corners.iter().all(|&q| !candidate.contains(q))
        };
        let (mut lo, mut hi) = (0.0, (net.area(b0) / final_area).sqrt());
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
    let (start_centre, largest) = [centre, polygon_centroid(&corners)]
        .into_iter()
        .map(|c| (c, largest_copy(c)))
        .fold((centre, 0.0), |best, c| if c.1 > best.1 { c } else { best });
    if largest < 1e-6 {
        return Err(fail("no copy of the outline fits inside the bubble at its centre".into()));
    }
    let small = copy_at(SMALL_COPY_MARGIN * largest, start_centre);
    // The corners' places on the outline must keep their counter-clockwise order.
    let s_corner: Vec<f64> = corners.iter().map(|&q| small.project(q)).collect();
    let n = s_corner.len();
    let descents = (0..n).filter(|&k| s_corner[(k + 1) % n] <= s_corner[k]).count();
    if descents != 1 {
        return Err(fail(
            "the captured bubble's corners do not project onto the outline in order: move the obstacle centre".into(),
        ));
    }
    let b0_films: Vec<FilmId> = sides
        .iter()
        .map(|s| match s {
            Side::Film { film, .. } => *film,
            Side::Contact { .. } => unreachable!("checked above"),
        })
        .collect();
    // Each corner's third film (the spoke), with its far end in the cell frame of the corners.
    let mut spokes = Vec::with_capacity(n);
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
    let base: Vec<f64> = net.bubbles.iter().map(|b| b.target_area).collect();
    // Each bubble's share of the hole: its area now less its scaled target with the whole hole
    // filled, over the hole (the shares add up to 1; the neighbours hold nearly all of it).
    let start_area = net.obstacle.as_ref().map_or(0.0, |o| o.area());
    let mut hole = Hole { area: b0_area, shares: vec![0.0; base.len()] };
    let left = hole.left(start_area);
    let scale = (net.domain.area() - start_area - left) / base.iter().sum::<f64>();
    if left > 0.0 {
        hole.shares = (0..base.len()).map(|b| (net.area(b) - base[b] * scale) / left).collect();
    }
    // Grow geometrically in area; a step that would swallow a vertex or fails to relax is halved.
    let steps = spec.growth_steps.max(1) as f64;
    let (mut done, mut step) = (0.0f64, 1.0 / steps);
    let mut area = start_area;
    let mut pressures;
    let relax_at = |net: &mut Network, area: f64| {
        fit_targets(net, &base, &hole, net.obstacle.as_ref().map_or(0.0, |o| o.area()));
        relax(net, opts).map_err(|source| FlowError::Growth { area, target: final_area, source })
    };
    pressures = relax_at(net, area)?.pressures;
    let mut forced_changes = 0;
    while done < 1.0 {
        let next = (done + step).min(1.0);
        let next_area = if next >= 1.0 { final_area } else { start_area * (final_area / start_area).powf(next) };
        let saved = net.clone();
        let outline = if next >= 1.0 {
            final_outline.clone()
        } else {
            copy_at((next_area / final_area).sqrt(), start_centre + (centre - start_centre) * next)
        };
        let grown = match set_obstacle(net, outline) {
            Ok(()) => true,
            Err(feet) if !feet.is_empty() => {
                // Films about to be swallowed at their foot: slide them on to the obstacle (the
                // contact change they would get on shrinking below l_c) and retry this step.
                let changed = topology::change_films(net, &feet, opts.t1_length.max(1e-9));
                forced_changes += changed.total();
                if changed.total() > 0 && forced_changes <= 4 * nb && net.validate().is_ok() {
                    relax_at(net, area)?;
                    continue;
                }
                *net = saved.clone();
                false
            }
            Err(_) => false,
        };
        let relaxed = if grown { Some(relax_at(net, next_area)) } else { None };
        match relaxed {
            Some(Ok(report)) => {
                pressures = report.pressures;
                done = next;
                area = next_area;
            }
            other => {
                *net = saved;
                step *= 0.5;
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
