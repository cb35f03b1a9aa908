//! The paper's experiment: grow an obstacle in a relaxed foam, then push the foam past it in
//! quasistatic steps, one iteration at a time. [`Flow::step`] is the list of an iteration's
//! stages: predict, push, relax (with topology repair), re-base the seam, forces; each is timed
//! into the iteration's [`StageCounters`].
//!
//! The push is the x-moment constraint of [`crate::push`]: each iteration its target rises by
//! `lx * area_step`, so the foam moves by `area_step` across the seam of the fundamental domain,
//! which is kept opposite the obstacle.
mod insertion;
mod predict;

pub use crate::forces::network_obstacle_forces;
pub use predict::{Equilibrium, PREDICTOR_ORDER};

use crate::counters::StageCounters;
use crate::forces::ObstacleForces;
use crate::generate::{FoamSpec, voronoi_foam};
use crate::geometry::Vec2;
use crate::geometry::domain::YBoundary;
use crate::geometry::outline::Shape;
use crate::network::Network;
use crate::push::{Multipliers, PushConstraint, SeamMove, moment};
use crate::solver::{RelaxReport, SolverError, SolverOptions, Workspace, relax, relax_in};
use crate::topology::{self, PassCounts};
use serde::Serialize;
use std::time::Instant;

/// Most pieces a push is split into when its relaxation fails (see [`Flow::step`]).
pub const MAX_SPLIT: usize = 8;
/// Most pinch-offs in one relaxation.
pub(super) const MAX_PINCHES: usize = 4;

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
#[derive(Clone, Debug, Default, Serialize)]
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
    /// Whether the last relaxation accepted its areas at their round-off floor (above the
    /// tolerance, see [`crate::solver::RelaxReport::area_at_floor`]).
    pub area_at_floor: bool,
    /// Wall-clock seconds of the iteration.
    pub seconds: f64,
    /// Where those seconds went, by stage (of every attempt, when the push was split).
    pub stages: StageCounters,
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
    pub multipliers: Multipliers,
    pub seam_x: f64,
    pub history: Vec<Equilibrium>,
}

/// A run in progress: the foam with its obstacle, and the push state.
pub struct Flow {
    pub net: Network,
    spec: FlowSpec,
    iteration: usize,
    push: PushConstraint,
    /// Multipliers of the last equilibrium: the warm start of the next relaxation.
    multipliers: Multipliers,
    /// The seam is kept at bubbles whose centroids are near `x_cut` (modulo lx), opposite the
    /// obstacle.
    x_cut: f64,
    /// The equilibria before the current one (oldest first, at most [`PREDICTOR_ORDER`]), for
    /// the predictor.
    history: Vec<Equilibrium>,
    /// Bubbles moved across the seam in this iteration.
    seam_moves: Vec<SeamMove>,
    /// Solver state shared by the iterations (the KKT analysis survives while the topology does).
    workspace: Workspace,
}

/// The state an iteration falls back to when its push fails, and whose equilibrium joins the
/// history when it succeeds.
struct Saved {
    net: Network,
    push: PushConstraint,
    multipliers: Multipliers,
    history: Vec<Equilibrium>,
}

/// What the relaxations of one push reached: the last report, and the Newton steps and
/// topological changes of all of them.
struct Pushed {
    report: RelaxReport,
    newton_steps: usize,
    topology: PassCounts,
}

/// How many times [`relax_initial`] halves `t1_length` before giving up.
const INITIAL_T1_HALVINGS: u32 = 4;

