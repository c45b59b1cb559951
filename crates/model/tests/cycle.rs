//! The cycle against balances, limits and fixed points (docs/model.md "The cycle").

use recovol_model::cycle::{simulate_cycle, steady_state, Carried, SteadyOptions};
use recovol_model::{Params, SimOptions};

fn reference_config() -> Params {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    recovol_model::config::load(&path, &[]).expect("reference config loads")
}

#[test]
fn explore() {
    let p = reference_config();
    let c = simulate_cycle(&p, &Carried::configured(&p), &SimOptions::default()).unwrap();
    println!("{:#?}", c.result);
    println!("{:#?}", c.end);
    for depth in [0, 1, 2, 3, 4] {
        let t = std::time::Instant::now();
        let s = steady_state(
            &p,
            &SimOptions::default(),
            &SteadyOptions {
                depth,
                ..Default::default()
            },
            None,
        );
        let dt = t.elapsed();
        match s {
            Ok(s) => println!("depth {depth}: {} cycles, residual {:e}, {:?}, precharge {} Pa T {} K, x_stop {:?} savings {:?} air {:?}", s.cycles, s.residual, dt, s.start.p_a_pa, s.steady.result.precharge_temperature_k, s.steady.result.x_stop_m, s.steady.result.savings, s.steady.result.air),
            Err(e) => println!("depth {depth}: {e}"),
        }
    }
}
