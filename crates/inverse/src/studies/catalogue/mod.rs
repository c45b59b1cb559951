//! A catalogue of plausible machines for the nightly regression (`recovol catalogue
//! generate`): N commented TOML configs, each a pneumatic axis of a standard ISO size with a
//! design target that a design can reach, drawn from a seeded generator.
//!
//! * Sizes: ISO 6432 round cylinders (bores 16, 20, 25 mm) and ISO 15552 profile cylinders
//!   (32 to 100 mm), each with its standard rod ([`SIZES`]), port thread and standard strokes
//!   (the preferred strokes of ISO 6432 and ISO 4393, the long end of each size's list: a
//!   brake needs travel to brake on).
//! * Every other value comes from a rule of thumb with a seeded draw within the range the rule
//!   names (the mass from a load ratio at the supply pressure, the dry friction from the seals'
//!   circumference and the guide, the lines' ISO 6358 sonic conductance from the port size, the
//!   dead volumes from the end caps and the tubes): the comment above each value in the file
//!   says which, with the numbers.
//! * The target is the machine's own: a reference design (a volume between the design bounds,
//!   a switching point at a drawn fraction of the stroke) is simulated to its periodic steady
//!   cycle, and its stop, rounded to 1 mm, is `design.target_x`; the limits are that design's
//!   stroke time, peak deceleration and cycle time with a drawn margin, so the reference
//!   design is a feasible point of the design problem. The reference design is the file's
//!   `[recovery]`, so `recovol cycle FILE` shows it.
//! * Determinism: SplitMix64 ([`SplitMix64`]; G. Steele, D. Lea, C. Flood, "Fast splittable
//!   pseudorandom number generators", OOPSLA 2014), one stream per machine derived from the
//!   seed and the machine's number, so machine k of a seed is the same in a catalogue of any
//!   size (a catalogue of 200 is the first 200 of one of 1000). Draws are rounded to 2 or 3
//!   significant digits before anything uses them, and the text is what is simulated (it is
//!   parsed back first), so the same seed gives the same bytes.
//! * A drawn machine whose reference design cannot be made to stop inside the stroke, get home
//!   and settle (the supply cannot move it, it runs into the stroke end whatever the switch,
//!   the return stalls, its cycle has no steady state) is drawn again from the next stream of
//!   its number; the file says how many draws it took. About one draw in ten is: in 200
//!   machines of seed 2, 14 cycles that did not settle within 200 cycles (mostly 16-20 mm bores
//!   on short strokes with a dwell at the stop) and 7 that ran too far.

mod text;

use text::{design_text, plant_text};

use rayon::prelude::*;
use serde::Serialize;

use recovol_model::config;
use recovol_model::cycle::CycleOutcome;
use recovol_model::units::STANDARD_GRAVITY;
use recovol_model::{Outcome, Params};

use crate::error::InverseError;
use crate::judge::{judge, Judge, Point};
use crate::numerics::rng::SplitMix64;

/// The most machines one catalogue holds.
pub const MAX_COUNT: usize = 100_000;
/// `format` of the index (`catalogue.json`).
pub const INDEX_FORMAT: &str = "recovol-catalogue/1";
/// The index's file name in the catalogue folder.
pub const INDEX_FILE: &str = "catalogue.json";
/// Draws of one machine before the generator gives up (a bug: the ranges are meant to give a
/// usable machine nearly every time).
const MAX_DRAWS: u64 = 50;

/// A port thread and what it takes: the tube, the line's ISO 6358 sonic conductance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Port {
    pub thread: &'static str,
    /// Polyurethane tube for this port: outside and inside diameter, mm.
    pub tube_od_mm: f64,
    pub tube_id_mm: f64,
    /// Sonic conductance C of the whole line (valve, tube, push-in fittings), dm3/(s bar):
    /// the range drawn from.
    pub c_lo: f64,
    pub c_hi: f64,
    /// The fittings' volume (a push-in fitting at the valve and one at the cylinder), cm3.
    pub fittings_cm3: f64,
}