/// Relaxes a generated foam. A Voronoi foam's cells are far from their target areas (up to 95 %
/// off), so its first Newton steps are long, and a long step inverts films: their T1s place new
/// films [`topology::NEW_FILM_FACTOR`] times `t1_length` long, which, when `t1_length` is long,
/// the next long step inverts again (the default scene at `l_c = 4e-3`, a tenth of a bubble
/// diameter, thrashed so for 72 Newton steps, at steps of 1e-3 to 1e-12). The generated foam is
/// kept (one copy of the network) to start again from. When the relaxation at the scene's
/// `t1_length` fails, the foam is relaxed from its generated state with `t1_length` halved (up
/// to [`INITIAL_T1_HALVINGS`] times), and from that equilibrium at the scene's `t1_length`: a
/// foam at equilibrium moves little, so its films shorter than `l_c` change locally. The result
/// is an equilibrium at the scene's settings like any other; a foam that relaxes at once is
/// untouched by this. If every halving fails too, the first error is the one reported; errors
/// that no `t1_length` changes (a round-off floor, a film that must vanish) are reported at once.
fn relax_initial(net: &mut Network, opts: &SolverOptions) -> Result<RelaxReport, SolverError> {
    let generated = net.clone();
    let first = match relax(net, opts) {
        Ok(report) => return Ok(report),
        // Only a search that found no way forward can be the thrash; a round-off floor, a film
        // that must vanish or a broken network is the same at any `t1_length`.
        Err(e @ (SolverError::LineSearch { .. } | SolverError::NoConvergence { .. } | SolverError::Staging { .. })) => {
            e
        }
        Err(e) => return Err(e),
    };
    for halvings in 1..=INITIAL_T1_HALVINGS {
        let mut foam = generated.clone();
        let shorter = SolverOptions { t1_length: opts.t1_length / f64::from(1u32 << halvings), ..opts.clone() };
        let Ok(before) = relax(&mut foam, &shorter) else { continue };
        if let Ok(mut report) = relax(&mut foam, opts) {
            // The report counts both relaxations that made the foam.
            report.newton_steps += before.newton_steps;
            report.topology.add(before.topology);
            *net = foam;
            return Ok(report);
        }
    }
    Err(first)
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
        let mut pressures = relax_initial(&mut net, &opts).map_err(FlowError::InitialRelaxation)?.pressures;
        let x_cut = match &spec.obstacle {
            Some(obstacle) => {
                pressures = insertion::insert_obstacle(&mut net, obstacle, &opts)?;
                obstacle.centre.x - 0.5 * net.domain.lx
            }
            None => 0.0,
        };
        let push = PushConstraint::at_cut(&net, x_cut);
        Ok(Flow {
            net,
            spec: spec.clone(),
            iteration: 0,
            push,
            multipliers: Multipliers::with_push(pressures, 0.0),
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
    ///
    /// The stages, each timed into the record's [`IterationRecord::stages`]: keep the state
    /// (push), then per piece predict, push, relax with topology repair, re-base the seam
    /// (`push_in_pieces`); then the equilibrium joins the history (predict), the forces.
    pub fn step(&mut self) -> Result<IterationRecord, FlowError> {
        let start = Instant::now();
        let iteration = self.iteration + 1;
        let mut counters = StageCounters::default();
        let mut saved = counters.push.time(|| self.save());
        self.seam_moves.clear();
        let mut pieces = 1;
        let pushed = loop {
            // Moved, not cloned: a failed relaxation has not touched it (the carrying across
            // seam moves follows a relaxation that succeeded, and there is only one piece).
            self.history = if pieces == 1 { std::mem::take(&mut saved.history) } else { Vec::new() };
            match self.push_in_pieces(pieces, &mut counters) {
                Ok(done) => break done,
                Err(source) => {
                    self.fall_back(&mut saved, pieces);
                    if pieces >= MAX_SPLIT {
                        self.history = std::mem::take(&mut saved.history);
                        return Err(FlowError::Iteration { iteration, source });
                    }
                    pieces *= 2;
                }
            }
        };
        counters.predict.time(|| self.remember(saved, pieces));
        self.iteration = iteration;
        self.forget_analysis_at_checkpoint();
        // From the pressures a frame records (after the seam re-basing, mean zero), so that the
        // forces of `/forces` follow from `/frame` alone: the solver's own pressures differ by a
        // uniform offset that moves the paper's pressure force on a non-circular obstacle.
        let forces = counters.forces.time(|| network_obstacle_forces(&self.net, &self.pressures()));
        Ok(self.record(pushed, pieces, forces, start, counters))
    }

    /// The push by `area_step` in `pieces` equal parts, each one the stages: predict, push,
    /// relax (with topology repair), re-base the seam.
    fn push_in_pieces(&mut self, pieces: usize, counters: &mut StageCounters) -> Result<Pushed, SolverError> {
        let (mut newton_steps, mut topology, mut last) = (0, PassCounts::default(), None);
        for _ in 0..pieces {
            counters.predict.time(|| self.predict());
            let push = counters.push.time(|| self.advanced_push(pieces));
            let mut report = self.relax(push, &mut topology, counters)?;
            counters.seam.time(|| self.rebase_seam());
            newton_steps += report.newton_steps;
            topology.add(std::mem::take(&mut report.topology));
            last = Some(report);
        }
        Ok(Pushed { report: last.expect("at least one piece"), newton_steps, topology })
    }

    /// The state to fall back to (the history is moved: see [`Flow::step`]).
    fn save(&mut self) -> Saved {
        Saved {
            net: self.net.clone(),
            push: self.push.clone(),
            multipliers: self.multipliers.clone(),
            history: std::mem::take(&mut self.history),
        }
    }

    /// Back to the saved state after a failed push of `pieces` pieces (the history of a whole
    /// push goes back to `saved`).
    fn fall_back(&mut self, saved: &mut Saved, pieces: usize) {
        self.net = saved.net.clone();
        self.push = saved.push.clone();
        self.multipliers = saved.multipliers.clone();
        if pieces == 1 {
            saved.history = std::mem::take(&mut self.history);
        }
    }

    /// Stage predict: start the relaxation from the extrapolation of the earlier equilibria.
    fn predict(&mut self) {
        predict::predict(&mut self.net, &mut self.multipliers, &self.history);
    }

    /// Stage push: the constraint with its target raised by one piece of `area_step`.
    fn advanced_push(&self, pieces: usize) -> PushConstraint {
        let mut push = self.push.clone();
        push.target += self.net.domain.lx * self.spec.area_step / pieces as f64;
        push
    }

    /// Stage relax, with topology repair: relax under `push` (T1s and contact changes happen
    /// inside); a relaxation stuck against the obstacle, where a thin bubble is being pinched
    /// in two, is retried after the pinch-off (at most [`MAX_PINCHES`]). Stuck means a search
    /// blocked there, or the steps run out: a fold's steps that press a film against a thin tail
    /// are cut to slivers, each trial safe only just short of it (figure 5's longest asymmetric
    /// aerofoil, iteration 610 on foam 2), and no search ends blocked. The pinch-offs go to
    /// `changes`; the multipliers become the relaxation's and `self.push` its carried offsets
    /// with the new target.
    fn relax(
        &mut self,
        mut push: PushConstraint,
        changes: &mut PassCounts,
        counters: &mut StageCounters,
    ) -> Result<RelaxReport, SolverError> {
        let mut pinches = 0;
        let report = loop {
            let opts = SolverOptions { push: Some(push.clone()), ..self.spec.solver.clone() };
            let relaxed = relax_in(&mut self.net, &opts, Some(&self.multipliers), &mut self.workspace);
            counters.add(self.workspace.counters());
            match relaxed {
                Ok(report) => break report,
                Err(e @ (SolverError::LineSearch { .. } | SolverError::NoConvergence { .. })) => {
                    let event =
                        if pinches < MAX_PINCHES { counters.pinch_off.time(|| self.pinch(&mut push)) } else { None };
                    let Some(event) = event else { return Err(e) };
                    pinches += 1;
                    changes.push(event);
                }
                Err(e) => return Err(e),
            }
        };
        push.offsets = report.push_offsets.clone().expect("a pushed relaxation reports its offsets");
        self.push = push;
        self.multipliers.set(&report.pressures, Some(report.push_multiplier.unwrap_or(0.0)));
        Ok(report)
    }

    /// Topology repair: cut the bubble that a film presses against the obstacle
    /// ([`topology::pinch`]), at the closest such film within the T1 length; the push offsets
    /// follow the bubbles (the new one where its parent was) and the new bubble starts from its
    /// parent's pressure.
    fn pinch(&mut self, push: &mut PushConstraint) -> Option<topology::ChangeEvent> {
        let l_c = self.spec.solver.t1_length.max(1e-9);
        for c in topology::pinch::pinch_candidates(&self.net, l_c) {
            let mut before = moment::unwrapped_centroids_x(&self.net, &push.offsets);
            if let Some(done) = topology::pinch::pinch_off(&mut self.net, &c, topology::NEW_FILM_FACTOR * l_c) {
                before.push(before[done.parent]);
                push.offsets = moment::follow_offsets(&self.net, &before);
                self.multipliers.split_bubble(done.parent);
                return Some(done.event);
            }
        }
        None
    }

    /// Stage seam re-basing: keep the seam opposite the obstacle (a bubble carried across it
    /// moves to the other end of the domain, which changes M by exactly lx times its area:
    /// nothing moves), and carry the multipliers, current and earlier, across the moves.
    fn rebase_seam(&mut self) {
        let first = self.seam_moves.len();
        self.push.rebase_seam(&self.net, self.x_cut, &mut self.seam_moves);
        for &m in &self.seam_moves[first..] {
            for multipliers in self.history.iter_mut().map(|h| &mut h.multipliers).chain([&mut self.multipliers]) {
                multipliers.carry(m);
            }
        }
    }

    /// The saved equilibrium joins the history, carried across this iteration's seam moves. The
    /// predictor extrapolates whole iterations only: after pieces the history stays empty.
    fn remember(&mut self, saved: Saved, pieces: usize) {
        if pieces == 1 {
            predict::remember(&mut self.history, saved.net, saved.multipliers, &self.seam_moves);
        }
    }

    /// At a checkpoint iteration the kept KKT analysis is dropped (see
    /// [`FlowSpec::checkpoint_every`]).
    fn forget_analysis_at_checkpoint(&mut self) {
        if self.spec.checkpoint_every > 0 && self.iteration.is_multiple_of(self.spec.checkpoint_every) {
            self.workspace = Workspace::default();
        }
    }

    /// The iteration's record.
    fn record(
        &self,
        pushed: Pushed,
        pieces: usize,
        forces: Option<ObstacleForces>,
        start: Instant,
        stages: StageCounters,
    ) -> IterationRecord {
        let Pushed { report, newton_steps, topology } = pushed;
        let jump = report.push_pressure_jump.unwrap_or(0.0);
        let momentum_residual = match (forces, self.net.domain.y) {
            (Some(f), YBoundary::Walls { width }) => Some(width * jump - f.drag),
            _ => None,
        };
        IterationRecord {
            iteration: self.iteration,
            forces,
            push_pressure_jump: jump,
            momentum_residual,
            topology,
            newton_steps,
            pieces,
            energy: report.energy,
            force_residual: report.force_residual,
            area_residual: report.area_residual,
            area_at_floor: report.area_at_floor,
            seconds: start.elapsed().as_secs_f64(),
            stages,
        }
    }

    /// The next iteration's push, relaxed from the current equilibrium at `solver`'s tolerances
    /// on a copy (no predictor, a fresh analysis, no pinch-off): the flow is unchanged. The
    /// study's equilibrium ladder on a flow state.
    pub fn relax_next_push(&self, solver: &SolverOptions) -> Result<(Network, RelaxReport), SolverError> {
        let mut net = self.net.clone();
        let opts = SolverOptions { push: Some(self.advanced_push(1)), ..solver.clone() };
        let report = relax_in(&mut net, &opts, Some(&self.multipliers), &mut Workspace::default())?;
        Ok((net, report))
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
        let p = &self.multipliers.values()[..self.net.bubbles.len()];
        let mean = p.iter().sum::<f64>() / p.len().max(1) as f64;
        p.iter().map(|x| x - mean).collect()
    }

    /// Per film, the periods by which the push's seam separates its two sides (0 off the seam):
    /// see [`PushConstraint::seam_periods`].
    pub fn seam_periods(&self) -> Vec<i32> {
        self.push.seam_periods(&self.net)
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
        if let Some(h) = state.history.iter().find(|h| {
            h.multipliers.len() != h.net.bubbles.len() + 1 || !h.multipliers.values().iter().all(|x| x.is_finite())
        }) {
            return bad(format!(
                "an earlier equilibrium has {} multipliers for {} bubbles, or one is not finite",
                h.multipliers.len(),
                h.net.bubbles.len()
            ));
        }
        if state.history.len() > PREDICTOR_ORDER {
            return bad(format!("{} earlier equilibria, at most {PREDICTOR_ORDER} are kept", state.history.len()));
        }
        let finite = state.multipliers.values().iter().all(|x| x.is_finite()) && state.push.target.is_finite();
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
