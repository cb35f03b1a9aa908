//! The quasistatic flow past an obstacle: the push, the momentum balance, topological changes
//! along the way, and the physics the paper reports (symmetry, lift sign, drag ordering).
use foamflow::flow::{Flow, FlowSpec, IterationRecord, ObstacleSpec};
use foamflow::generate::{AreaDistribution, FoamSpec};
use foamflow::geometry::Vec2;
use foamflow::geometry::domain::Domain;
use foamflow::geometry::outline::Shape;
use foamflow::solver::SolverOptions;

fn flow_spec(bubbles: usize, seed: u64, shape: Shape, a_r: f64, iterations: usize) -> FlowSpec {
    let domain = Domain::walls(1.0, 0.5);
    FlowSpec {
        foam: FoamSpec { domain, bubbles, seed, lloyd_steps: 2, areas: AreaDistribution::Monodisperse, gamma: 1.0 },
        solver: SolverOptions::default(),
        obstacle: Some(ObstacleSpec { shape, area_ratio: a_r, centre: Vec2::new(0.5, 0.25), incidence: 0.0, growth_steps: 6 }),
        area_step: 5e-4,
        iterations,
        transient: 0,
    }
}

fn run(spec: &FlowSpec) -> (Flow, Vec<IterationRecord>) {
    let mut flow = Flow::prepare(spec).unwrap();
    let records = (0..spec.iterations).map(|_| flow.step().unwrap()).collect();
    (flow, records)
}

#[test]
fn momentum_balance_holds_at_every_iteration() {
    let spec = flow_spec(150, 3, Shape::Circle, 4.0, 60);
    let (flow, records) = run(&spec);
    flow.net.validate().unwrap();
    let t1s: usize = records.iter().map(|r| r.topology.total()).sum();
    for r in &records {
        let f = r.forces.unwrap();
        eprintln!(
            "it {:3} drag {:+.6} lift {:+.6} jump*W {:+.6} resid {:+.2e} newton {} t1 {} {:.1} ms",
            r.iteration, f.drag, f.lift, r.push_pressure_jump * 0.5, r.momentum_residual.unwrap(), r.newton_steps, r.topology.total(), r.seconds * 1e3
        );
    }
    eprintln!("t1s {t1s}");
    for r in &records {
        assert!(r.momentum_residual.unwrap().abs() < 1e-8, "iteration {}: {:?}", r.iteration, r.momentum_residual);
    }
}

#[test]
#[ignore]
fn trace_one() {
    let spec = flow_spec(150, 3, Shape::Circle, 4.0, 3);
    let mut flow = Flow::prepare(&spec).unwrap();
    flow.step().unwrap();
    flow.step().unwrap();
    eprintln!("----");
    unsafe { std::env::set_var("FOAMFLOW_TRACE", "1") };
    flow.step().unwrap();
}

#[test]
#[ignore]
fn area_sums() {
    let spec = flow_spec(150, 3, Shape::Circle, 4.0, 3);
    let flow = Flow::prepare(&spec).unwrap();
    let net = &flow.net;
    let o = net.obstacle.as_ref().unwrap();
    let sa: f64 = (0..net.bubbles.len()).map(|b| net.area(b)).sum();
    let st: f64 = net.bubbles.iter().map(|b| b.target_area).sum();
    eprintln!("sum areas {sa:.17e} sum targets {st:.17e} domain-obstacle {:.17e} obstacle {:.17e}", net.domain.area() - o.area(), o.area());
    // contact areas total vs obstacle area minus polygon of feet
    let mut ca = 0.0;
    for b in &net.bubbles { for s in &b.sides { if let foamflow::network::Side::Contact{boundary: foamflow::network::Boundary::Obstacle, from, to, ..} = s { ca += net.obstacle_contact_area(*from, *to); } } }
    let feet: Vec<(f64, Vec2)> = { let mut f: Vec<(f64, Vec2)> = net.vertices.iter().filter_map(|v| v.anchor.obstacle_s().map(|s| (s, v.pos))).collect(); f.sort_by(|a,b| a.0.total_cmp(&b.0)); f };
    let mut poly = 0.0; for k in 0..feet.len() { let (a, b) = (feet[k].1, feet[(k+1)%feet.len()].1); poly += 0.5*(a.x*b.y - a.y*b.x); }
    eprintln!("contact areas {ca:.17e} feet polygon {poly:.17e} sum {:.17e}", ca + poly);
}

