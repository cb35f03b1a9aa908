//! The quasistatic flow past an obstacle: the push, the momentum balance, topological changes
//! along the way, and the physics the paper reports (symmetry, lift sign, drag ordering).
mod common;

use foamflow::flow::{Flow, FlowSpec, IterationRecord, ObstacleSpec};
use foamflow::generate::voronoi_foam;
use foamflow::geometry::Vec2;
use foamflow::geometry::domain::Wall;
use foamflow::geometry::outline::Shape;
use foamflow::network::{Anchor, Boundary, Network, Side};
use foamflow::solver::SolverOptions;
use foamflow::statistics::Summary;

/// Run every iteration, checking after each that the network is valid, every area is held and
/// nothing is NaN.
fn run(spec: &FlowSpec) -> (Flow, Vec<IterationRecord>) {
    let mut flow = Flow::prepare(spec).unwrap();
    let mut records = Vec::new();
    for _ in 0..spec.iterations {
        let r = flow.step().unwrap_or_else(|e| panic!("{e}"));
        flow.net.validate().unwrap_or_else(|e| panic!("iteration {}: {e}", r.iteration));
        // The solver stops at 1e-13 relative, or at its round-off floor (which grows as
        // 1/sqrt(area) of the smallest bubble, e.g. a pinched-off one), or within ten times that
        // once the residual has stopped improving: the bound it guarantees.
        let bound = 10.0 * spec.solver.area_tolerance.max(foamflow::solver::area_floor(&flow.net));
        assert!(r.area_residual <= bound, "iteration {}: area residual {:e} > {bound:e}", r.iteration, r.area_residual);
        assert!(r.force_residual < 1e-9, "iteration {}: force residual {:e}", r.iteration, r.force_residual);
        // The push holds: the domain's x-moment, walked over every bubble, is the target (the
        // solver evaluates it from the seam films and a constant kept while the topology is).
        let state = flow.state();
        let scale = flow.net.domain.lx * flow.net.bubbles.iter().map(|b| b.target_area).sum::<f64>();
        let moment = foamflow::push::moment::x_moment(&flow.net, &state.push.offsets);
        let off = (moment - state.push.target).abs() / scale;
        assert!(off <= bound, "iteration {}: push moment off by {off:e} > {bound:e}", r.iteration);
        records.push(r);
    }
    (flow, records)
}

/// A flow at the paper's push per iteration, over 200 iterations (the foam travels 0.2 of the
/// channel, three obstacle diameters), averaged after the first 40.
fn summary(shape: Shape, a_r: f64, seed: u64) -> Summary {
    let spec = FlowSpec { transient: 40, ..common::channel_flow(150, seed, shape, a_r, 200) };
    let (_, records) = run(&spec);
    Summary::of(&records, spec.transient).unwrap()
}

#[test]
fn momentum_balance_holds_at_every_iteration() {
    let spec = FlowSpec { area_step: 5e-3, ..common::channel_flow(150, 3, Shape::Circle, 4.0, 80) };
    let (_, records) = run(&spec);
    let changes: usize = records.iter().map(|r| r.topology.total()).sum();
    // The foam travels 0.8 of the channel: many T1s happen, and the balance holds through them.
    assert!(changes > 10, "only {changes} topological changes");
    // W * jump = drag exactly at equilibrium; the solver's force residual (1e-10) bounds the
    // difference far below 1e-8 (measured ~1e-14).
    for r in &records {
        let residual = r.momentum_residual.unwrap();
        assert!(residual.abs() < 1e-8, "iteration {}: W * jump - drag = {residual:e}", r.iteration);
    }
}