const M5: Port = Port {
    thread: "M5",
    tube_od_mm: 4.0,
    tube_id_mm: 2.6,
    c_lo: 0.25,
    c_hi: 0.5,
    fittings_cm3: 0.5,
};
const G1_8: Port = Port {
    thread: "G1/8",
    tube_od_mm: 6.0,
    tube_id_mm: 4.0,
    c_lo: 0.6,
    c_hi: 1.5,
    fittings_cm3: 1.0,
};
const G1_4: Port = Port {
    thread: "G1/4",
    tube_od_mm: 8.0,
    tube_id_mm: 5.7,
    c_lo: 1.2,
    c_hi: 2.8,
    fittings_cm3: 2.0,
};
const G3_8: Port = Port {
    thread: "G3/8",
    tube_od_mm: 10.0,
    tube_id_mm: 7.0,
    c_lo: 2.5,
    c_hi: 5.0,
    fittings_cm3: 4.0,
};
const G1_2: Port = Port {
    thread: "G1/2",
    tube_od_mm: 12.0,
    tube_id_mm: 8.0,
    c_lo: 4.5,
    c_hi: 8.0,
    fittings_cm3: 6.0,
};

/// One ISO cylinder size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Size {
    /// "ISO 6432" or "ISO 15552".
    pub series: &'static str,
    pub bore_mm: u32,
    /// The standard's rod diameter for the bore.
    pub rod_mm: u32,
    pub port: Port,
    /// The standard strokes drawn from, mm.
    pub strokes_mm: &'static [u32],
}

/// ISO 6432 (round cylinders, 8-25 mm) and ISO 15552 (profile cylinders, 32-320 mm): the
/// sizes from 16 to 100 mm, their rods and ports. Strokes: the preferred strokes (ISO 6432's
/// list, ISO 4393's for ISO 15552) from where a brake has room to work to the longest a
/// handling axis of the size commonly has.
pub const SIZES: [Size; 9] = [
    Size {
        series: "ISO 6432",
        bore_mm: 16,
        rod_mm: 6,
        port: M5,
        strokes_mm: &[100, 125, 160, 200, 250],
    },
    Size {
        series: "ISO 6432",
        bore_mm: 20,
        rod_mm: 8,
        port: G1_8,
        strokes_mm: &[100, 125, 160, 200, 250, 320],
    },
    Size {
        series: "ISO 6432",
        bore_mm: 25,
        rod_mm: 10,
        port: G1_8,
        strokes_mm: &[125, 160, 200, 250, 320, 400],
    },
    Size {
        series: "ISO 15552",
        bore_mm: 32,
        rod_mm: 12,
        port: G1_8,
        strokes_mm: &[160, 200, 250, 320, 400, 500],
    },
    Size {
        series: "ISO 15552",
        bore_mm: 40,
        rod_mm: 16,
        port: G1_4,
        strokes_mm: &[200, 250, 320, 400, 500, 630],
    },
    Size {
        series: "ISO 15552",
        bore_mm: 50,
        rod_mm: 20,
        port: G1_4,
        strokes_mm: &[250, 320, 400, 500, 630, 800],
    },
    Size {
        series: "ISO 15552",
        bore_mm: 63,
        rod_mm: 20,
        port: G3_8,
        strokes_mm: &[250, 320, 400, 500, 630, 800],
    },
    Size {
        series: "ISO 15552",
        bore_mm: 80,
        rod_mm: 25,
        port: G3_8,
        strokes_mm: &[320, 400, 500, 630, 800, 1000],
    },
    Size {
        series: "ISO 15552",
        bore_mm: 100,
        rod_mm: 25,
        port: G1_2,
        strokes_mm: &[320, 400, 500, 630, 800, 1000],
    },
];

/// How a machine is guided: its friction coefficient range.
struct Guide {
    what: &'static str,
    mu_lo: f64,
    mu_hi: f64,
}

const GUIDES: [Guide; 3] = [
    Guide {
        what: "a profile rail with recirculating balls",
        mu_lo: 0.005,
        mu_hi: 0.01,
    },
    Guide {
        what: "track rollers",
        mu_lo: 0.01,
        mu_hi: 0.03,
    },
    Guide {
        what: "plain (sliding) bushings",
        mu_lo: 0.04,
        mu_hi: 0.08,
    },
];

