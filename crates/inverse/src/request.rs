//! Requests: what a user asks of `optimize`, `report`, `map` and `calibrate`, as plain typed
//! values, and their one conversion into the library's values (`Optimizer`, `Judge`,
//! `DesignProblem`, `MapStudy`, `CalibrationOptions`).
//!
//! The CLI's flags (clap) and the service's JSON `args` both parse into these, so a flag means
//! the same in both and is refused with the same words (the pattern of ripgrep's `HiArgs`,
//! crates/core/flags/hiargs.rs: low-level arguments in, one conversion to what runs). The
//! defaults here are the CLI's `--help` defaults and the service's for an absent argument.

use recovol_model::Params;

use crate::calibration::CalibrationOptions;
use crate::design::{DesignProblem, Optimizer, Payload};
use crate::judge::Judge;
use crate::studies::map::MapStudy;
use crate::studies::GridAxis;
use crate::uncertainty::interval::IntervalOptions;
use crate::InverseError;

/// What designs (or map points) are judged by: one stroke with `stroke_only`, else the
/// periodic steady cycle.
pub fn judge(stroke_only: bool) -> Judge {
    if stroke_only {
        Judge::Stroke
    } else {
        Judge::Cycle
    }
}

/// A target stop coordinate as given (machine coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetX {
    pub m: f64,
    /// Given as a bare number, read as metres: a number beyond the stroke may have meant mm.
    pub bare: bool,
}

/// What chooses a design (`optimize`, `report`): the CLI's `DesignArgs`, the service's
/// `target_x`, `payload`, `grid`, `starts`, `stroke_only` and `confidence`.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignRequest {
    /// Default: the config's design.target_x.
    pub target_x: Option<TargetX>,
    /// Default: the config's machine.mass.
    pub payload: Option<Payload>,
    /// Points per axis of the coarse grid that seeds Nelder-Mead.
    pub grid: usize,
    /// Nelder-Mead starts from the best grid points.
    pub starts: usize,
    pub stroke_only: bool,
    /// The probability of stopping within the tolerance every design must reach.
    pub confidence: Option<f64>,
}

impl DesignRequest {
    /// `--grid` when not given.
    pub const DEFAULT_GRID: usize = 6;
    /// `--starts` when not given.
    pub const DEFAULT_STARTS: usize = 3;

    /// What designs are judged by.
    pub fn judge(&self) -> Judge {
        judge(self.stroke_only)
    }

    /// The payload, or the config's machine.mass.
    pub fn payload(&self, params: &Params) -> Payload {
        self.payload
            .unwrap_or(Payload::Single(params.machine.mass_kg))
    }

    /// The target in metres, when given.
    pub fn target_x_m(&self) -> Option<f64> {
        self.target_x.map(|x| x.m)
    }

    /// The optimiser: the grid, the starts, x_stop's interval options and the confidence.
    pub fn optimizer(&self, interval: IntervalOptions) -> Result<Optimizer, InverseError> {
        let o = Optimizer::default()
            .with_grid(self.grid)?
            .with_starts(self.starts)?
            .with_interval(Some(interval));
        match self.confidence {
            Some(p) => o.with_confidence(p),
            None => Ok(o),
        }
    }

    /// The problem of `params` (with its `[design]`): the payload, the judge and the target.
    pub fn problem(&self, params: &Params) -> Result<DesignProblem, InverseError> {
        self.targeted(self.untargeted(params)?)
    }

    /// The problem of `params` with the payload and the judge, at the config's target.
    pub fn untargeted(&self, params: &Params) -> Result<DesignProblem, InverseError> {
        Ok(DesignProblem::new(params.clone(), self.payload(params))?.with_judge(self.judge()))
    }

    /// `problem` at the target, when one is given.
    pub fn targeted(&self, problem: DesignProblem) -> Result<DesignProblem, InverseError> {
        match self.target_x {
            Some(x) => problem.with_target(x.m),
            None => Ok(problem),
        }
    }

    /// A bare target beyond the stroke of `problem` that reads as millimetres within it: the
    /// hint ("did you mean 400 mm? ...").
    pub fn millimetre_hint(&self, problem: &DesignProblem) -> Option<String> {
        let x = self.target_x.filter(|x| x.bare)?;
        problem.millimetre_hint(x.m)
    }
}

/// The design map (`map`): the two axes, the switch mode, the judge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapRequest {
    pub precharge: GridAxis,
    pub volume: GridAxis,
    /// Solve the switching point at each point for the target (default: design.target_x).
    pub solve_switch: bool,
    /// The target of `solve_switch`, m.
    pub target_x_m: Option<f64>,
    pub stroke_only: bool,
}

impl MapRequest {
    /// What the points are judged by.
    pub fn judge(&self) -> Judge {
        judge(self.stroke_only)
    }

    /// The study over `params`, checked (the judge against the config, the switch's target).
    pub fn study(&self, params: Params) -> Result<MapStudy, InverseError> {
        let study = MapStudy::new(params, self.precharge, self.volume).with_judge(self.judge())?;
        if self.solve_switch {
            study.with_solved_switch(self.target_x_m)
        } else {
            Ok(study)
        }
    }
}

/// A calibration's solver settings (`calibrate`): the starts and the significance level.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrateRequest {
    pub starts: usize,
    pub alpha: f64,
}

impl CalibrateRequest {
    /// `--starts` when not given.
    pub const DEFAULT_STARTS: usize = 4;
    /// `--alpha` when not given.
    pub const DEFAULT_ALPHA: f64 = 0.05;

    /// The calibration options: these, the rest the library's defaults.
    pub fn options(&self) -> CalibrationOptions {
        CalibrationOptions {
            starts: self.starts,
            alpha: self.alpha,
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stroke_only_judges_by_one_stroke() {
        assert_eq!(judge(true), Judge::Stroke);
        assert_eq!(judge(false), Judge::Cycle);
    }

    #[test]
    fn calibrate_defaults_are_the_library_defaults() {
        let r = CalibrateRequest {
            starts: CalibrateRequest::DEFAULT_STARTS,
            alpha: CalibrateRequest::DEFAULT_ALPHA,
        };
        let (o, d) = (r.options(), CalibrationOptions::default());
        assert_eq!((o.starts, o.alpha), (d.starts, d.alpha));
    }

    #[test]
    fn a_bad_grid_is_refused_with_the_optimisers_words() {
        let r = DesignRequest {
            target_x: None,
            payload: None,
            grid: 1,
            starts: DesignRequest::DEFAULT_STARTS,
            stroke_only: false,
            confidence: None,
        };
        let e = r.optimizer(IntervalOptions::default()).unwrap_err();
        assert!(e.to_string().contains("2 to 100 points per axis"), "{e}");
    }
}