/// The foam reflected in the channel's mid-line `y = W / 2`: orientation flips, so every film
/// swaps its left and right bubbles and its bulge (`phi -> -phi`), and every bubble's cycle is
/// reversed.
fn mirrored(net: &Network) -> Network {
    let mut m = net.clone();
    let h = net.domain.height();
    for v in m.vertices.iter_mut() {
        v.pos.y = h - v.pos.y;
        v.anchor = match v.anchor {
            Anchor::Wall(Wall::Bottom) => Anchor::Wall(Wall::Top),
            Anchor::Wall(Wall::Top) => Anchor::Wall(Wall::Bottom),
            a => a,
        };
    }
    for f in m.films.iter_mut() {
        f.bubbles.swap(0, 1);
        f.phi = -f.phi;
        f.shift[1] = -f.shift[1];
    }
    for b in m.bubbles.iter_mut() {
        b.sides.reverse();
        for s in b.sides.iter_mut() {
            *s = match *s {
                Side::Film { film, reversed } => Side::Film { film, reversed: !reversed },
                Side::Contact { boundary, from, to, shift } => {
                    let boundary = match boundary {
                        Boundary::Wall(Wall::Bottom) => Boundary::Wall(Wall::Top),
                        Boundary::Wall(Wall::Top) => Boundary::Wall(Wall::Bottom),
                        b => b,
                    };
                    Side::Contact { boundary, from: to, to: from, shift: [-shift[0], shift[1]] }
                }
            };
        }
    }
    m.validate().unwrap();
    m
}

/// An up-down symmetric obstacle in the mirror image of a foam feels the mirror image of the
/// force: the same drag and the opposite lift, iteration by iteration, so the lift averages to
/// zero over the pair (and over any ensemble of foams, which contains each foam's mirror image as
/// often as the foam). Checked while the two runs go through the same topological changes; the
/// tolerance 1e-7 allows for the solver's tolerance (force residual 1e-10) amplified by the
/// stiffness of the foam, and a broken symmetry gives differences of order 0.1.
#[test]
fn symmetric_obstacles_feel_opposite_lifts_in_mirror_foams() {
    for shape in
        [Shape::Circle, Shape::square(), Shape::HorizontalStadium, Shape::DiamondCircle { corner_fraction: 0.125 }]
    {
        let spec = common::channel_flow(150, 5, shape.clone(), 4.0, 60);
        let foam = voronoi_foam(&spec.foam).unwrap();
        let mut a = Flow::from_foam(foam.clone(), &spec).unwrap();
        let mut b = Flow::from_foam(mirrored(&foam), &spec).unwrap();
        let (mut compared, mut lift_scale) = (0, 0.0f64);
        for _ in 0..spec.iterations {
            let (ra, rb) = (a.step().unwrap(), b.step().unwrap());
            // The same changes (their events lie at mirrored places, with other bubble ids).
            let counts = |t: &foamflow::topology::PassCounts| (t.t1, t.foot_on, t.foot_off, t.pinch_off);
            if counts(&ra.topology) != counts(&rb.topology) {
                break;
            }
            let (fa, fb) = (ra.forces.unwrap(), rb.forces.unwrap());
            lift_scale = lift_scale.max(fa.lift.abs());
            assert!(
                (fa.drag - fb.drag).abs() < 1e-7,
                "{shape:?} iteration {}: drag {} vs {}",
                ra.iteration,
                fa.drag,
                fb.drag
            );
            assert!(
                (fa.lift + fb.lift).abs() < 1e-7,
                "{shape:?} iteration {}: lift {} vs {}",
                ra.iteration,
                fa.lift,
                fb.lift
            );
            assert!((fa.torque + fb.torque).abs() < 1e-7, "{shape:?} iteration {}: torque", ra.iteration);
            compared += 1;
        }
        eprintln!("{shape:?}: {compared} iterations mirrored, |lift| up to {lift_scale:.3}");
        // The comparison covers a real stretch of the flow, with a lift far from zero.
        assert!(compared >= 30 && lift_scale > 0.05, "{shape:?}: {compared} iterations, lift {lift_scale}");
    }
}