// The ranges of the rules of thumb (each value's comment in the file repeats its range).
/// Supply pressure, bar gauge, in 0.5 bar steps.
const SUPPLY_BARG: (f64, f64) = (4.0, 8.0);
/// Load ratio r = m g / F (F the thrust at the supply pressure, gauge) of a horizontal axis.
const LOAD_RATIO: (f64, f64) = (0.15, 0.75);
/// Seal friction per mm of bore circumference (piston and rod seals, lubricated), N/mm.
const SEAL_N_PER_MM: (f64, f64) = (0.10, 0.20);
/// Viscous friction as seconds per metre times the dry friction.
const VISCOUS_S_PER_M: (f64, f64) = (0.5, 1.5);
/// Critical pressure ratio b of the supply line.
const CRITICAL_RATIO: (f64, f64) = (0.20, 0.40);
/// The exhaust line's C as a fraction of the supply line's (a silencer on the valve's exhaust).
const EXHAUST_C_FRACTION: (f64, f64) = (0.75, 0.95);
/// Dead length of the end cap and cushion, mm of bore.
const CAP_MM: (f64, f64) = (3.0, 8.0);
/// Tube from the valve to each port, m.
const TUBE_M: (f64, f64) = (0.3, 3.0);
/// Where the reference design switches, as a fraction of the stroke.
const SWITCH_FRACTION: (f64, f64) = (0.15, 0.40);
/// The design's volume bounds as fractions of the rod side's swept volume F_R s: the lower a
/// fitting-sized volume, the upper drawn from the range.
const VOLUME_LO_FRACTION: f64 = 0.03;
const VOLUME_HI_FRACTION: (f64, f64) = (1.0, 2.0);
/// Margins of the limits over the reference design's figures (factors).
const STROKE_TIME_MARGIN: (f64, f64) = (1.15, 1.5);
const DECELERATION_MARGIN: (f64, f64) = (1.2, 2.0);
const CYCLE_TIME_MARGIN: (f64, f64) = (1.1, 1.4);
/// The share of machines whose volume is precharged from the supply (the rest recover it).
const SUPPLY_PRECHARGE_SHARE: f64 = 0.25;
const DWELL_STOP_S: [f64; 4] = [0.0, 0.1, 0.2, 0.3];
const DWELL_HOME_S: [f64; 4] = [0.2, 0.3, 0.5, 1.0];
const TOLERANCE_MM: [f64; 4] = [1.0, 1.5, 2.0, 3.0];
/// The cylinders' rating, bar gauge (ISO 6432 and ISO 15552: 10 bar).
const RATED_BARG: f64 = 10.0;

const AMBIENT_PA: f64 = 101_325.0;

/// `x` rounded to `digits` significant digits (decimal, exactly as printed).
fn round_sig(x: f64, digits: usize) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{:.*e}", digits.max(1) - 1, x).parse().unwrap_or(x)
}

/// `x` rounded up to `digits` significant digits.
fn ceil_sig(x: f64, digits: usize) -> f64 {
    let r = round_sig(x, digits);
    if r >= x {
        return r;
    }
    let step = 10f64.powi(x.abs().log10().floor() as i32 + 1 - digits as i32);
    round_sig(r + step, digits)
}

/// `x` rounded to a multiple of `step` (a decimal step such as 0.5 or 0.001), as printed.
fn round_to(x: f64, step: f64) -> f64 {
    let n = (x / step).round();
    round_sig(n * step, 12)
}

/// A number as the file writes it (shortest form of an already rounded value).
fn num(x: f64) -> String {
    format!("{x}")
}

/// A value with its unit, quoted for TOML.
fn q(x: f64, unit: &str) -> String {
    format!("\"{} {unit}\"", num(x))
}

