use foamflow::generate::*;
use foamflow::solver::assemble::Evaluation;
use foamflow::solver::dofs::{DofMap, Pin};
use foamflow::solver::kkt::KktPattern;
fn main() {
    let net = honeycomb(4, 4, 1e-3, 1.0);
    let dofs = DofMap::new(&net, Pin { x: true, y: true });
    let mut ev = Evaluation::new();
    let p = vec![0.0; net.bubbles.len()];
    ev.evaluate(&net, &dofs, &p);
    let n = dofs.n;
    let mut k = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (&(r, c), &v) in ev.entries.iter().zip(&ev.values) {
        k[(r, c)] += v;
        if r != c {
            k[(c, r)] += v;
        }
    }
    let eig = nalgebra::SymmetricEigen::new(k.clone());
    let pos = eig.eigenvalues.iter().filter(|&&x| x > 1e-9).count();
    let neg = eig.eigenvalues.iter().filter(|&&x| x < -1e-9).count();
    println!("n {n} primal {} dense inertia +{pos} -{neg} zero {}", dofs.n_primal, n - pos - neg);
    let mut pat = KktPattern::new(n, dofs.n_primal, &ev.entries).unwrap();
    let f = pat.factorise(&ev.values, 0.0, 1e-13).unwrap();
    println!("wrong {} zero {:?}", f.wrong_pivots, f.zero_pivot);
}
