//! Write a fixture as an Evolver datafile: `cargo run --example evolver_dump -- [torus] [k]`.
use foamflow::evolver::{datafile_with, fixtures, ExportOptions};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let torus = args.iter().any(|a| a == "torus");
    let k = args.iter().filter_map(|a| a.parse().ok()).next().unwrap_or(1);
    let net = fixtures::brick_foam(3, 2, 1.0, 0.8, torus, 1.0, 0.1, 3);
    print!("{}", datafile_with(&net, &ExportOptions { segments: k }));
    eprintln!("energy {:.15} areas {:?}", net.energy(), (0..net.bubbles.len()).map(|b| net.area(b)).collect::<Vec<_>>());
}