/// Everything drawn for one machine (SI unless the name says otherwise), already rounded as
/// the file writes it.
#[derive(Clone, Debug)]
struct Draft {
    index: u64,
    seed: u64,
    draws: u64,
    size: Size,
    stroke_mm: f64,
    supply_barg: f64,
    load_ratio: f64,
    mass_kg: f64,
    seal_n_per_mm: f64,
    guide: usize,
    mu: f64,
    dry_n: f64,
    viscous_s_per_m: f64,
    viscous_n_s_m: f64,
    c_supply: f64,
    b_supply: f64,
    exhaust_fraction: f64,
    c_exhaust: f64,
    b_exhaust: f64,
    cap_work_mm: f64,
    cap_exhaust_mm: f64,
    tube_work_m: f64,
    tube_exhaust_m: f64,
    dead_work_cm3: f64,
    dead_exhaust_cm3: f64,
    supply_precharge: bool,
    precharge_kpa: f64,
    dwell_stop_s: f64,
    /// The dwell at home drawn, and the rod side's filling time that bounds it from below.
    dwell_home_drawn_s: f64,
    fill_time_s: f64,
    dwell_home_s: f64,
    tolerance_mm: f64,
    volume_lo_cm3: f64,
    volume_hi_fraction: f64,
    volume_hi_cm3: f64,
    switch_lo_mm: f64,
    switch_hi_mm: f64,
    switch_fraction: f64,
    /// The reference design (after any adjustment).
    ref_volume_cm3: f64,
    ref_switch_mm: f64,
    adjustments: Vec<&'static str>,
    stroke_time_margin: f64,
    deceleration_margin: f64,
    cycle_time_margin: f64,
}

impl Draft {
    fn bore_m(&self) -> f64 {
        f64::from(self.size.bore_mm) * 1e-3
    }
    fn piston_area_m2(&self) -> f64 {
        std::f64::consts::PI * self.bore_m().powi(2) / 4.0
    }
    fn annulus_area_m2(&self) -> f64 {
        let d = f64::from(self.size.rod_mm) * 1e-3;
        self.piston_area_m2() - std::f64::consts::PI * d * d / 4.0
    }
    fn thrust_n(&self) -> f64 {
        self.supply_barg * 1e5 * self.piston_area_m2()
    }
    fn swept_exhaust_cm3(&self) -> f64 {
        self.annulus_area_m2() * self.stroke_mm * 1e-3 * 1e6
    }
    /// The rod side at home, m3: the annulus over the stroke and the dead volume.
    fn rod_side_at_home_m3(&self) -> f64 {
        self.annulus_area_m2() * self.stroke_mm * 1e-3 + self.dead_exhaust_cm3 * 1e-6
    }
    /// The time the exhaust line, choked, takes to fill the rod side at home from the ambient
    /// to the supply pressure (isothermal): (1 - p_B / p_M) V_E / (C p0), p0 = 100 kPa (ISO
    /// 8778, the reference of C), s.
    fn fill_time(&self) -> f64 {
        let p_m = AMBIENT_PA + self.supply_barg * 1e5;
        (1.0 - AMBIENT_PA / p_m) * self.rod_side_at_home_m3() / (self.c_exhaust * 1e-8 * 1e5)
    }
    fn tube_cm3_per_m(&self) -> f64 {
        std::f64::consts::PI * (self.size.port.tube_id_mm * 1e-3).powi(2) / 4.0 * 1e6
    }
}

