//! x_stop's calibration interval as bands (traces) and bars (robustness).

use recovol_inverse::design::DesignResult;

use crate::plots::{self};

/// x_stop's 95 % intervals at the nominal payload as error bars at the stop of the
/// displacement panel: the linearised one, and the Monte Carlo check's when the two disagree.
pub(super) fn interval_bands(d: &DesignResult, t_stop: Option<f64>) -> Vec<plots::YBand> {
    let (Some(i), Some(t)) = (&d.x_stop_interval, t_stop) else {
        return Vec::new();
    };
    let pct = 100.0 * i.level;
    let mut out = vec![plots::YBand {
        t,
        lo: i.interval_m[0],
        hi: i.interval_m[1],
        label: format!(
            "{pct:.0} % interval of x_stop (calibration, {}): {:.3} to {:.3} m",
            method_words(i),
            i.interval_m[0],
            i.interval_m[1]
        ),
        color: plots::INTERVAL,
    }];
    if let (true, Some(mc)) = (
        i.linearisation_poor,
        i.monte_carlo.as_ref().and_then(|m| m.interval_m),
    ) {
        out.push(plots::YBand {
            t,
            lo: mc[0],
            hi: mc[1],
            label: format!(
                "{pct:.0} %, Monte Carlo (the linearisation is poor): {:.3} to {:.3} m",
                mc[0], mc[1]
            ),
            color: plots::INTERVAL_MC,
        });
    }
    out
}

/// How x_stop's reported interval was computed, in words.
fn method_words(i: &recovol_inverse::uncertainty::interval::StopInterval) -> &'static str {
    match i.profile {
        Some(_) => "profile likelihood",
        None => "linearised",
    }
}

/// The tornado's rows for x_stop's intervals about `x0`, mm.
pub(super) fn interval_bars(d: &DesignResult, x0: f64) -> Vec<plots::IntervalBar> {
    let Some(i) = &d.x_stop_interval else {
        return Vec::new();
    };
    let mm = |x: f64| (x - x0) * 1e3;
    let mut out = vec![plots::IntervalBar {
        label: format!(
            "calibration, {:.0} % ({})",
            100.0 * i.level,
            method_words(i)
        ),
        lo: mm(i.interval_m[0]),
        hi: mm(i.interval_m[1]),
        color: plots::INTERVAL,
    }];
    if i.profile.is_some() {
        out.push(plots::IntervalBar {
            label: format!("calibration, {:.0} % (linearised)", 100.0 * i.level),
            lo: mm(i.linearised_m[0]),
            hi: mm(i.linearised_m[1]),
            color: plots::INTERVAL,
        });
    }
    if let Some(mc) = i.monte_carlo.as_ref().and_then(|m| m.interval_m) {
        out.push(plots::IntervalBar {
            label: format!("calibration, {:.0} % (Monte Carlo)", 100.0 * i.level),
            lo: mm(mc[0]),
            hi: mm(mc[1]),
            color: plots::INTERVAL_MC,
        });
    }
    out
}
