use foamflow::generate::*;
use foamflow::geometry::domain::*;
use foamflow::solver::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(16);
    let kind = args.get(2).map(|s| s.as_str()).unwrap_or("honey");
    let lx: f64 = std::env::var("LX").ok().map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let mut net = if kind == "honey" {
        honeycomb(4, n, 1e-3, 1.0)
    } else {
        let y = if kind == "torus" { YBoundary::Periodic { ly: 0.8 } } else { YBoundary::Walls { width: 0.8 } };
        voronoi_foam(&FoamSpec {
            domain: Domain { lx, y },
            bubbles: n,
            seed: 1,
            lloyd_steps: std::env::var("LLOYD").ok().map(|s| s.parse().unwrap()).unwrap_or(2),
            areas: AreaDistribution::Monodisperse,
            gamma: 1.0,
        })
        .unwrap()
    };
    let e0 = net.energy();
    let t = std::time::Instant::now();
    let r = relax(&mut net, &SolverOptions::default());
    println!("{:?}", t.elapsed());
    match r {
        Ok(r) => println!(
            "e0 {e0} e {} steps {} t1 {} fr {:e} ar {:e} per bubble {}",
            r.energy,
            r.newton_steps,
            r.t1_count(),
            r.force_residual,
            r.area_residual,
            r.energy / net.bubbles.len() as f64
        ),
        Err(e) => println!("error {e}"),
    }
}