/// Draw a machine's plant and design bounds from `rng`.
fn draw(rng: &mut SplitMix64, seed: u64, index: u64, draws: u64) -> Draft {
    let size = *rng.pick(&SIZES);
    let stroke_mm = f64::from(*rng.pick(size.strokes_mm));
    let steps = ((SUPPLY_BARG.1 - SUPPLY_BARG.0) / 0.5).round() as usize + 1;
    let supply_barg = SUPPLY_BARG.0 + 0.5 * rng.below(steps) as f64;
    let mut d = Draft {
        index,
        seed,
        draws,
        size,
        stroke_mm,
        supply_barg,
        load_ratio: 0.0,
        mass_kg: 0.0,
        seal_n_per_mm: 0.0,
        guide: 0,
        mu: 0.0,
        dry_n: 0.0,
        viscous_s_per_m: 0.0,
        viscous_n_s_m: 0.0,
        c_supply: 0.0,
        b_supply: 0.0,
        exhaust_fraction: 0.0,
        c_exhaust: 0.0,
        b_exhaust: 0.0,
        cap_work_mm: 0.0,
        cap_exhaust_mm: 0.0,
        tube_work_m: 0.0,
        tube_exhaust_m: 0.0,
        dead_work_cm3: 0.0,
        dead_exhaust_cm3: 0.0,
        supply_precharge: false,
        precharge_kpa: 0.0,
        dwell_stop_s: 0.0,
        dwell_home_drawn_s: 0.0,
        fill_time_s: 0.0,
        dwell_home_s: 0.0,
        tolerance_mm: 0.0,
        volume_lo_cm3: 0.0,
        volume_hi_fraction: 0.0,
        volume_hi_cm3: 0.0,
        switch_lo_mm: 0.0,
        switch_hi_mm: 0.0,
        switch_fraction: 0.0,
        ref_volume_cm3: 0.0,
        ref_switch_mm: 0.0,
        adjustments: Vec::new(),
        stroke_time_margin: 0.0,
        deceleration_margin: 0.0,
        cycle_time_margin: 0.0,
    };
    d.load_ratio = round_sig(rng.uniform(LOAD_RATIO.0, LOAD_RATIO.1), 2);
    d.mass_kg = round_sig(d.load_ratio * d.thrust_n() / STANDARD_GRAVITY, 2);
    d.seal_n_per_mm = round_sig(rng.uniform(SEAL_N_PER_MM.0, SEAL_N_PER_MM.1), 2);
    d.guide = rng.below(GUIDES.len());
    let g = &GUIDES[d.guide];
    d.mu = round_sig(rng.uniform(g.mu_lo, g.mu_hi), 2);
    let seal_n = d.seal_n_per_mm * std::f64::consts::PI * f64::from(size.bore_mm);
    d.dry_n = round_sig(seal_n + d.mu * d.mass_kg * STANDARD_GRAVITY, 2);
    d.viscous_s_per_m = round_sig(rng.uniform(VISCOUS_S_PER_M.0, VISCOUS_S_PER_M.1), 2);
    d.viscous_n_s_m = round_sig(d.viscous_s_per_m * d.dry_n, 2);
    d.c_supply = round_sig(rng.uniform(size.port.c_lo, size.port.c_hi), 2);
    d.b_supply = round_to(rng.uniform(CRITICAL_RATIO.0, CRITICAL_RATIO.1), 0.01);
    d.exhaust_fraction = round_to(
        rng.uniform(EXHAUST_C_FRACTION.0, EXHAUST_C_FRACTION.1),
        0.01,
    );
    d.c_exhaust = round_sig(d.c_supply * d.exhaust_fraction, 2);
    d.b_exhaust = round_to(d.b_supply - rng.uniform(0.0, 0.05), 0.01);
    d.cap_work_mm = round_sig(rng.uniform(CAP_MM.0, CAP_MM.1), 2);
    d.cap_exhaust_mm = round_sig(rng.uniform(CAP_MM.0, CAP_MM.1), 2);
    d.tube_work_m = round_sig(rng.uniform(TUBE_M.0, TUBE_M.1), 2);
    // The rod side's tube runs beside the piston side's: within 10 % of its length.
    d.tube_exhaust_m = round_sig(d.tube_work_m * rng.uniform(0.9, 1.1), 2);
    let cap = |mm: f64, area: f64| mm * 1e-3 * area * 1e6;
    d.dead_work_cm3 = round_sig(
        cap(d.cap_work_mm, d.piston_area_m2())
            + d.tube_work_m * d.tube_cm3_per_m()
            + size.port.fittings_cm3,
        2,
    );
    d.dead_exhaust_cm3 = round_sig(
        cap(d.cap_exhaust_mm, d.annulus_area_m2())
            + d.tube_exhaust_m * d.tube_cm3_per_m()
            + size.port.fittings_cm3,
        2,
    );
    d.supply_precharge = rng.unit() < SUPPLY_PRECHARGE_SHARE;
    let supply_kpa = (AMBIENT_PA + d.supply_barg * 1e5) * 1e-3;
    d.precharge_kpa = if d.supply_precharge {
        round_to(0.5 * (AMBIENT_PA * 1e-3 + supply_kpa), 10.0)
    } else {
        200.0
    };
    d.dwell_stop_s = *rng.pick(&DWELL_STOP_S);
    d.dwell_home_drawn_s = *rng.pick(&DWELL_HOME_S);
    // A shorter dwell starts the next stroke before the rod side has filled: the cycle then
    // alternates between two states and has no steady one (found on machine 6 of seed 7: an
    // 80 mm x 1000 mm cylinder with 0.2 s at home; tests/catalogue/).
    d.fill_time_s = round_sig(d.fill_time(), 3);
    d.dwell_home_s = d
        .dwell_home_drawn_s
        .max(round_to((d.fill_time_s * 10.0).ceil() * 0.1, 0.1));
    d.tolerance_mm = *rng.pick(&TOLERANCE_MM);
    let swept = d.swept_exhaust_cm3();
    d.volume_lo_cm3 = round_sig((VOLUME_LO_FRACTION * swept).max(2.0), 2);
    d.volume_hi_fraction = round_sig(rng.uniform(VOLUME_HI_FRACTION.0, VOLUME_HI_FRACTION.1), 2);
    d.volume_hi_cm3 = round_sig(d.volume_hi_fraction * swept, 2);
    d.switch_lo_mm = round_sig((0.02 * stroke_mm).max(5.0), 2);
    d.switch_hi_mm = round_sig(0.6 * stroke_mm, 2);
    d.switch_fraction = round_sig(rng.uniform(SWITCH_FRACTION.0, SWITCH_FRACTION.1), 2);
    d.ref_volume_cm3 = round_sig((d.volume_lo_cm3 * d.volume_hi_cm3).sqrt(), 2);
    d.ref_switch_mm = round_sig(d.switch_fraction * stroke_mm, 2);
    d.stroke_time_margin = round_sig(rng.uniform(STROKE_TIME_MARGIN.0, STROKE_TIME_MARGIN.1), 2);
    d.deceleration_margin = round_sig(rng.uniform(DECELERATION_MARGIN.0, DECELERATION_MARGIN.1), 2);
    d.cycle_time_margin = round_sig(rng.uniform(CYCLE_TIME_MARGIN.0, CYCLE_TIME_MARGIN.1), 2);
    d
}