#[test]
fn asymmetric_aerofoil_lifts_downwards() {
    let s = summary(Shape::AsymmetricAerofoil { r1: 3.0, r2: 0.75, theta1: 30f64.to_radians() }, 4.0, 5);
    let f = s.forces.as_ref().unwrap();
    let stderr = f.lift.stderr.unwrap();
    eprintln!(
        "lift {:.4} +- {stderr:.4}; network {:.4}, pressure {:.4}",
        f.lift.mean, f.network_lift.mean, f.pressure_lift.mean
    );
    // Negative by more than three (blocked) standard errors. The paper finds it mostly from
    // pressure at a_r ~ 10 in 725 bubbles; in this small foam the network part dominates (printed
    // above), so the split is not asserted here.
    assert!(f.lift.mean + 3.0 * stderr < 0.0, "lift {} +- {stderr}", f.lift.mean);
}

#[test]
fn blunt_and_large_obstacles_drag_more() {
    // (mean, blocked standard error): runs of two or more iterations always have one.
    let drag = |shape: Shape, a_r: f64| {
        let s = summary(shape.clone(), a_r, 5);
        let d = s.forces.unwrap().drag;
        let stderr = d.stderr.unwrap();
        eprintln!("{shape:?} a_r {a_r}: drag {:.4} +- {stderr:.4}", d.mean);
        (d.mean, stderr)
    };
    let vertical = drag(Shape::VerticalStadium, 4.0);
    let horizontal = drag(Shape::HorizontalStadium, 4.0);
    assert!(vertical.0 - 3.0 * vertical.1 > horizontal.0 + 3.0 * horizontal.1);
    let small = drag(Shape::Circle, 1.5);
    let large = drag(Shape::Circle, 10.0);
    assert!(large.0 - 3.0 * large.1 > small.0 + 3.0 * small.1);
}

