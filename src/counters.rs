//! Wall-time counters of the stages of an iteration, filled by the real code (they only read the
//! clock, so they change no result): every recording says where its run time went, and
//! `foamflow bench` reports them.
use serde::Serialize;
use std::time::{Duration, Instant};

/// A stopwatch that accumulates over start/pause intervals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Timer {
    elapsed: Duration,
    /// Intervals timed.
    count: u32,
    started: Option<Instant>,
}

impl Timer {
    /// A timer that has accumulated `seconds` (a recorded figure read back).
    pub fn from_seconds(seconds: f64) -> Timer {
        let elapsed = Duration::try_from_secs_f64(seconds).unwrap_or_default();
        Timer { elapsed, count: 0, started: None }
    }

    pub fn start(&mut self) {
        self.started = Some(Instant::now());
    }

    /// Add the time since [`Timer::start`] (nothing if not started).
    pub fn pause(&mut self) {
        if let Some(t) = self.started.take() {
            self.elapsed += t.elapsed();
            self.count += 1;
        }
    }

    /// Run `f` with the timer going.
    pub fn time<T>(&mut self, f: impl FnOnce() -> T) -> T {
        self.start();
        let out = f();
        self.pause();
        out
    }

    /// Accumulated time (not counting a running interval).
    pub fn elapsed(&self) -> Duration {
        self.elapsed
    }

    pub fn seconds(&self) -> f64 {
        self.elapsed.as_secs_f64()
    }

    /// Number of intervals timed (0 for a figure read back).
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Milliseconds per interval (0 if none).
    pub fn mean_ms(&self) -> f64 {
        if self.count == 0 { 0.0 } else { self.seconds() * 1e3 / self.count as f64 }
    }

    fn add(&mut self, other: &Timer) {
        self.elapsed += other.elapsed;
        self.count += other.count;
    }
}

impl Serialize for Timer {
    /// Seconds.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.seconds())
    }
}

/// Wall time of one iteration (or one relaxation) by stage. The stages do not overlap, except
/// that `relax` contains the Newton work and the topological changes done inside the
/// relaxation (`evaluate` .. `line_search`, `topology`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StageCounters {
    /// The predictor's extrapolation from earlier equilibria, and keeping the history for it.
    pub predict: Timer,
    /// Setting up the push: keeping the state to fall back to, the raised target.
    pub push: Timer,
    /// The relaxations, whole (Newton steps, analyses, topological changes, stages).
    pub relax: Timer,
    /// Newton: evaluations of the energy, constraints and their derivatives with the KKT
    /// entries (the Hessian).
    pub evaluate: Timer,
    /// Newton: symbolic analyses of the KKT pattern (fill order, structure), when it changed.
    pub symbolic: Timer,
    /// Newton: numeric factorisations, with inertia control (shifted refactorisations).
    pub factorise: Timer,
    /// Newton: solves for the step (refined, or preconditioned by a kept factorisation).
    pub solve: Timer,
    /// Newton: line searches (trial states, their gradient evaluations and safety checks).
    pub line_search: Timer,
    /// T1s and contact changes inside the relaxations (short films, blocked steps).
    pub topology: Timer,
    /// Pinch-offs of bubbles stuck against the obstacle, between relaxations.
    pub pinch_off: Timer,
    /// Re-basing the seam opposite the obstacle and carrying the multipliers across it.
    pub seam: Timer,
    /// Forces on the obstacle.
    pub forces: Timer,
}

impl StageCounters {
    /// Add every stage of `other`.
    pub fn add(&mut self, other: &StageCounters) {
        for (a, b) in self.timers_mut().into_iter().zip(other.timers()) {
            a.add(b);
        }
    }

    fn timers(&self) -> [&Timer; 12] {
        [
            &self.predict,
            &self.push,
            &self.relax,
            &self.evaluate,
            &self.symbolic,
            &self.factorise,
            &self.solve,
            &self.line_search,
            &self.topology,
            &self.pinch_off,
            &self.seam,
            &self.forces,
        ]
    }

    fn timers_mut(&mut self) -> [&mut Timer; 12] {
        [
            &mut self.predict,
            &mut self.push,
            &mut self.relax,
            &mut self.evaluate,
            &mut self.symbolic,
            &mut self.factorise,
            &mut self.solve,
            &mut self.line_search,
            &mut self.topology,
            &mut self.pinch_off,
            &mut self.seam,
            &mut self.forces,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timers_accumulate_and_add() {
        let mut t = Timer::default();
        t.time(|| std::thread::sleep(Duration::from_millis(2)));
        t.pause();
        let once = t.elapsed();
        assert!(once >= Duration::from_millis(2));
        t.time(|| ());
        assert!(t.elapsed() >= once);
        let mut a = StageCounters { forces: t, ..Default::default() };
        a.add(&StageCounters { forces: Timer::from_seconds(1.0), ..Default::default() });
        assert!((a.forces.seconds() - 1.0 - t.seconds()).abs() < 1e-9);
        assert_eq!(a.forces.count(), t.count());
    }
}
