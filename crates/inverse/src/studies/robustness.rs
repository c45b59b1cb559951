//! Robustness: x_stop with a design's settings when the plant differs from the config, one
//! factor at a time: the payload range (or +/-10 %), +/-20 % dry and viscous friction and
//! +/-10 % flow coefficients. Each perturbed plant is judged as the design was
//! ([`crate::judge::judge`]): under the cycle its own periodic steady cycle (warm-started from
//! the design's steady state; the fixed point does not depend on the start), so x_stop is that
//! cycle's, with its precharge, cycle time and air; under `--stroke-only` one stroke from the
//! configured state. A perturbation that carries the stop out of the design's tolerance band,
//! stops the table nowhere or (cycle) leaves a return that does not get home is flagged and
//! listed in `warnings`.

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::cycle::CycleOutcome;
use recovol_model::params::Orifice;
use recovol_model::{Outcome, Params};

use crate::design::{DesignResult, Payload, StopCoordinates};
use crate::judge::{judge, Judge};

/// x_stop under the chosen settings when the plant differs from the config.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Robustness {
    /// What each perturbation is judged by (the design's judgement).
    pub judged_by: Judge,
    /// The design's x_stop at the nominal payload (under the cycle: its steady cycle's), m.
    pub x_stop_nominal_m: Option<f64>,
    pub target_x_m: f64,
    pub tolerance_m: f64,
    pub factors: Vec<Factor>,
    /// x_stop at each payload point of the design result (a range only).
    pub payload: Vec<PayloadStop>,
    /// One line per perturbation that moves x_stop out of target +/- tolerance (or stops the
    /// table nowhere); empty when the design holds its tolerance under every one.
    pub warnings: Vec<String>,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct PayloadStop {
    pub mass_kg: f64,
    pub x_stop_m: f64,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Factor {
    /// What varies (`machine.dry_friction`, ...).
    pub name: String,
    pub label: String,
    /// e.g. "-20 %", "+20 %".
    pub low_label: String,
    pub high_label: String,
    pub low: Perturbed,
    pub high: Perturbed,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Perturbed {
    /// The perturbed value (of the first key it changes), SI.
    pub value: f64,
    pub outcome: Option<Outcome>,
    pub x_stop_m: Option<f64>,
    pub t_stop_s: Option<f64>,
    pub peak_deceleration_m_s2: Option<f64>,
    pub holds: Option<bool>,
    pub error: Option<String>,
    /// The stop lies outside target +/- tolerance, or there is none.
    pub beyond_tolerance: bool,
    /// Cycle only (null under `--stroke-only`): the perturbed plant's steady cycle: its
    /// outcome (`no_return`: the return does not get home), cycles to the steady state,
    /// precharge, cycle time, return impact velocity and air per cycle.
    pub cycle_outcome: Option<CycleOutcome>,
    pub cycles: Option<usize>,
    pub steady_precharge_pa: Option<f64>,
    pub cycle_time_s: Option<f64>,
    pub return_impact_velocity_m_s: Option<f64>,
    pub air_per_cycle_kg: Option<f64>,
}

/// Changes a plant by a factor (or, for the payload, -1/+1 for its low/high end) and returns
/// the new value of the first key it changes.
type Change = Box<dyn Fn(&mut Params, f64) -> f64 + Sync>;

/// One factor: (name, label, relative change or NaN for the payload ends, change).
type Spec = (String, String, f64, Change);

/// The perturbations of one design.
#[derive(Clone, Debug)]
pub struct RobustnessStudy<'a> {
    at_design: &'a Params,
    design: &'a DesignResult,
    payload: Payload,
}

impl<'a> RobustnessStudy<'a> {
    /// `at_design`: the plant with the design's settings at the nominal payload.
    pub fn new(at_design: &'a Params, design: &'a DesignResult, payload: Payload) -> Self {
        RobustnessStudy {
            at_design,
            design,
            payload,
        }
    }

    /// Simulate both ends of every factor, in parallel.
    pub fn run(&self) -> Robustness {
        let specs = self.specs();
        let jobs: Vec<(usize, bool)> = (0..specs.len())
            .flat_map(|i| [(i, false), (i, true)])
            .collect();
        let results: Vec<Perturbed> = jobs
            .par_iter()
            .map(|&(i, high)| {
                let (_, _, rel, change) = &specs[i];
                let arg = match (rel.is_nan(), high) {
                    (true, false) => -1.0,
                    (true, true) => 1.0,
                    (false, false) => 1.0 - rel,
                    (false, true) => 1.0 + rel,
                };
                let mut p = self.at_design.clone();
                let value = change(&mut p, arg);
                self.perturbed(&p, value)
            })
            .collect();
        let factors = self.factors(&specs, results);
        let warnings = factors.iter().flat_map(|f| self.warnings(f)).collect();
        Robustness {
            judged_by: self.design.judged_by,
            x_stop_nominal_m: self.design.simulate.x_stop_m,
            target_x_m: self.design.target_x_m,
            tolerance_m: self.design.tolerance_m,
            factors,
            payload: self.payload_stops(),
            warnings,
        }
    }

    fn payload_ends(&self) -> (f64, f64, String) {
        match self.payload {
            Payload::Range { lo, hi } => (
                lo,
                hi,
                format!("payload {lo} kg .. {hi} kg (the design range)"),
            ),
            Payload::Single(m) => (
                0.9 * m,
                1.1 * m,
                "payload +/-10 % (no range given)".to_string(),
            ),
        }
    }

    fn specs(&self) -> Vec<Spec> {
        let (mass_lo, mass_hi, mass_label) = self.payload_ends();
        let mut specs: Vec<Spec> = vec![
            (
                "machine.mass".into(),
                mass_label,
                f64::NAN,
                Box::new(move |p, s| {
                    p.machine.mass_kg = if s < 0.0 { mass_lo } else { mass_hi };
                    p.machine.mass_kg
                }),
            ),
            (
                "machine.dry_friction".into(),
                "dry friction P0 +/-20 %".into(),
                0.2,
                Box::new(|p, f| {
                    p.machine.dry_friction_n *= f;
                    p.machine.dry_friction_n
                }),
            ),
            (
                "machine.viscous_friction".into(),
                "viscous friction k_v +/-20 %".into(),
                0.2,
                Box::new(|p, f| {
                    p.machine.viscous_friction_n_s_m *= f;
                    p.machine.viscous_friction_n_s_m
                }),
            ),
            line_spec(
                "lines.supply",
                "line 1 (supply) flow coefficient +/-10 %",
                |l| vec![&mut l.supply],
            ),
        ];
        if self.at_design.lines.recovery == self.at_design.lines.exhaust {
            specs.push(line_spec(
                "lines.exhaust+lines.recovery",
                "rod-side port (lines 2 and 3) flow coefficient +/-10 %",
                |l| vec![&mut l.exhaust, &mut l.recovery],
            ));
        } else {
            specs.push(line_spec(
                "lines.exhaust",
                "line 2 (exhaust) flow coefficient +/-10 %",
                |l| vec![&mut l.exhaust],
            ));
            specs.push(line_spec(
                "lines.recovery",
                "line 3 (recovery) flow coefficient +/-10 %",
                |l| vec![&mut l.recovery],
            ));
        }
        specs.push(line_spec(
            "lines.*",
            "all flow coefficients together +/-10 %",
            |l| vec![&mut l.supply, &mut l.exhaust, &mut l.recovery],
        ));
        specs
    }

    fn factors(&self, specs: &[Spec], results: Vec<Perturbed>) -> Vec<Factor> {
        let (mass_lo, mass_hi, _) = self.payload_ends();
        let mut it = results.into_iter();
        specs
            .iter()
            .map_while(|(name, label, rel, _)| {
                // `results` holds two entries per spec, low then high.
                let (low, high) = (it.next()?, it.next()?);
                let (low_label, high_label) = if rel.is_nan() {
                    (format!("{mass_lo:.2} kg"), format!("{mass_hi:.2} kg"))
                } else {
                    (
                        format!("-{:.0} %", rel * 100.0),
                        format!("+{:.0} %", rel * 100.0),
                    )
                };
                Some(Factor {
                    name: name.clone(),
                    label: label.clone(),
                    low_label,
                    high_label,
                    low,
                    high,
                })
            })
            .collect()
    }

    fn perturbed(&self, p: &Params, value: f64) -> Perturbed {
        let (target, tol) = (self.design.target_x_m, self.design.tolerance_m);
        let beyond = |x: Option<f64>| x.is_none_or(|x| (x - target).abs() > tol);
        let warm = self.design.steady.as_ref().map(|s| s.start);
        match judge(p, self.design.judged_by, warm.as_ref()) {
            Ok(point) => {
                let s = &point.stroke;
                let c = point.cycle.as_ref();
                Perturbed {
                    value,
                    outcome: Some(s.outcome),
                    x_stop_m: s.x_stop_m,
                    t_stop_s: s.t_stop_s,
                    peak_deceleration_m_s2: Some(s.peak_deceleration_m_s2),
                    holds: s.holds,
                    error: None,
                    beyond_tolerance: beyond(s.x_stop_m),
                    cycle_outcome: c.map(|c| c.result.outcome),
                    cycles: c.map(|c| c.cycles),
                    steady_precharge_pa: c.map(|c| c.start.p_a_pa),
                    cycle_time_s: c.and_then(|c| c.result.cycle_time_s),
                    return_impact_velocity_m_s: c.and_then(|c| c.result.return_impact_velocity_m_s),
                    air_per_cycle_kg: c
                        .filter(|c| c.result.outcome == CycleOutcome::Stopped)
                        .map(|c| c.result.air.total_kg),
                }
            }
            Err(e) => Perturbed {
                value,
                outcome: None,
                x_stop_m: None,
                t_stop_s: None,
                peak_deceleration_m_s2: None,
                holds: None,
                error: Some(e.to_string()),
                beyond_tolerance: true,
                cycle_outcome: None,
                cycles: None,
                steady_precharge_pa: None,
                cycle_time_s: None,
                return_impact_velocity_m_s: None,
                air_per_cycle_kg: None,
            },
        }
    }

    /// A line for each end of `f` whose stop leaves the tolerance band, and (cycle) each
    /// whose return does not get home.
    fn warnings(&self, f: &Factor) -> Vec<String> {
        let (target, tol) = (self.design.target_x_m, self.design.tolerance_m);
        let mut out = Vec::new();
        for (end, p) in [(&f.low_label, &f.low), (&f.high_label, &f.high)] {
            if p.beyond_tolerance {
                out.push(match p.x_stop_m {
                    Some(x) => format!(
                        "{} at {end}: x_stop {x:.4} m is {:.1} mm from the target {target:.4} m, \
                         beyond the tolerance of +/-{:.1} mm",
                        f.label,
                        (x - target) * 1e3,
                        tol * 1e3
                    ),
                    None => format!(
                        "{} at {end}: the table does not stop ({}), so x_stop is outside the \
                         tolerance of +/-{:.1} mm",
                        f.label,
                        p.error.as_deref().unwrap_or("it runs to the stroke end"),
                        tol * 1e3
                    ),
                });
            }
            if p.cycle_outcome == Some(CycleOutcome::NoReturn) {
                out.push(format!(
                    "{} at {end}: the return does not get home (no_return): the machine cannot \
                     cycle",
                    f.label
                ));
            }
        }
        out
    }

    fn payload_stops(&self) -> Vec<PayloadStop> {
        match &self.design.x_stop_m {
            StopCoordinates::Each(xs) => self
                .design
                .payloads_kg
                .iter()
                .zip(xs)
                .map(|(&m, &x)| PayloadStop {
                    mass_kg: m,
                    x_stop_m: x,
                })
                .collect(),
            StopCoordinates::One(_) => Vec::new(),
        }
    }
}

/// A factor scaling the flow capacity of some lines; the value reported is the first's.
fn line_spec(
    name: &str,
    label: &str,
    lines: fn(&mut recovol_model::params::Lines) -> Vec<&mut Orifice>,
) -> Spec {
    (
        name.into(),
        label.into(),
        0.1,
        Box::new(move |p, f| {
            let mut ls = lines(&mut p.lines);
            for o in ls.iter_mut() {
                scale_line(o, f);
            }
            ls.first().map_or(f64::NAN, |o| line_capacity(o))
        }),
    )
}

/// Scale the flow capacity of a line: mu (at most 1) or the sonic conductance.
fn scale_line(o: &mut Orifice, f: f64) {
    match o {
        Orifice::MuF {
            flow_coefficient, ..
        } => *flow_coefficient = (*flow_coefficient * f).min(1.0),
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa,
            ..
        } => *sonic_conductance_m3_s_pa *= f,
    }
}

fn line_capacity(o: &Orifice) -> f64 {
    match *o {
        Orifice::MuF {
            flow_coefficient, ..
        } => flow_coefficient,
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa,
            ..
        } => sonic_conductance_m3_s_pa,
    }
}
