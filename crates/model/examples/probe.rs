use recovol_model::{simulate, SimOptions};
fn main() {
    let mut p = recovol_model::testing::reference_params();
    p.solver.rtol = 1e-6;
    let t = std::time::Instant::now();
    let n = 5000;
    let mut acc = 0.0;
    for _ in 0..n { acc += simulate(&p, &SimOptions::default()).unwrap().result.x_stop_m.unwrap(); }
    println!("{:?} per stroke {}", t.elapsed() / n, acc);
}