/// The reference design's steady cycle, as the generator uses it.
#[derive(Clone, Debug)]
struct Reference {
    x_stop_m: f64,
    stroke_time_s: f64,
    peak_deceleration_m_s2: f64,
    cycle_time_s: f64,
    cycles: usize,
    savings: f64,
}

/// What the reference design did.
enum Verdict {
    Usable(Reference),
    /// Ran past (or too close to) the stroke end: switch earlier or brake stiffer.
    TooFar,
    /// The brake's peak pressure too near the rating: a softer brake.
    TooStiff,
    /// The machine cannot run this cycle: draw another.
    Unusable,
}

fn verdict(params: &Params, point: &Point) -> Verdict {
    let Some(c) = &point.cycle else {
        return Verdict::Unusable;
    };
    let stroke = params.cylinder.stroke_m;
    match (point.stroke.outcome, c.result.outcome) {
        (Outcome::EndOfStroke, _) | (_, CycleOutcome::EndOfStroke) => return Verdict::TooFar,
        (Outcome::Stopped, CycleOutcome::Stopped) => {}
        _ => return Verdict::Unusable,
    }
    let (Some(x), Some(t), Some(ct), Some(sav)) = (
        point.stroke.x_stop_m,
        point.stroke.t_stop_s,
        c.result.cycle_time_s,
        c.result.savings,
    ) else {
        return Verdict::Unusable;
    };
    if x > 0.95 * stroke {
        return Verdict::TooFar;
    }
    if point.stroke.peak_pressure_exhaust_pa > 0.9 * params.cylinder.rated_pressure_pa {
        return Verdict::TooStiff;
    }
    Verdict::Usable(Reference {
        x_stop_m: x,
        stroke_time_s: t,
        peak_deceleration_m_s2: point.stroke.peak_deceleration_m_s2,
        cycle_time_s: ct,
        cycles: c.cycles,
        savings: sav,
    })
}