#[test]
#[ignore]
fn paper_scale_timing() {
    let domain = Domain::walls(1.0, 0.8);
    let spec = FlowSpec {
        foam: FoamSpec { domain, bubbles: 725, seed: 1, lloyd_steps: 2, areas: AreaDistribution::Monodisperse, gamma: 1.0 },
        solver: SolverOptions::default(),
        obstacle: Some(ObstacleSpec { shape: Shape::Circle, area_ratio: 10.0, centre: Vec2::new(0.5, 0.4), incidence: 0.0, growth_steps: 10 }),
        area_step: 5e-4,
        iterations: 200,
        transient: 0,
    };
    let t = std::time::Instant::now();
    let mut flow = Flow::prepare(&spec).unwrap();
    eprintln!("prepare {:.2} s", t.elapsed().as_secs_f64());
    let t = std::time::Instant::now();
    let (mut newton, mut t1, mut worst) = (0, 0, 0.0f64);
    for i in 0..spec.iterations {
        let r = flow.step().unwrap_or_else(|e| panic!("{i}: {e}"));
        newton += r.newton_steps;
        t1 += r.topology.total();
        worst = worst.max(r.momentum_residual.unwrap().abs());
        if i % 20 == 0 { let f = r.forces.unwrap(); eprintln!("{i}: drag {:.4} lift {:.4} t1 {t1}", f.drag, f.lift); }
    }
    let dt = t.elapsed().as_secs_f64();
    eprintln!("{} iterations in {dt:.2} s ({:.2} ms each), newton {newton}, changes {t1}, worst momentum {worst:.1e}", spec.iterations, 1e3 * dt / spec.iterations as f64);
}

#[test]
#[ignore]
fn paper_scale_trace() {
    let domain = Domain::walls(1.0, 0.8);
    let spec = FlowSpec {
        foam: FoamSpec { domain, bubbles: 725, seed: 1, lloyd_steps: 2, areas: AreaDistribution::Monodisperse, gamma: 1.0 },
        solver: SolverOptions::default(),
        obstacle: Some(ObstacleSpec { shape: Shape::Circle, area_ratio: 10.0, centre: Vec2::new(0.5, 0.4), incidence: 0.0, growth_steps: 10 }),
        area_step: 5e-4,
        iterations: 30,
        transient: 0,
    };
    let mut flow = Flow::prepare(&spec).unwrap();
    for _ in 0..25 { flow.step().unwrap(); }
    let net = &flow.net;
    for b in [5usize] {
        eprintln!("bubble {b}: centroid {:?} target {:.3e} sides {:?}", net.centroid(b), net.bubbles[b].target_area, net.bubbles[b].sides);
        for s in &net.bubbles[b].sides { if let foamflow::network::Side::Film{film, ..} = s { eprintln!("  film {film} len {:.3e} phi {:.3} ends {:?}", net.film_length(*film), net.films[*film].phi, net.films[*film].ends.map(|v| net.vertices[v].anchor)); } }
    }
    unsafe { std::env::set_var("FOAMFLOW_TRACE", "1") };
    for _ in 0..3 { let r = flow.step().unwrap(); eprintln!("---- {} ms", r.seconds * 1e3); }
}

#[test]
#[ignore]
fn predictor_error() {
    let spec = flow_spec(150, 3, Shape::Circle, 4.0, 3);
    let mut flow = Flow::prepare(&spec).unwrap();
    flow.step().unwrap();
    let a = flow.net.clone();
    flow.step().unwrap();
    let b = flow.net.clone();
    flow.step().unwrap();
    let c = flow.net.clone();
    let lx = 1.0;
    let un = |d: f64| d - lx * (d / lx).round();
    let mut worst = Vec::new();
    for v in 0..a.vertices.len() {
        let d1 = Vec2::new(un(b.vertices[v].pos.x - a.vertices[v].pos.x), b.vertices[v].pos.y - a.vertices[v].pos.y);
        let d2 = Vec2::new(un(c.vertices[v].pos.x - b.vertices[v].pos.x), c.vertices[v].pos.y - b.vertices[v].pos.y);
        worst.push(((d2 - d1).norm(), d1.norm(), v, c.vertices[v].anchor));
    }
    worst.sort_by(|x, y| y.0.total_cmp(&x.0));
    for w in &worst[..8] { eprintln!("{w:?}"); }
}
