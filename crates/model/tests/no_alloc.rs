//! The integrator's hot path does not allocate: a counting global allocator (this test binary
//! only) sees no allocation on the integrating thread during `Solver::solve`, however many steps,
//! nor during a whole `simulate` of the reference stroke without a trajectory.

use std::alloc::{GlobalAlloc, Layout, System as SysAlloc};
use std::cell::Cell;

use nalgebra::{Matrix2, Vector2};
use recovol_model::ode::{Events, Method, Problem, Settings, Solver, Stats, System, MAX_EVENTS};
use recovol_model::testing::reference_params;
use recovol_model::{simulate, MethodChoice, Outcome, SimOptions};

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { SysAlloc.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { SysAlloc.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { SysAlloc.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

/// x'' = -x.
struct Oscillator;

impl System<2> for Oscillator {
    fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(y[1], -y[0])
    }
    fn jacobian(&self, _t: f64, _y: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::new(0.0, 1.0, -1.0, 0.0)
    }
}

/// x crossing a level far beyond reach (so it never fires but is evaluated every step), and
/// the time reaching `t_stop` (fires once, exercising the root finder and dense output).
struct Ev {
    t_stop: f64,
}

impl Events<2> for Ev {
    fn count(&self) -> usize {
        2
    }
    fn eval(&self, t: f64, y: &Vector2<f64>, g: &mut [f64; MAX_EVENTS]) {
        g[0] = y[0] - 10.0;
        g[1] = t - self.t_stop;
    }
}

#[test]
fn ode_integrate_does_not_allocate() {
    // The counter works.
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before);
    drop(v);

    let settings = Settings::new(1e-10, 1e-12, 1_000_000, f64::INFINITY).unwrap();
    for method in [Method::Dopri5, Method::Rodas4] {
        for t_end in [10.0, 1000.0] {
            let ev = Ev {
                t_stop: 0.9 * t_end,
            };
            let mut stats = Stats::default();
            let mut observed = 0usize;
            let before = allocations();
            let problem = Problem::new(&Oscillator, 0.0, Vector2::new(1.0, 0.0), t_end)
                .unwrap()
                .with_events(&ev);
            let seg = Solver::new(method, settings)
                .unwrap()
                .solve(&problem, &mut stats, |_, _| observed += 1)
                .unwrap();
            let during = allocations() - before;
            assert_eq!(seg.event, Some(1));
            assert!(stats.steps > 100, "{stats:?}");
            assert_eq!(
                during, 0,
                "{method:?} to t = {t_end}: {during} allocations in {} steps",
                stats.steps
            );
            // The error path does not allocate either.
            let tight = Settings::new(1e-10, 1e-12, 50, f64::INFINITY).unwrap();
            let before = allocations();
            let e = Solver::new(method, tight)
                .unwrap()
                .solve(&problem, &mut stats, |_, _| {});
            assert!(e.is_err());
            assert_eq!(allocations() - before, 0);
        }
    }
}

/// A whole stroke of the reference plant (all its segments: stick, drive, brake; events,
/// restarts, the observer that tracks the peaks) allocates nothing when no trajectory is
/// recorded: the count is the same, zero, whether the stroke takes ~100 steps (the default
/// method choice at rtol 1e-6) or twenty times as many (DOPRI5 through the stiff brake), with
/// the 8-state plant or the 14-state one that carries the balances. Counted
/// around the whole `simulate` call, which is sound because nothing outside the integration
/// allocates either: an allocation anywhere in the call would show.
#[test]
fn simulate_reference_stroke_does_not_allocate() {
    let mut runs = vec![];
    for (method, balances) in [
        (MethodChoice::Auto, false),
        (MethodChoice::Auto, true),
        (MethodChoice::Rodas4, false),
        (MethodChoice::Dopri5, false),
    ] {
        let opts = SimOptions {
            method,
            balances,
            ..Default::default()
        };
        for rtol in [1e-6, 1e-10] {
            let mut p = reference_params();
            p.solver.rtol = rtol;
            // A first call may initialise lazy statics (logging call sites); not counted.
            simulate(&p, &opts).unwrap();
            let before = allocations();
            let s = simulate(&p, &opts).unwrap();
            let during = allocations() - before;
            assert_eq!(s.result.outcome, Outcome::Stopped);
            assert!(s.trajectory.is_empty());
            runs.push((method, rtol, s.diagnostics.stats.steps, during));
        }
    }
    let steps = |r: &(MethodChoice, f64, usize, usize)| r.2;
    let fewest = runs.iter().map(steps).min().unwrap();
    let most = runs.iter().map(steps).max().unwrap();
    assert!(
        most > 10 * fewest,
        "the runs must span very different step counts: {runs:?}"
    );
    for (method, rtol, steps, during) in runs {
        assert_eq!(
            during, 0,
            "{method:?} at rtol {rtol:e}: {during} allocations in a stroke of {steps} steps"
        );
    }
}
