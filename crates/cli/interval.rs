//! x_stop's interval from the calibration in the text outputs of `simulate`, `cycle` and
//! `optimize`: beside the stop, and below the table how it was computed and checked.

use std::path::Path;

use crate::InputError;
use recovol_inverse::uncertainty::interval::{CalibrationData, IntervalOptions, StopInterval};
use recovol_model::units::{display_unit, sig, Dim};
use recovol_model::Params;

/// x_stop's interval options of a run of `params`; with `--data`, the calibration's data for
/// the profile likelihood, refused (exit 2) unless they are the file `[calibration.fit]`
/// records.
pub fn options(data: Option<&Path>, params: &Params) -> anyhow::Result<IntervalOptions> {
    let Some(path) = data else {
        return Ok(IntervalOptions::default());
    };
    let input = |e: &dyn std::fmt::Display| {
        anyhow::Error::new(InputError(anyhow::anyhow!(
            "--data {}: {e}",
            path.display()
        )))
    };
    let bytes = std::fs::read(path).map_err(|e| input(&e))?;
    let data = CalibrationData::of_fit(params, &bytes).map_err(|e| input(&e))?;
    Ok(IntervalOptions::default().with_data(Some(data)))
}

/// `396.1-403.9 mm` (`-12.0 to 30.5 mm` across 0): both ends in one unit, to the decimals
/// `digits` significant digits give the larger.
pub fn range(lo: f64, hi: f64, digits: usize) -> String {
    let scale = lo.abs().max(hi.abs());
    let (unit, factor) = display_unit(scale, Dim::Length);
    let mag = if scale > 0.0 {
        (scale / factor).log10().floor() as i32
    } else {
        0
    };
    let d = (digits as i32 - 1 - mag).max(0) as usize;
    let sep = if lo < 0.0 { " to " } else { "-" };
    format!("{:.d$}{sep}{:.d$} {unit}", lo / factor, hi / factor)
}

/// `(95 %: 396.1-403.9 mm)`, for beside the stop.
pub fn beside(i: &StopInterval, digits: usize) -> String {
    format!(
        "({:.0} %: {})",
        100.0 * i.level,
        range(i.interval_m[0], i.interval_m[1], digits)
    )
}

/// The lines below a table: the interval, how it was computed, its Monte Carlo check and the
/// notes.
pub fn lines(i: &StopInterval, digits: usize) -> String {
    let linear = format!(
        "{} fitted keys, sigma {}, t = {} for {} dof",
        i.keys.len(),
        range_one(i.sigma_m),
        sig(i.t, 4),
        i.dof
    );
    let how = match &i.profile {
        Some(_) => format!(
            "profile likelihood on the calibration's data; linearised: {}, {linear}",
            range(i.linearised_m[0], i.linearised_m[1], digits)
        ),
        None => format!("linearised: {linear}"),
    };
    let mut out = format!(
        "{:.0} % interval of the stop from [calibration.fit]: {} ({how})\n",
        100.0 * i.level,
        range(i.interval_m[0], i.interval_m[1], digits),
    );
    if let (Some(mc), Some(a)) = (&i.monte_carlo, &i.agreement) {
        if let Some([lo, hi]) = mc.interval_m {
            out.push_str(&format!(
                "  Monte Carlo check ({} draws; {:.1} % of the draws physically possible): {}: \
                 {}\n",
                mc.samples,
                100.0 * a.accepted,
                range(lo, hi, digits),
                if a.agrees {
                    "agrees"
                } else {
                    "the linearisation is POOR"
                }
            ));
        }
    }
    for n in &i.notes {
        out.push_str(&format!("  note: {n}\n"));
    }
    out
}

/// One length with 4 significant digits.
fn range_one(x: f64) -> String {
    recovol_model::units::readable_as(x, x, Dim::Length, 4)
}
