//! Write a fixture as an Evolver datafile:
//! `cargo run --example evolver_dump -- [torus] [k] [nx ny]` (brick foam, jitter 0.15).
// The integration tests' fixtures (not part of the library's API).
#[allow(dead_code)]
#[path = "../tests/common/fixtures.rs"]
mod fixtures;

use foamflow::evolver::{ExportOptions, datafile_with};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let torus = args.iter().any(|a| a == "torus");
    let nums: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let k = nums.first().copied().unwrap_or(1);
    let (nx, ny) = (nums.get(1).copied().unwrap_or(6), nums.get(2).copied().unwrap_or(5));
    let net = fixtures::brick_foam_with_defects(nx, ny, 1.0, 0.866, torus, 1.0, 0.15, 3, &[(1, 1), (3, 4)]);
    print!("{}", datafile_with(&net, &ExportOptions { segments: k, ..Default::default() }));
    eprintln!("energy {:.15}", net.energy());
}