/// Stiff scenes on a small foam (the full suite is scenes/extreme, tests/extreme.rs): each
/// completes every iteration with finite outputs, the momentum balance at round-off, a valid
/// network and no crossed films.
#[test]
fn stiff_scenes_complete() {
    let base = || common::channel_flow(150, 7, Shape::Circle, 4.0, 25);
    let with_obstacle = |spec: FlowSpec, f: &dyn Fn(&mut ObstacleSpec)| {
        let mut spec = spec;
        f(spec.obstacle.as_mut().unwrap());
        spec
    };
    let cases: Vec<(&str, FlowSpec)> = vec![
        ("a_r = 30", with_obstacle(base(), &|o| o.area_ratio = 30.0)),
        (
            "corner radius L/32",
            with_obstacle(base(), &|o| o.shape = Shape::RoundedSquare { corner_fraction: 1.0 / 32.0 }),
        ),
        ("obstacle at y = 0.25 W", with_obstacle(base(), &|o| o.centre.y = 0.125)),
        ("dA ten times the paper's", FlowSpec { area_step: 5e-3, ..base() }),
        ("l_c = 1e-5", FlowSpec { solver: SolverOptions { t1_length: 1e-5, ..SolverOptions::default() }, ..base() }),
        // Circle of radius r = sqrt(4 A_b / pi) (a_r = 4) with a gap of 0.1 d_b to the bottom wall.
        (
            "obstacle nearly touching a wall",
            with_obstacle(base(), &|o| {
                let a_b = 0.5 / 150.0;
                let r = (4.0 * a_b / std::f64::consts::PI).sqrt();
                o.centre.y = r + 0.1 * (4.0 * a_b / std::f64::consts::PI).sqrt();
            }),
        ),
    ];
    for (name, spec) in cases {
        let mut flow = Flow::prepare(&spec).unwrap_or_else(|e| panic!("{name}: cannot prepare: {e}"));
        for _ in 0..spec.iterations {
            let r = flow.step().unwrap_or_else(|e| panic!("{name}: iteration {}: {e}", flow.iteration() + 1));
            let f = r.forces.unwrap();
            for x in [f.drag, f.lift, f.torque, r.energy, r.push_pressure_jump] {
                assert!(x.is_finite(), "{name}: iteration {}: non-finite output", r.iteration);
            }
            assert!(r.momentum_residual.unwrap().abs() < 1e-8, "{name}: iteration {}", r.iteration);
            flow.net.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert_eq!(flow.iteration(), spec.iterations, "{name}");
        assert_eq!(films_cross(&flow.net), None, "{name}: crossed films");
    }
}

/// Whether any two films cross (away from shared vertices): each arc as a 16-segment polyline,
/// compared with every other film's periodic images. For test-sized foams only (quadratic).
fn films_cross(net: &Network) -> Option<(usize, usize)> {
    use foamflow::geometry::arc::{cross, point_at};
    let poly = |f: usize| -> Vec<Vec2> {
        let a = net.vertices[net.films[f].ends[0]].pos;
        (0..=16).map(|k| a + point_at(net.chord(f), net.films[f].phi, k as f64 / 16.0)).collect()
    };
    let polys: Vec<Vec<Vec2>> = (0..net.films.len()).map(poly).collect();
    let hit = |p: Vec2, q: Vec2, r: Vec2, s: Vec2| {
        let d = |a: Vec2, b: Vec2, c: Vec2| cross(b - a, c - a);
        d(p, q, r) * d(p, q, s) < 0.0 && d(r, s, p) * d(r, s, q) < 0.0
    };
    for f in 0..polys.len() {
        for g in f + 1..polys.len() {
            let (ef, eg) = (net.films[f].ends, net.films[g].ends);
            if ef.iter().any(|v| eg.contains(v)) {
                continue;
            }
            for i in -1..=1 {
                let off = net.domain.offset([i, 0]);
                for a in polys[f].windows(2) {
                    for b in polys[g].windows(2) {
                        if hit(a[0], a[1], b[0] + off, b[1] + off) {
                            return Some((f, g));
                        }
                    }
                }
            }
        }
    }
    None
}

/// A thin bubble pressed between a film and the obstacle is cut in two (pinch-off) rather than
/// stopping the run: this foam meets it near iteration 280 (before pinch-offs existed, the run
/// stopped there). Through it the network stays valid, every area is held (in `run`), the total
/// target area is unchanged and the momentum balance holds.
#[test]
fn pinched_bubbles_are_cut_in_two() {
    let spec = common::channel_flow(150, 5, Shape::Circle, 2.0, 320);
    let (flow, records) = run(&spec);
    let pinches: usize = records.iter().map(|r| r.topology.pinch_off).sum();
    assert!(pinches >= 1, "no pinch-off happened");
    // Each is reported: the bubble cut, the new bubble (a new id), the pressing bubble, on the
    // obstacle's outline.
    let events: Vec<_> = records
        .iter()
        .flat_map(|r| &r.topology.events)
        .filter(|e| e.kind == foamflow::topology::ChangeKind::PinchOff)
        .collect();
    assert_eq!(events.len(), pinches);
    let outline = flow.net.obstacle.as_ref().unwrap();
    for e in &events {
        assert_eq!((e.bubbles.len(), e.boundary), (3, Some(foamflow::network::Boundary::Obstacle)));
        assert!(e.bubbles[1] >= 150, "a new id (the foam had ids 0 to 149): {:?}", e.bubbles);
        assert!(outline.signed_distance(e.position).abs() < 1e-12, "on the outline");
    }
    let net = &flow.net;
    assert_eq!(net.bubbles.len(), 149 + pinches, "each pinch-off adds one bubble");
    let total: f64 = net.bubbles.iter().map(|b| b.target_area).sum();
    let free = net.domain.area() - net.obstacle.as_ref().unwrap().area();
    assert!((total - free).abs() < 1e-12 * free, "targets {total} vs free area {free}");
    let ids: std::collections::BTreeSet<u64> = net.bubbles.iter().map(|b| b.id).collect();
    assert_eq!(ids.len(), net.bubbles.len(), "bubble ids stay unique");
    for r in &records {
        assert!(r.momentum_residual.unwrap().abs() < 1e-8, "iteration {}", r.iteration);
    }
    assert_eq!(films_cross(net), None, "crossed films");
}

/// Every bundled scene with an obstacle prepares: the obstacle is grown to its area ratio at its
/// place, every bubble holds its area, and no film reaches into the obstacle. (Insertion used to
/// fail on some scenes, depending on where the obstacle centre fell in the captured bubble.)
#[test]
fn bundled_obstacle_scenes_prepare() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut paths: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    paths.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    paths.sort();
    let mut prepared = 0;
    for path in &paths {
        let what = path.display().to_string();
        let spec = foamflow::scene::Scene::load(path).unwrap().flow_spec();
        let Some(obstacle) = spec.obstacle.clone() else { continue };
        let started = std::time::Instant::now();
        let flow = Flow::prepare(&spec).unwrap_or_else(|e| panic!("{what}: {e}"));
        let net = &flow.net;
        net.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
        let outline = net.obstacle.as_ref().unwrap();
        // Insertion removes one bubble; the obstacle is a_r times the mean area of those left.
        let n = net.bubbles.len() as f64;
        let expected = obstacle.area_ratio * net.domain.area() / (n + obstacle.area_ratio);
        // The outline is built to its area in closed form: round-off only (1e-12 relative).
        assert!((outline.area() / expected - 1.0).abs() < 1e-12, "{what}: obstacle area {}", outline.area());
        let off = (outline.centroid() - obstacle.centre).norm();
        assert!(off < 1e-12, "{what}: obstacle centroid {off:e} from the scene's centre");
        // The solver's area tolerance (1e-13 relative) with the round-off margin of its test.
        for b in 0..net.bubbles.len() {
            let e = (net.area(b) / net.bubbles[b].target_area - 1.0).abs();
            assert!(e < 1e-12, "{what}: bubble {b} area off by {e:e}");
        }
        for v in net.vertices.iter().filter(|v| v.anchor == Anchor::Free) {
            assert!(!outline.contains(v.pos), "{what}: a free vertex inside the obstacle at {:?}", v.pos);
        }
        for f in 0..net.films.len() {
            let a = net.vertices[net.films[f].ends[0]].pos;
            for k in 1..8 {
                let p = a + foamflow::geometry::arc::point_at(net.chord(f), net.films[f].phi, k as f64 / 8.0);
                assert!(!outline.contains(p), "{what}: film {f} reaches into the obstacle at {p:?}");
            }
        }
        eprintln!("{what}: prepared in {:.2} s", started.elapsed().as_secs_f64());
        prepared += 1;
    }
    assert!(prepared >= 10, "scenes/ holds the paper's obstacles ({prepared} found)");
}

