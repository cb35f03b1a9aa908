//! `foamflow bench`: the default scene's relaxation from its Voronoi state, and one Newton step
//! by stage for channels of the paper's bubble size.
use super::relax::relax_scene;
use super::report::BenchReport;
use super::{Embedded, RunError, load_scene};
use crate::generate;
use crate::solver::timing::{self, StepTimes};

/// Measure the default relaxation `repeats` times and one Newton step for each number of
/// bubbles in `sizes` (medians); `on_size` sees each size's times as they come.
pub fn bench(
    sizes: &[usize],
    repeats: usize,
    on_size: &mut dyn FnMut(usize, &StepTimes),
) -> Result<BenchReport, RunError> {
    let source = load_scene(None, Embedded::Default)?;
    let relaxations = repeats.max(1);
    let mut times = Vec::with_capacity(relaxations);
    let mut last = None;
    for _ in 0..relaxations {
        let foam = relax_scene(&source.scene, &source.name)?;
        times.push(foam.relaxation_seconds);
        last = Some(foam.report);
    }
    times.sort_by(f64::total_cmp);
    let report = last.expect("at least one repetition");
    let spec = source.scene.foam_spec();
    let mut steps = Vec::new();
    for &n in sizes {
        if n < 2 {
            return Err(RunError::TooFewBubbles(n));
        }
        // The paper's channel width and bubble area, the length scaled to fit.
        let bubble_area = 0.8 / 725.0;
        let mut spec = spec.clone();
        spec.bubbles = n;
        spec.domain.lx = n as f64 * bubble_area / 0.8;
        let net = generate::voronoi_foam(&spec).map_err(|source| RunError::BenchGenerate { bubbles: n, source })?;
        let t = timing::time_newton_step(&net, repeats).map_err(|source| RunError::BenchStep { bubbles: n, source })?;
        on_size(n, &t);
        steps.push((n, t));
    }
    Ok(BenchReport {
        default_relax_seconds: times[times.len() / 2],
        default_relax_newton_steps: report.newton_steps,
        default_relax_t1s: report.t1_count(),
        steps,
        repeats: relaxations,
    })
}
