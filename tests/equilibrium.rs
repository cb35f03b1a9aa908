//! Physics checks of the foam core: relaxed foams must satisfy Plateau's laws, Laplace's law and
//! the area constraints, and known exact results (the honeycomb) must come out exactly.
//!
//! Every tolerance is stated next to its check with the reason for its size. Where a check could
//! be made with `diagnostics::residuals`, at least one of the conditions is also verified by an
//! independent computation here (arc tangents from the tangent-chord angle, curvature from the
//! circle through the chord, the turning-angle sum of every bubble), so that the diagnostics code
//! is not the only judge.
mod common;

use std::f64::consts::PI;
use std::time::Instant;

use foamflow::diagnostics::{self, residuals};
use foamflow::generate::{AreaDistribution, FoamSpec, honeycomb, voronoi_foam};
use foamflow::geometry::Vec2;
use foamflow::geometry::domain::{Domain, Wall, YBoundary};
use foamflow::network::{Anchor, Network, Side};
use foamflow::solver::dofs::{DofMap, Pin};
use foamflow::solver::{RelaxReport, SolverOptions, relax};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn spec(domain: Domain, bubbles: usize, seed: u64) -> FoamSpec {
    FoamSpec { domain, bubbles, seed, lloyd_steps: 0, areas: AreaDistribution::Monodisperse, gamma: 1.0 }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// 12^(1/4) gamma sqrt(A): energy per bubble of the regular hexagonal foam (three sides of length
/// s per bubble, A = 3 sqrt(3) s^2 / 2).
fn honeycomb_energy_per_bubble(area: f64, gamma: f64) -> f64 {
    12f64.powf(0.25) * gamma * area.sqrt()
}

/// Whatever relax returned, the network must be valid and every number in it finite.
fn assert_sane(net: &Network, what: &str) {
    for (i, v) in net.vertices.iter().enumerate() {
        assert!(v.pos.x.is_finite() && v.pos.y.is_finite(), "{what}: vertex {i} at {:?}", v.pos);
    }
    for (i, f) in net.films.iter().enumerate() {
        assert!(f.phi.is_finite(), "{what}: film {i} phi {}", f.phi);
    }
    if let Err(e) = net.validate() {
        panic!("{what}: invalid network after relax: {e}");
    }
}

/// Relax and, whatever the outcome, check the network; panic with the solver error if any.
fn relax_checked(net: &mut Network, what: &str) -> RelaxReport {
    relax_with(net, &SolverOptions::default(), what)
}

fn relax_with(net: &mut Network, opts: &SolverOptions, what: &str) -> RelaxReport {
    let t = Instant::now();
    let r = relax(net, opts);
    let el = t.elapsed();
    assert_sane(net, what);
    match r {
        Ok(r) => {
            eprintln!(
                "{what}: converged in {} Newton steps, {} topological changes, {:.3} s (force {:.1e}, area {:.1e})",
                r.newton_steps,
                r.t1_count(),
                el.as_secs_f64(),
                r.force_residual,
                r.area_residual
            );
            assert!(r.energy.is_finite() && r.pressures.iter().all(|p| p.is_finite()), "{what}: {r:?}");
            r
        }
        Err(e) => panic!("{what}: relax failed after {:.3} s: {e} ({e:?})", el.as_secs_f64()),
    }
}

/// Unit tangent (pointing into the film) at the start and at the end of a film, computed here from
/// the tangent-chord angle theorem: the angle between the chord and the tangent at either end is
/// half the subtended angle, i.e. `phi`; `phi > 0` bulges to the right of the chord, so the start
/// tangent is the chord direction turned clockwise by `phi`, and the end tangent (pointing back
/// into the film) is minus the chord direction turned counter-clockwise by `phi`.
fn my_tangents(net: &Network, film: usize) -> (Vec2, Vec2) {
    let c = net.chord(film);
    let u = c / c.norm();
    let (s, co) = net.films[film].phi.sin_cos();
    let start = Vec2::new(co * u.x + s * u.y, -s * u.x + co * u.y);
    let end = -Vec2::new(co * u.x - s * u.y, s * u.x + co * u.y);
    (start, end)
}

/// Largest deviations from Plateau's laws computed independently of `diagnostics`: at every free
/// vertex the three pairwise angles between the tangents and the net force |t1 + t2 + t3| (equal
/// tensions); at every wall vertex the angle between the film and the wall normal, after checking
/// that the film leaves into the domain.
fn my_plateau(net: &Network) -> (f64, f64, f64) {
    let mut at: Vec<Vec<Vec2>> = vec![Vec::new(); net.vertices.len()];
    for fi in 0..net.films.len() {
        let (s, e) = my_tangents(net, fi);
        let [a, b] = net.films[fi].ends;
        at[a].push(s);
        at[b].push(e);
    }
    let (mut angle, mut force, mut wall) = (0.0f64, 0.0f64, 0.0f64);
    for (v, ts) in net.vertices.iter().zip(&at) {
        match v.anchor {
            Anchor::Free => {
                assert_eq!(ts.len(), 3);
                for i in 0..3 {
                    let (a, b) = (ts[i], ts[(i + 1) % 3]);
                    let cr = a.x * b.y - a.y * b.x;
                    let ang = cr.abs().atan2(a.dot(&b));
                    angle = angle.max((ang - 2.0 * PI / 3.0).abs());
                }
                force = force.max((ts[0] + ts[1] + ts[2]).norm());
            }
            Anchor::Wall(w) => {
                assert_eq!(ts.len(), 1);
                let t = ts[0];
                let inward = match w {
                    Wall::Bottom => t.y,
                    Wall::Top => -t.y,
                };
                assert!(inward > 0.0, "film leaves the wall outwards: tangent {t:?}");
                wall = wall.max(t.x.abs().atan2(inward));
            }
            Anchor::Obstacle { .. } => panic!("these foams have no obstacle"),
        }
    }
    (angle, force, wall)
}

/// Largest |kappa - (p_left - p_right)/gamma| / (max|p| / gamma), with kappa = 2 sin(phi)/d computed
/// here from the circle through the chord (radius r = d / (2 sin phi)).
fn my_laplace(net: &Network, p: &[f64]) -> f64 {
    let scale = max_abs(p) / net.gamma;
    let mut worst = 0.0f64;
    for (fi, f) in net.films.iter().enumerate() {
        let d = net.chord(fi).norm();
        let kappa = 2.0 * f.phi.sin() / d;
        let jump = (p[f.bubbles[0]] - p[f.bubbles[1]]) / net.gamma;
        worst = worst.max((kappa - jump).abs() / scale);
    }
    worst
}

/// Turning-angle (Gauss-Bonnet) check of every bubble that touches no wall: walking once round
/// its boundary the tangent turns by 2 pi, made of pi/3 at each 120-degree corner plus 2 phi along
/// each film (signed: positive where the film bulges out of the bubble). Hence
/// `sum 2 phi = (6 - n) pi / 3` exactly at equilibrium (von Neumann's n - 6). Returns the largest
/// deviation in radians.
fn turning_defect(net: &Network) -> f64 {
    let mut worst = 0.0f64;
    for b in &net.bubbles {
        if b.sides.iter().any(|s| matches!(s, Side::Contact { .. })) {
            continue;
        }
        let n = b.sides.len() as f64;
        let mut turn = 0.0;
        for s in &b.sides {
            if let Side::Film { film, reversed } = *s {
                // Forward: this bubble is bubbles[0], on the left; phi > 0 bulges right = outwards.
                let phi = net.films[film].phi;
                turn += 2.0 * if reversed { -phi } else { phi };
            }
        }
        worst = worst.max((turn - (6.0 - n) * PI / 3.0).abs());
    }
    worst
}

/// Sign of curvature against sign of the pressure jump, for every film whose jump is above noise.
/// Returns the number of films compared.
fn assert_curvature_signs(net: &Network, p: &[f64], what: &str) -> usize {
    // A jump below 1e-6 max|p| is within a few hundred times the Laplace tolerance (1e-8 max|p|)
    // of zero: its sign is not meaningful.
    let noise = 1e-6 * max_abs(p);
    let mut compared = 0;
    for (fi, f) in net.films.iter().enumerate() {
        let jump = p[f.bubbles[0]] - p[f.bubbles[1]];
        if jump.abs() <= noise {
            continue;
        }
        compared += 1;
        assert!(
            f.phi.signum() == jump.signum() && f.phi != 0.0,
            "{what}: film {fi}: phi {} but p_left - p_right = {jump}",
            f.phi
        );
    }
    compared
}

/// Every equilibrium check of a relaxed foam: Plateau (via diagnostics and independently),
/// Laplace (both), areas, total area, mean-zero pressures, curvature signs, turning angles.
fn assert_equilibrium(net: &Network, r: &RelaxReport, what: &str) {
    assert_equilibrium_area(net, r, 1e-12, what)
}

/// As [`assert_equilibrium`], with the largest allowed |area - target| / target given: the
/// solver's round-off floor on relative areas grows like 1/sqrt(area) (`solver::area_floor`), so
/// foams with bubbles much smaller than the mean are given `1e-12 * mean / smallest`.
fn assert_equilibrium_area(net: &Network, r: &RelaxReport, area_tol: f64, what: &str) {
    let n = net.bubbles.len();
    assert_eq!(r.pressures.len(), n);
    let res = residuals(net, &r.pressures);
    let (angle, force, wall) = my_plateau(net);
    let laplace = my_laplace(net, &r.pressures);
    let turning = turning_defect(net);
    eprintln!(
        "{what}: residuals {res:?}; own: angle {angle:.1e} force {force:.1e} wall {wall:.1e} laplace {laplace:.1e} turning {turning:.1e}"
    );
    // Angles: the solver stops at a force residual <= 1e-10 gamma (default options); an angle
    // error delta unbalances a vertex by about gamma * delta, so 1e-8 rad leaves a factor 100 of
    // margin and would catch any real misalignment (or sign error in the tangents).
    assert!(res.vertex_angle < 1e-8, "{what}: vertex angle residual {}", res.vertex_angle);
    assert!(angle < 1e-8, "{what}: own vertex angle check {angle}");
    assert!(force < 1e-8, "{what}: own vertex force balance {force}");
    assert!(res.wall_angle < 1e-8, "{what}: wall angle residual {}", res.wall_angle);
    assert!(wall < 1e-8, "{what}: own wall angle check {wall}");
    // Turning sum of a bubble: n corners each off by at most ~1e-8: 1e-7 rad for n <= 10.
    assert!(turning < 1e-7, "{what}: turning-angle defect {turning}");
    // Laplace: the shape component of the Lagrangian gradient, divided by the chord, is
    // gamma * (kappa - jump / gamma) to first order, and the solver drives it to <= 1e-10 gamma.
    // Relative to max|p| / gamma (of order 1/sqrt(A) ~ 10..30 here) 1e-8 is a wide margin.
    assert!(res.laplace < 1e-8, "{what}: Laplace residual {}", res.laplace);
    assert!(laplace < 1e-8, "{what}: own Laplace check {laplace}");
    // Areas: the solver's area tolerance is 1e-13 of the mean area; 1e-12 relative per bubble
    // (the default `area_tol`) allows bubbles ten times smaller than the mean.
    assert!(res.area < area_tol, "{what}: area residual {} (tolerance {area_tol:e})", res.area);
    // Total area = domain area: the areas partition the domain, so this holds to rounding of the
    // sum of N areas (N eps ~ 1e-13 relative at N = 725).
    let total: f64 = (0..n).map(|b| net.area(b)).sum();
    assert!(rel(total, net.domain.area()) < 1e-12, "{what}: total area {total} vs {}", net.domain.area());
    // Mean-zero pressures: relax subtracts the mean; what is left is the rounding of a sum of N
    // numbers of size max|p|, about N eps max|p| / N.
    let mean = r.pressures.iter().sum::<f64>() / n as f64;
    assert!(mean.abs() <= 1e-12 * max_abs(&r.pressures), "{what}: mean pressure {mean}");
    let compared = assert_curvature_signs(net, &r.pressures, what);
    assert!(compared > 0 || max_abs(&r.pressures) == 0.0, "{what}: no film had a pressure jump");
}

// ---------------------------------------------------------------------------------------------
// 1. The honeycomb
// ---------------------------------------------------------------------------------------------

/// Largest displacement between two states of the same network, modulo the periods (relax may
/// wrap vertices into the fundamental cell).
fn max_displacement_mod_periods(a: &Network, b: &Network) -> f64 {
    assert_eq!(a.vertices.len(), b.vertices.len());
    let lx = a.domain.lx;
    let ly = match a.domain.y {
        YBoundary::Periodic { ly } => Some(ly),
        YBoundary::Walls { .. } => None,
    };
    let mut worst = 0.0f64;
    for (u, v) in a.vertices.iter().zip(&b.vertices) {
        let mut d = v.pos - u.pos;
        d.x -= (d.x / lx).round() * lx;
        if let Some(ly) = ly {
            d.y -= (d.y / ly).round() * ly;
        }
        worst = worst.max(d.norm());
    }
    worst
}

#[test]
fn honeycomb_is_an_exact_equilibrium() {
    for &(nx, ny, area, gamma) in &[(6usize, 6usize, 0.01, 1.0), (8, 4, 0.37, 2.5), (3, 10, 1e-4, 0.7)] {
        let what = format!("honeycomb {nx}x{ny} A={area} gamma={gamma}");
        let start = honeycomb(nx, ny, area, gamma);
        let mut net = start.clone();
        let r = relax_checked(&mut net, &what);
        let n = net.bubbles.len();
        assert_eq!(n, nx * ny);
        assert_eq!(r.t1_count(), 0, "{what}: no film is short");
        // Energy: the honeycomb films are straight with lengths exact to rounding; 1e-10 relative
        // leaves ample room over the ~1e-15 rounding and would catch any displacement of ~1e-5 s.
        let per = r.energy / n as f64;
        let expected = honeycomb_energy_per_bubble(area, gamma);
        assert!(rel(per, expected) < 1e-10, "{what}: energy per bubble {per} vs {expected}");
        assert!(rel(net.energy() / n as f64, expected) < 1e-10, "{what}");
        // Pressures: all bubbles are alike, so the mean-zero pressures vanish; the scale of a
        // pressure is gamma / sqrt(A), rounding gives ~1e-15 of it.
        let pscale = gamma / area.sqrt();
        assert!(max_abs(&r.pressures) < 1e-10 * pscale, "{what}: pressures {:?}", r.pressures);
        // Positions: the honeycomb is at equilibrium, Newton must not move it (1e-12 sqrt(A) is a
        // few hundred ulps of the coordinates).
        let moved = max_displacement_mod_periods(&start, &net);
        assert!(moved < 1e-12 * area.sqrt(), "{what}: a vertex moved by {moved}");
        for f in &net.films {
            assert!(f.phi.abs() < 1e-12, "{what}: film bent to phi {}", f.phi);
        }
        assert_equilibrium(&net, &r, &what);
    }
}

/// A perturbed honeycomb relaxes back to the honeycomb: the only equilibrium nearby with vertex 0
/// pinned (relax pins the first free vertex on a torus).
#[test]
fn perturbed_honeycomb_returns() {
    use rand::{RngExt, SeedableRng};
    let (area, gamma) = (0.02, 1.3);
    let exact = honeycomb(6, 6, area, gamma);
    let mut net = exact.clone();
    let s = (2.0 * area / (3.0 * 3f64.sqrt())).sqrt();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for v in net.vertices.iter_mut().skip(1) {
        v.pos += Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * (0.05 * s);
    }
    for f in net.films.iter_mut() {
        f.phi = 0.05 * (rng.random::<f64>() - 0.5);
    }
    let opts = SolverOptions { force_tolerance: 1e-13, ..SolverOptions::default() };
    let r = relax_with(&mut net, &opts, "perturbed honeycomb");
    assert_eq!(r.t1_count(), 0);
    // Newton converges quadratically: the last step leaves an error of order (previous
    // residual)^2. With the force below 1e-13 gamma and film stiffness ~ gamma / s, positions are
    // within ~1e-13 s of the honeycomb; 1e-11 sqrt(A) is a factor 100 over that.
    let moved = max_displacement_mod_periods(&exact, &net);
    assert!(moved < 1e-11 * area.sqrt(), "perturbed honeycomb: off the honeycomb by {moved}");
    let expected = honeycomb_energy_per_bubble(area, gamma);
    assert!(rel(r.energy / 36.0, expected) < 1e-10, "{} vs {expected}", r.energy / 36.0);
    assert!(max_abs(&r.pressures) < 1e-10 * gamma / area.sqrt(), "{:?}", r.pressures);
}

// ---------------------------------------------------------------------------------------------
// 2./3. Relaxed Voronoi foams
// ---------------------------------------------------------------------------------------------

fn check_relaxed_voronoi(dom: Domain, n: usize, seed: u64) {
    let kind = if dom.is_periodic_y() { "torus" } else { "walls" };
    let what = format!("voronoi {kind} N={n} seed={seed}");
    let s = spec(dom, n, seed);
    let start = voronoi_foam(&s).unwrap();
    let e0 = start.energy();
    let mut net = start.clone();
    let r = relax_checked(&mut net, &what);
    assert_eq!(net.bubbles.len(), n);
    assert_equilibrium(&net, &r, &what);
    // The report's energy is the network's.
    assert!(rel(r.energy, net.energy()) < 1e-13, "{what}: {} vs {}", r.energy, net.energy());
    // Relaxation lowers the energy (the straight-film Voronoi foam is not at equilibrium).
    assert!(r.energy < e0, "{what}: energy rose from {e0} to {}", r.energy);
    let per = r.energy / n as f64;
    let hex = honeycomb_energy_per_bubble(dom.area() / n as f64, 1.0);
    eprintln!("{what}: E0 {e0:.6} E {:.6}, per bubble / honeycomb = {:.5}", r.energy, per / hex);
    if dom.is_periodic_y() {
        // Euler on a torus, V - E + F = 0 with 3V = 2E: exactly 6N film sides in all.
        let sides: usize = (0..n).map(|b| net.film_sides(b)).sum();
        assert_eq!(sides, 6 * n, "{what}");
        assert_eq!(diagnostics::mean_film_sides(&net), 6.0);
        // Hexagonal honeycomb theorem (Hales): no partition of the torus into equal areas does
        // better than the honeycomb; a relaxed disordered monodisperse foam lies a few per cent
        // above it.
        assert!(per > hex && per < 1.06 * hex, "{what}: energy per bubble {per} vs honeycomb {hex}");
    }
}

#[test]
fn relaxed_voronoi_100() {
    for seed in [1, 2] {
        check_relaxed_voronoi(Domain::walls(1.0, 0.8), 100, seed);
        check_relaxed_voronoi(Domain::torus(1.0, 0.8), 100, seed);
    }
}

#[test]
fn relaxed_voronoi_725_walls() {
    for seed in [0, 2] {
        check_relaxed_voronoi(Domain::walls(1.0, 0.8), 725, seed);
    }
}

/// Same check, a seed that once stalled (the line search crawled at alpha ~ 1e-4 while films shrank
/// towards zero length): the solver now swaps films that a step would turn inside out.
#[test]
fn relaxed_voronoi_725_walls_seed1() {
    check_relaxed_voronoi(Domain::walls(1.0, 0.8), 725, 1);
}

#[test]
fn relaxed_voronoi_725_torus() {
    for seed in [1, 2] {
        check_relaxed_voronoi(Domain::torus(1.0, 0.8), 725, seed);
    }
}

#[test]
fn relaxation_is_deterministic() {
    for dom in [Domain::walls(1.0, 0.8), Domain::torus(1.0, 0.8)] {
        let s = spec(dom, 150, 9);
        let mut a = voronoi_foam(&s).unwrap();
        let mut b = voronoi_foam(&s).unwrap();
        assert!(a == b);
        let ra = relax_checked(&mut a, "deterministic a");
        let rb = relax_checked(&mut b, "deterministic b");
        // Bit for bit: same floating-point operations in the same order.
        assert!(a == b, "same seed, different relaxed networks");
        assert!(ra.energy == rb.energy, "{} vs {}", ra.energy, rb.energy);
        assert!(ra.pressures == rb.pressures);
        assert_eq!(ra.newton_steps, rb.newton_steps);
        let mut c = voronoi_foam(&spec(dom, 150, 10)).unwrap();
        let rc = relax_checked(&mut c, "deterministic c");
        assert!(a != c, "different seeds, same relaxed network");
        assert!(ra.energy != rc.energy);
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Stiff and extreme inputs
// ---------------------------------------------------------------------------------------------

fn stiff_area_tol(net: &Network) -> f64 {
    let mean = net.domain.area() / net.bubbles.len() as f64;
    let smallest = net.bubbles.iter().map(|b| b.target_area).fold(f64::INFINITY, f64::min);
    1e-12 * (mean / smallest).max(1.0)
}

/// Area ratio 100 between the two species: 20 large bubbles among 180 small ones.
fn bidisperse_ratio_100(dom: Domain, seed: u64) {
    let kind = if dom.is_periodic_y() { "torus" } else { "walls" };
    let what = format!("bidisperse 100:1 {kind} N=200 seed={seed}");
    let s =
        FoamSpec { areas: AreaDistribution::Bidisperse { ratio: 100.0, large_fraction: 0.1 }, ..spec(dom, 200, seed) };
    let mut net = voronoi_foam(&s).unwrap();
    let r = relax_checked(&mut net, &what);
    assert_equilibrium_area(&net, &r, stiff_area_tol(&net), &what);
}

#[test]
fn bidisperse_ratio_100_torus() {
    bidisperse_ratio_100(Domain::torus(1.0, 0.8), 4);
}

/// Regression: a wall bubble with three films and one contact could not lose a film to a T1
/// (sides were counted without the contact), the film shrank to 1e-10 and the factorisation lost
/// its inertia. Sides now count films and contacts.
#[test]
fn bidisperse_ratio_100_walls() {
    bidisperse_ratio_100(Domain::walls(1.0, 0.8), 4);
}

/// About two bubbles across a channel of width 0.1: most bubbles touch a wall, many both.
#[test]
fn narrow_channel_two_across() {
    for (n, seed) in [(20usize, 0u64), (30, 1), (30, 2), (40, 3)] {
        let what = format!("narrow channel 1x0.1 N={n} seed={seed}");
        let mut net = voronoi_foam(&spec(Domain::walls(1.0, 0.1), n, seed)).unwrap();
        let r = relax_checked(&mut net, &what);
        assert_equilibrium_area(&net, &r, stiff_area_tol(&net), &what);
    }
}

/// Set bubble `b`'s target to `small`, scaling the others so that the targets still sum to the
/// domain area.
fn shrink_target(net: &mut Network, b: usize, small: f64) {
    let total = net.domain.area();
    let others: f64 = (0..net.bubbles.len()).filter(|&k| k != b).map(|k| net.bubbles[k].target_area).sum();
    for k in 0..net.bubbles.len() {
        if k == b {
            net.bubbles[k].target_area = small;
        } else {
            net.bubbles[k].target_area *= (total - small) / others;
        }
    }
    let sum: f64 = net.bubbles.iter().map(|x| x.target_area).sum();
    assert!(rel(sum, total) < 1e-14);
}

/// Signed phi of the films of bubble `b` (positive = bulging out of it).
fn bubble_phis(net: &Network, b: usize) -> Vec<f64> {
    net.bubbles[b]
        .sides
        .iter()
        .filter_map(|s| match *s {
            Side::Film { film, reversed } => Some(if reversed { -net.films[film].phi } else { net.films[film].phi }),
            Side::Contact { .. } => None,
        })
        .collect()
}

/// Shrink one bubble of a relaxed foam to 1/50 of the mean area (the others grow to keep the
/// total) and relax; with `until_three_sided`, keep shrinking it by factors of 10 until its films
/// fall below the T1 length and it loses sides down to three (T1s never leave fewer than three).
///
/// Physics: walking round an interior bubble the tangent turns by 2 pi = n pi/3 (corners) +
/// sum 2 phi (films), so sum phi = (6 - n) pi / 6 whatever the bubble's size: a four-sided bubble
/// has mean phi = pi/12 = 0.26, and only a three-sided one must have a film with
/// |phi| >= pi/6 = 0.524 > 0.5. So the check |phi| > 0.5 can only be made on a three-sided bubble;
/// every stage is checked against the exact rule.
fn tiny_bubble(until_three_sided: bool) {
    let what = "tiny bubble torus N=100 seed=1";
    let mut net = voronoi_foam(&spec(Domain::torus(1.0, 0.8), 100, 1)).unwrap();
    relax_checked(&mut net, "tiny bubble: first relaxation");
    let n = net.bubbles.len();
    let b0 = (0..n).min_by_key(|&b| (net.film_sides(b), b)).unwrap();
    let id = net.bubbles[b0].id;
    let mean = net.domain.area() / n as f64;
    let mut small = mean / 50.0;
    let mut stage = 0;
    loop {
        // Bubble indices may move with topological changes; find it by its identity.
        let b = net.bubbles.iter().position(|x| x.id == id).expect("the small bubble survives");
        shrink_target(&mut net, b, small);
        let label = format!("{what}: area mean/{:.0}", mean / small);
        let r = relax_checked(&mut net, &label);
        assert_equilibrium_area(&net, &r, stiff_area_tol(&net), &label);
        let b = net.bubbles.iter().position(|x| x.id == id).expect("the small bubble survives");
        // Its own area to 1e-10 relative: the solver's 1e-13 of the mean area is 5e-12 of it at
        // 1/50, 5e-10 at 1/5000 -- hence checked at 1e-10 * (mean / 50) / small.
        let tol = 1e-10 * (mean / 50.0) / small;
        assert!(rel(net.area(b), small) < tol, "{label}: area {} vs {small}", net.area(b));
        let phis = bubble_phis(&net, b);
        let sides = phis.len();
        eprintln!("{label}: small bubble has {sides} films, phi {phis:?}");
        // The exact turning rule (see above) for the small bubble, to 1e-7 rad (a few corners
        // each within 1e-8 of 120 degrees, see assert_equilibrium).
        let sum: f64 = phis.iter().sum();
        let expected = (6.0 - sides as f64) * PI / 6.0;
        assert!((sum - expected).abs() < 1e-7, "{label}: sum phi {sum} vs {expected}");
        // The small bubble has a higher pressure than all its neighbours: every film bulges out.
        assert!(phis.iter().all(|&p| p > 0.0), "{label}: {phis:?}");
        if sides <= 3 {
            assert!(phis.iter().any(|p| p.abs() > 0.5), "{label}: no strongly curved film: {phis:?}");
            break;
        }
        if !until_three_sided {
            break;
        }
        stage += 1;
        assert!(stage <= 4, "{label}: still {sides}-sided at area mean/{:.0}", mean / small);
        small /= 10.0;
    }
}

/// The 1/50 stage. Observed (seed 1): converges in 7 Newton steps, no T1; the bubble stays
/// four-sided with phi 0.20, 0.32, 0.20, 0.32 (sum pi/3 as the turning rule demands), so no film
/// can reach |phi| > 0.5 here; that check is in `tiny_bubble_three_sided`.
#[test]
fn tiny_bubble_one_fiftieth() {
    tiny_bubble(false);
}

/// Shrink on to 1/500 and 1/5000 of the mean area until the bubble is three-sided, then check
/// |phi| > 0.5 (three-sided at equilibrium: phi = pi/6 on each film). The area tolerance of a
/// tiny bubble is bounded below by the round-off of its corners' coordinates
/// (`solver::area_floor`), which once left the 1/500 stage one digit short of 1e-13.
#[test]
fn tiny_bubble_three_sided() {
    tiny_bubble(true);
}

/// 20,000 bubbles on a torus 5 x 4 (mean area 1e-3): converges (about 80 Newton steps, about
/// 35 s in release on 2 cores; the Newton step itself costs ~0.2 s at 157,000 unknowns, most of
/// the rest is symbolic analysis after topological changes).
#[test]
fn twenty_thousand_bubbles() {
    let what = "torus 5x4 N=20000 seed=11";
    let t = Instant::now();
    // Two Lloyd steps, like the default scene: a raw Voronoi start (cells up to five times their
    // target) also converges, in staged relaxation, but takes minutes at this size.
    let mut net = voronoi_foam(&FoamSpec { lloyd_steps: 2, ..spec(Domain::torus(5.0, 4.0), 20_000, 11) }).unwrap();
    eprintln!("{what}: generated in {:.2} s", t.elapsed().as_secs_f64());
    let r = relax_checked(&mut net, what);
    assert_equilibrium(&net, &r, what);
    let sides: usize = (0..net.bubbles.len()).map(|b| net.film_sides(b)).sum();
    assert_eq!(sides, 6 * 20_000);
    let hex = honeycomb_energy_per_bubble(1e-3, 1.0);
    let per = r.energy / 20_000.0;
    assert!(per > hex && per < 1.06 * hex, "{per} vs {hex}");
    eprintln!("{what}: total {:.2} s", t.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// The exact derivatives of the solver against finite differences
// ---------------------------------------------------------------------------------------------

/// A small curved foam: relaxed, then every film bent to a random phi in (-0.9, 0.9) (both the
/// series branch |phi| < 0.5 and the closed forms are exercised), with random pressures.
fn curved_foam(dom: Domain, seed: u64) -> (Network, Vec<f64>) {
    use rand::{RngExt, SeedableRng};
    let mut net = voronoi_foam(&FoamSpec { lloyd_steps: 2, ..spec(dom, 14, seed) }).unwrap();
    relax_checked(&mut net, "derivative test foam");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for f in net.films.iter_mut() {
        f.phi = 1.8 * (rng.random::<f64>() - 0.5);
    }
    net.validate().unwrap();
    let pscale = net.gamma / (dom.area() / net.bubbles.len() as f64).sqrt();
    let mut p: Vec<f64> = (0..net.bubbles.len()).map(|_| pscale * (rng.random::<f64>() - 0.5)).collect();
    // The dropped bubble's constraint is the redundant one (DofMap): `jacobian` and
    // `lagrangian_gradient` omit it while the Hessian terms use all of `p`, so the two agree only
    // with its p = 0 -- which is what relax always passes (its multiplier is never updated).
    p[foamflow::solver::dofs::dropped_bubble(&net).unwrap()] = 0.0;
    (net, p)
}

#[test]
fn hessian_and_jacobian_match_finite_differences() {
    for dom in [Domain::torus(1.0, 0.8), Domain::walls(1.0, 0.8)] {
        let (mut net, p) = curved_foam(dom, 3);
        let dofs = DofMap::new(&net, Pin { x: true, y: dom.is_periodic_y() });
        let w = common::derivatives_vs_finite_differences(&mut net, &dofs, &p, None);
        eprintln!(
            "derivatives ({}): n_primal {}; relative errors: {w:?}",
            if dom.is_periodic_y() { "torus" } else { "walls" },
            dofs.n_primal
        );
        // Expected errors ~1e-9 relative (see the helper); 1e-6 leaves three orders of margin yet a
        // wrong term (a missing factor, sign or coupling) gives an error of order 1.
        assert!(w.hessian < 1e-6, "Hessian vs finite differences: {:e}", w.hessian);
        assert!(w.jacobian < 1e-6, "area Jacobian vs finite differences: {:e}", w.jacobian);
        assert!(w.gradient < 1e-6, "energy gradient vs finite differences: {:e}", w.gradient);
    }
}

/// Every scene shipped in `scenes/` relaxes to an equilibrium that passes the same checks (they
/// are what users start from).
#[test]
fn bundled_scenes_relax() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut paths: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    paths.sort();
    assert!(paths.len() >= 4, "scenes/ holds the bundled scenes");
    for path in paths.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
        let what = path.display().to_string();
        let scene = foamflow::scene::Scene::load(path).unwrap();
        let mut net = voronoi_foam(&scene.foam_spec()).unwrap();
        let r = relax(&mut net, &scene.solver_options()).unwrap_or_else(|e| panic!("{what}: {e}"));
        let smallest = net.bubbles.iter().map(|b| b.target_area).fold(f64::INFINITY, f64::min);
        let mean = net.domain.area() / net.bubbles.len() as f64;
        assert_equilibrium_area(&net, &r, 1e-12 * (mean / smallest).max(1.0), &what);
    }
}

/// A tolerance below the round-off of the evaluation cannot be met: the relaxation stops as
/// stagnated once its Newton steps stop halving the residuals, a few steps after reaching
/// the floor, not at its step limit, and with the floor it reached.
#[test]
fn an_unreachable_tolerance_stops_as_stagnated_near_its_floor() {
    let mut net = voronoi_foam(&spec(Domain::walls(1.0, 0.8), 60, 3)).unwrap();
    let opts = SolverOptions { force_tolerance: 1e-20, ..SolverOptions::default() };
    match relax(&mut net, &opts) {
        Err(foamflow::solver::SolverError::Stagnated { step, stale, force_residual, area_residual, .. }) => {
            eprintln!(
                "stagnated at Newton step {step} ({stale} stale), force {force_residual:.1e}, area {area_residual:.1e}"
            );
            assert!(step < 100, "stagnation found only at Newton step {step}");
            // The floor reached is the round-off of a converged foam.
            assert!(force_residual < 1e-11 && area_residual < 1e-12, "{force_residual:e} {area_residual:e}");
        }
        other => panic!("expected the stagnation error, got {:?}", other.map(|r| r.newton_steps)),
    }
}

/// The dropped area constraint (implied by the others) takes the round-off of the total area: in
/// a bidisperse foam of ratio 20 (0.95 of the bubbles large) whose last bubble is small, it falls
/// on a large bubble, and every bubble ends within the solver's area tolerance of its own target
/// (1e-13 relative, with its round-off margin of 10; a small dropped bubble was 1.7e-12 off).
#[test]
fn the_implied_area_constraint_is_a_large_bubbles() {
    use foamflow::solver::dofs::dropped_bubble;
    let mut small_last = 0;
    for seed in 1..=4 {
        let spec = FoamSpec {
            domain: Domain::walls(1.0, 0.8),
            bubbles: 725,
            seed,
            lloyd_steps: 2,
            areas: AreaDistribution::Bidisperse { ratio: 20.0, large_fraction: 0.95 },
            gamma: 1.0,
        };
        let mut net = voronoi_foam(&spec).unwrap();
        relax(&mut net, &SolverOptions::default()).unwrap();
        let d = dropped_bubble(&net).unwrap();
        let largest = net.bubbles.iter().map(|b| b.target_area).fold(0.0, f64::max);
        small_last += usize::from(net.bubbles.last().unwrap().target_area < 0.5 * largest);
        assert!(net.bubbles[d].target_area >= 0.5 * largest, "seed {seed}: dropped bubble {d}");
        for (b, bubble) in net.bubbles.iter().enumerate() {
            let err = (net.area(b) - bubble.target_area).abs() / bubble.target_area;
            assert!(err <= 1e-12, "seed {seed}: bubble {b} off its area by {err:e}");
        }
    }
    assert!(small_last > 0, "no foam whose last bubble is small: the case is not exercised");
}

/// A start whose areas cannot be brought to their targets in stages (targets 1e7 apart, far
/// beyond what a scene may ask) ends with an error saying so, after a bounded number of stages,
/// rather than staging for ever.
#[test]
fn an_unreachable_staging_ends_with_an_error() {
    let mut net = voronoi_foam(&spec(Domain::walls(0.3, 0.24), 30, 1)).unwrap();
    let total: f64 = net.bubbles.iter().map(|b| b.target_area).sum();
    let weights: Vec<f64> = (0..net.bubbles.len()).map(|b| if b % 2 == 0 { 1e7 } else { 1.0 }).collect();
    let sum: f64 = weights.iter().sum();
    for (b, w) in net.bubbles.iter_mut().zip(&weights) {
        b.target_area = total * w / sum;
    }
    match relax(&mut net, &SolverOptions::default()) {
        Err(foamflow::solver::SolverError::Staging { stages, steps, worst }) => {
            assert!(stages <= 1000 && steps <= 500 && worst > 1.0, "{stages} stages, {steps} steps, worst {worst:e}");
        }
        other => panic!("expected an error about the staging, got {other:?}"),
    }
}