/// Every iteration says where its time went: the counters of the real step are filled, their
/// parts fit in the iteration's wall time, and they go into `/solver` and back.
#[test]
fn iterations_carry_their_stage_times() {
    use foamflow::recording::convert;
    let spec = common::channel_flow(60, 5, Shape::Circle, 2.0, 5);
    let (_, records) = run(&spec);
    for r in &records {
        let s = &r.stages;
        assert!(s.relax.seconds() > 0.0 && s.evaluate.seconds() > 0.0 && s.line_search.seconds() > 0.0, "{s:?}");
        assert!(s.forces.seconds() > 0.0 && s.seam.seconds() > 0.0 && s.predict.seconds() > 0.0, "{s:?}");
        let newton = s.evaluate.seconds() + s.symbolic.seconds() + s.factorise.seconds() + s.solve.seconds();
        assert!(newton + s.line_search.seconds() + s.topology.seconds() <= s.relax.seconds(), "{s:?}");
        assert!(s.relax.seconds() + s.forces.seconds() + s.seam.seconds() <= r.seconds, "{s:?} in {} s", r.seconds);
        let stats = convert::solver_stats(r);
        let recorded = stats.stage_seconds.as_ref().expect("stage times recorded");
        assert_eq!(recorded.relax, s.relax.seconds());
        let back = convert::record_from(&stats, None).stages;
        assert!((back.relax.seconds() - s.relax.seconds()).abs() < 1e-9);
        assert!((back.factorise.seconds() - s.factorise.seconds()).abs() < 1e-9);
    }
}