/// Simulate the draft's reference design, adjusting it (earlier switch, smaller or larger
/// volume) until it stops inside the stroke below the rating; None when the machine cannot run
/// the cycle at all.
fn reference(d: &mut Draft) -> Result<Option<Reference>, InverseError> {
    for _ in 0..8 {
        let params = config::parse_str(&plant_text(d), &[])?;
        let point = match judge(&params, Judge::Cycle, None) {
            Ok(p) => p,
            // The run itself failed (no steady state, a step budget): not a usable machine,
            // unless the user interrupted.
            Err(_) if recovol_model::cancel::requested() => {
                return Err(InverseError::BadInput("interrupted".into()))
            }
            Err(_) => return Ok(None),
        };
        match verdict(&params, &point) {
            Verdict::Usable(r) => return Ok(Some(r)),
            Verdict::Unusable => return Ok(None),
            Verdict::TooFar => {
                let earlier = round_sig(0.6 * d.ref_switch_mm, 2);
                if earlier >= 1.5 * d.switch_lo_mm {
                    d.ref_switch_mm = earlier;
                    d.adjustments.push(
                        "0.6 times that switch, the previous stopping past 95 % of the stroke",
                    );
                } else if d.ref_volume_cm3 > 1.5 * d.volume_lo_cm3 {
                    d.ref_volume_cm3 = round_sig(0.5 * d.ref_volume_cm3, 2);
                    d.adjustments
                        .push("half the volume, the previous stopping past 95 % of the stroke");
                } else {
                    return Ok(None);
                }
            }
            Verdict::TooStiff => {
                if 2.0 * d.ref_volume_cm3 <= d.volume_hi_cm3 {
                    d.ref_volume_cm3 = round_sig(2.0 * d.ref_volume_cm3, 2);
                    d.adjustments
                        .push("twice the volume, the previous peaking above 90 % of the rating");
                } else {
                    return Ok(None);
                }
            }
        }
    }
    Ok(None)
}

/// The limits a machine is given (SI but the deceleration, in g as written).
#[derive(Clone, Copy, Debug)]
struct Limits {
    stroke_time_s: f64,
    peak_deceleration_g: f64,
    cycle_time_s: f64,
}

/// One machine of the index (`catalogue.json`): its main figures, SI.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub file: String,
    /// 1-based number of the machine in its seed's stream.
    pub machine: u64,
    /// How many draws it took (1 unless earlier draws could not run the cycle).
    pub draws: u64,
    pub series: &'static str,
    pub bore_m: f64,
    pub rod_m: f64,
    pub stroke_m: f64,
    pub port: &'static str,
    pub mass_kg: f64,
    /// Absolute.
    pub supply_pressure_pa: f64,
    pub dry_friction_n: f64,
    pub viscous_friction_n_s_m: f64,
    /// The supply line's ISO 6358 C, m3/(s Pa), and b.
    pub sonic_conductance_m3_s_pa: f64,
    pub critical_ratio: f64,
    /// `recovered` or `supply`.
    pub precharge_source: &'static str,
    pub target_x_m: f64,
    pub tolerance_m: f64,
    pub stroke_time_limit_s: f64,
    pub peak_deceleration_limit_m_s2: f64,
    pub cycle_time_limit_s: f64,
    /// The reference design the target was taken from, and its steady cycle.
    pub reference_volume_m3: f64,
    pub reference_switch_at_m: f64,
    pub reference_x_stop_m: f64,
    pub reference_stroke_time_s: f64,
    pub reference_savings: f64,
}

/// One generated machine: its file name, its config text and its summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Machine {
    pub file: String,
    pub text: String,
    pub summary: Summary,
}

/// The index of a catalogue.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Index {
    pub format: &'static str,
    pub seed: u64,
    pub count: usize,
    pub machines: Vec<Summary>,
}

/// The file name of machine `index` (1-based) in a catalogue of `count`: `machine-0001.toml`,
/// with more digits from 10 000 machines on, so that names sort in order.
pub fn file_name(index: u64, count: usize) -> String {
    let width = count.to_string().len().max(4);
    format!("machine-{index:0width$}.toml")
}

