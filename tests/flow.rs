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
