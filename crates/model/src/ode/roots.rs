//! Bracketing root finder for event location: Anderson–Björck (a regula falsi whose retained
//! end is down-weighted, superlinear like the secant method), with a bisection safeguard.

/// Most evaluations of g per located event (bisection alone needs ~64 for any f64 bracket).
const MAX_ITER: usize = 200;

/// Locate a sign change of `g` in `[a, b]` with `g(a) = ga < 0 <= gb = g(b)`.
///
/// Returns a time `t` in `(a, b]` with `g(t) >= 0` whose bracket partner `t'` (with
/// `g(t') < 0`) lies within `tol` of it, or an exact zero of `g`. `tol` is in units of t; it is
/// raised to a few ulps of `b` when smaller, so the result is converged to about machine
/// precision and moves smoothly with `g` (it never snaps to `b`).
pub(crate) fn find_crossing(
    mut g: impl FnMut(f64) -> f64,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
    tol: f64,
) -> f64 {
    debug_assert!(a < b && ga < 0.0 && gb >= 0.0);
    let tol = tol.max(4.0 * f64::EPSILON * a.abs().max(b.abs()));
    // Which end was replaced last (-1: a, +1: b, 0: none yet), and the width two steps ago
    // for the bisection safeguard.
    let mut side = 0i8;
    let mut width_before = [b - a; 2];
    for it in 0..MAX_ITER {
        if gb == 0.0 || b - a <= tol {
            break;
        }
        let width = b - a;
        // Force a bisection when two steps shrank the bracket by less than half.
        let bisect = it >= 2 && width > 0.5 * width_before[0];
        width_before = [width_before[1], width];
        let mut c = if bisect {
            0.5 * (a + b)
        } else {
            // Regula falsi point; gb - ga > 0 by the invariant.
            b - gb * (width / (gb - ga))
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
            if !(c > a && c < b) {
                break; // a and b are adjacent floats
            }
        }
        let gc = g(c);
        if gc >= 0.0 {
            if side == 1 {
                // b replaced twice running: down-weight the retained a (Anderson–Björck).
                let m = 1.0 - gc / gb;
                ga *= if m > 0.0 { m } else { 0.5 };
            }
            b = c;
            gb = gc;
            side = 1;
        } else if gc < 0.0 {
            if side == -1 {
                let m = 1.0 - gc / ga;
                gb *= if m > 0.0 { m } else { 0.5 };
            }
            a = c;
            ga = gc;
            side = -1;
        } else {
            // NaN: no sign information, bisect from here on by treating it as a miss.
            a = c;
            side = 0;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_smooth_roots_to_machine_precision() {
        let mut n = 0;
        let r = find_crossing(
            |t| {
                n += 1;
                t * t - 2.0
            },
            0.0,
            -2.0,
            2.0,
            2.0,
            1e-12,
        );
        assert!((r - 2f64.sqrt()).abs() <= 4.0 * f64::EPSILON * 2.0, "{r}");
        assert!(r * r - 2.0 >= 0.0);
        assert!(n < 20, "{n} evaluations");

        // A flat-ish function (cubic through its root) and an exponential.
        let r = find_crossing(|t| (t - 0.3).powi(3), 0.0, -0.027, 1.0, 0.343, 0.0);
        assert!((r - 0.3).abs() < 1e-5, "{r}"); // a triple root is only located to cbrt(eps)
        let r = find_crossing(|t| t.exp() - 1e3, 0.0, -999.0, 10.0, 10f64.exp() - 1e3, 0.0);
        assert!((r - 1e3f64.ln()).abs() < 1e-14, "{r}");
    }

    #[test]
    fn exact_end_and_step_function() {
        // g(b) = 0 exactly: b is returned at once.
        assert_eq!(find_crossing(|t| t - 1.0, 0.0, -1.0, 1.0, 0.0, 1e-12), 1.0);
        // A jump at 0.25 (no continuous root): the bracket still closes on it.
        let r = find_crossing(
            |t| if t < 0.25 { -1.0 } else { 1.0 },
            0.0,
            -1.0,
            1.0,
            1.0,
            1e-12,
        );
        assert!(r >= 0.25 && r - 0.25 <= 1e-12, "{r}");
    }
}