/// Machine `index` (1-based) of catalogue `seed`, in a catalogue of `count` (which only sets
/// the file name's width).
pub fn machine(seed: u64, index: u64, count: usize) -> Result<Machine, InverseError> {
    for draw_no in 0..MAX_DRAWS {
        let mut rng = SplitMix64::machine_stream(seed, index, draw_no);
        let mut d = draw(&mut rng, seed, index, draw_no + 1);
        let Some(r) = reference(&mut d)? else {
            continue;
        };
        let (design, limits) = design_text(&d, &r);
        let text = plant_text(&d) + &design;
        // The whole file validates (the generator's promise; a failure here is a bug).
        let params = config::parse_str(&text, &[])?;
        let file = file_name(index, count);
        let summary = Summary {
            file: file.clone(),
            machine: index,
            draws: d.draws,
            series: d.size.series,
            bore_m: params.cylinder.bore_m,
            rod_m: params.cylinder.rod_m,
            stroke_m: params.cylinder.stroke_m,
            port: d.size.port.thread,
            mass_kg: params.machine.mass_kg,
            supply_pressure_pa: params.supply.pressure_pa,
            dry_friction_n: params.machine.dry_friction_n,
            viscous_friction_n_s_m: params.machine.viscous_friction_n_s_m,
            sonic_conductance_m3_s_pa: round_sig(d.c_supply * 1e-8, 3),
            critical_ratio: d.b_supply,
            precharge_source: if d.supply_precharge {
                "supply"
            } else {
                "recovered"
            },
            target_x_m: params.design.as_ref().map_or(f64::NAN, |x| x.target_x_m),
            tolerance_m: d.tolerance_mm * 1e-3,
            stroke_time_limit_s: limits.stroke_time_s,
            peak_deceleration_limit_m_s2: limits.peak_deceleration_g * STANDARD_GRAVITY,
            cycle_time_limit_s: limits.cycle_time_s,
            reference_volume_m3: params.recovery.volume_m3,
            reference_switch_at_m: params.recovery.switch_at_m,
            reference_x_stop_m: r.x_stop_m,
            reference_stroke_time_s: r.stroke_time_s,
            reference_savings: r.savings,
        };
        return Ok(Machine {
            file,
            text,
            summary,
        });
    }
    Err(InverseError::BadInput(format!(
        "machine {index} of seed {seed}: no usable machine in {MAX_DRAWS} draws (a bug of the \
         generator's ranges)"
    )))
}

/// Machines 1..=count of catalogue `seed`, in parallel (each its own stream: the same whatever
/// the thread count), in order.
pub fn generate(count: usize, seed: u64) -> Result<Vec<Machine>, InverseError> {
    if !(1..=MAX_COUNT).contains(&count) {
        return Err(InverseError::BadInput(format!(
            "--count {count}: a catalogue holds 1 to {MAX_COUNT} machines"
        )));
    }
    (1..=count as u64)
        .into_par_iter()
        .map(|i| machine(seed, i, count))
        .collect()
}

/// The index of `machines`.
pub fn index(seed: u64, machines: &[Machine]) -> Index {
    Index {
        format: INDEX_FORMAT,
        seed,
        count: machines.len(),
        machines: machines.iter().map(|m| m.summary.clone()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_is_decimal() {
        assert_eq!(round_sig(1276.4, 2), 1300.0);
        assert_eq!(num(round_sig(0.1 + 0.2, 2)), "0.3");
        assert_eq!(ceil_sig(0.512, 2), 0.52);
        assert_eq!(ceil_sig(0.51, 2), 0.51);
        assert_eq!(ceil_sig(9.96, 2), 10.0);
        assert_eq!(round_to(0.287, 0.01), 0.29);
    }

    #[test]
    fn file_names_sort_in_order() {
        assert_eq!(file_name(7, 200), "machine-0007.toml");
        assert_eq!(file_name(7, 12_000), "machine-00007.toml");
        assert_eq!(file_name(12_000, 12_000), "machine-12000.toml");
    }
}
