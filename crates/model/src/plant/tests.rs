//! The plant's right-hand side against its Jacobian, and the core plant against the full.

use super::*;
use crate::params::Params;

pub(crate) fn sample_state<const N: usize>(pl: &Plant<N>, p: &Params) -> State<N> {
    let mut z = pl.initial_state(p);
    z[X] = 0.13;
    z[V] = 0.8;
    z[PW] = 4.1e5;
    z[MW] *= 2.3;
    z[PE] = 2.2e5;
    z[ME] *= 1.4;
    z[PA] = 2.05e5;
    z[MA] *= 0.8;
    z
}

/// The analytic Jacobian agrees with central differences in every mode, at both sizes.
#[test]
fn jacobian_matches_finite_differences() {
    jacobian_check::<CORE>();
    jacobian_check::<FULL>();
}

/// The core plant is the full one without its quadratures: same core derivatives and
/// Jacobian, to the last bit.
#[test]
fn core_is_the_full_plant_without_quadratures() {
    let p = crate::testing::reference_params();
    let (full, core) = (Plant::<FULL>::new(&p), Plant::<CORE>::new(&p));
    let z = sample_state(&full, &p);
    let zc = State::<CORE>::from_fn(|i, _| z[i]);
    for phase in [
        Phase::Drive,
        Phase::Brake,
        Phase::Recovered,
        Phase::Supplied,
    ] {
        for motion in [Motion::Stick, Motion::Forward, Motion::Backward] {
            let (mf, mc) = (
                Mode {
                    plant: &full,
                    phase,
                    motion,
                    eq8: None,
                    events: [None; MAX_EVENTS],
                },
                Mode {
                    plant: &core,
                    phase,
                    motion,
                    eq8: None,
                    events: [None; MAX_EVENTS],
                },
            );
            let (yf, yc) = (full.rescale(&z), core.rescale(&zc));
            let (jf, jc) = (mf.jacobian(0.0, &yf), mc.jacobian(0.0, &yc));
            let (ff, fc) = (mf.rhs(0.0, &yf), mc.rhs(0.0, &yc));
            for r in 0..CORE {
                assert_eq!(
                    ff[r].to_bits(),
                    fc[r].to_bits(),
                    "f[{r}] {phase:?} {motion:?}"
                );
                for c in 0..CORE {
                    assert_eq!(jf[(r, c)].to_bits(), jc[(r, c)].to_bits(), "J[{r},{c}]");
                }
            }
        }
    }
}

fn jacobian_check<const N: usize>() {
    let mut p = crate::testing::reference_params();
    for (heat, seal) in [(false, 0.0), (true, 0.0), (false, 0.07), (true, 0.07)] {
        p.machine.seal_friction = seal;
        p.heat = heat.then_some(crate::params::Heat {
            coefficient_w_m2_k: 30.0,
            wall_temperature_k: 300.0,
        });
        let pl = Plant::<N>::new(&p);
        let z = sample_state(&pl, &p);
        let eq8 = Eq8 {
            c: 1e-3,
            p_e_sp: 2e5,
            t_e_sp: 300.0,
            p_a_sp: 3e5,
            t_a_sp: 293.0,
        };
        let y = pl.rescale(&z);
        if let Err(e) = check_every_mode(&pl, &y, eq8) {
            panic!("{e} heat={heat} seal={seal}");
        }
    }
}

/// The analytic Jacobian (scaled, as the integrator sees it) against central differences of
/// the right-hand side at the scaled state `y`, in every phase and friction mode, with and
/// without eq 8. `Err` names the first entry that disagrees.
fn check_every_mode<const N: usize>(pl: &Plant<N>, y: &State<N>, eq8: Eq8) -> Result<(), String> {
    for phase in [
        Phase::Drive,
        Phase::Brake,
        Phase::Recovered,
        Phase::Supplied,
    ] {
        for motion in [Motion::Stick, Motion::Forward, Motion::Backward] {
            for e8 in [None, Some(eq8)] {
                let m = Mode {
                    plant: pl,
                    phase,
                    motion,
                    eq8: e8,
                    events: [None; MAX_EVENTS],
                };
                let ja = m.jacobian(0.0, y);
                for c in 0..N {
                    let h = 1e-6 * y[c].abs().max(1e-3);
                    let (mut yp, mut ym) = (*y, *y);
                    yp[c] += h;
                    ym[c] -= h;
                    let col = (m.rhs(0.0, &yp) - m.rhs(0.0, &ym)) / (2.0 * h);
                    for r in 0..N {
                        let err = (ja[(r, c)] - col[r]).abs();
                        let tol = 1e-5 * (col[r].abs().max(ja[(r, c)].abs())) + 1e-6;
                        if err > tol || err.is_nan() {
                            return Err(format!(
                                "J[{r},{c}] {phase:?} {motion:?} eq8={}: analytic {} vs fd {}",
                                e8.is_some(),
                                ja[(r, c)],
                                col[r]
                            ));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// A random physical state: x inside the stroke, v either way, each chamber's pressure
/// between 0.5 and 9 bar and its temperature between 200 and 450 K (its mass from those).
fn random_state<const N: usize>(pl: &Plant<N>, u: &[f64; 8]) -> State<N> {
    let mut z = State::<N>::zeros();
    let lerp = |u: f64, lo: f64, hi: f64| lo + u * (hi - lo);
    z[X] = lerp(u[0], 0.01, 0.99) * pl.stroke_m;
    z[V] = lerp(u[1], -2.0, 2.0);
    let r = pl.gas_constant_j_kg_k;
    let vols = [pl.vol_w(z[X]), pl.vol_e(z[X]), pl.volume_a_m3];
    for (i, (p, m)) in [(PW, MW), (PE, ME), (PA, MA)].into_iter().enumerate() {
        z[p] = lerp(u[2 + 2 * i], 0.5e5, 9e5);
        z[m] = z[p] * vols[i] / (r * lerp(u[3 + 2 * i], 200.0, 450.0));
    }
    // The quadratures feed nothing back: any value will do.
    for i in CORE..N {
        z[i] = 0.1 * i as f64;
    }
    z
}

/// Many random states (seeded), at both sizes, with and without heat and seal friction.
fn random_jacobian_check<const N: usize>(seed: u64) {
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed, TestRunner};
    let config = Config {
        cases: 128,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    let strategy = (
        proptest::array::uniform8(0.0..1.0f64),
        any::<bool>(),
        0.0..0.2f64,
        proptest::array::uniform3(0.0..1.0f64),
    );
    let result = runner.run(&strategy, |(u, heat, seal, e)| {
        let mut p = crate::testing::reference_params();
        p.machine.seal_friction = seal;
        p.heat = heat.then_some(crate::params::Heat {
            coefficient_w_m2_k: 30.0,
            wall_temperature_k: 300.0,
        });
        let pl = Plant::<N>::new(&p);
        let z = random_state(&pl, &u);
        let eq8 = Eq8 {
            c: (0.5 + e[0]) * 1e-3,
            p_e_sp: 1e5 + 5e5 * e[1],
            t_e_sp: 300.0,
            p_a_sp: 1e5 + 5e5 * e[2],
            t_a_sp: 293.0,
        };
        check_every_mode(&pl, &pl.rescale(&z), eq8).map_err(TestCaseError::fail)
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// The analytic Jacobian agrees with central differences at many random states, in every
/// phase and friction mode, at both sizes.
#[test]
fn jacobian_matches_finite_differences_at_random_states() {
    random_jacobian_check::<CORE>(20);
    random_jacobian_check::<FULL>(21);
}
