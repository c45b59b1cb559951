//! Numeric access by key (`get_si`, `set_si`) and [`Params::validate`], the one place where
//! ranges are checked: each key's own range from the key table, then the checks across keys.

use crate::params::{Bounds, Params, PrechargeSource};
use crate::units::{self, format_value, Dim};

use super::keys::{key_dim, keys, param, spec_of, unknown_param, Kind, Part, Spec};
use super::overrides::quote_segment;
use super::{ConfigError, OutOfRange};

pub(crate) fn out_of_range(key: &str, value: f64, allowed: String, advice: &str) -> ConfigError {
    let dim = key_dim(key).unwrap_or(Dim::Dimensionless);
    ConfigError::OutOfRange(Box::new(OutOfRange {
        key: key.to_string(),
        written: None,
        location: String::new(),
        value_si: value,
        dim,
        allowed,
        advice: advice.to_string(),
    }))
}

pub(crate) fn check_spec(key: &str, s: &Spec, value: f64) -> Result<(), ConfigError> {
    if s.range.contains(value) {
        Ok(())
    } else {
        Err(out_of_range(key, value, s.range.show(s.dim), s.advice))
    }
}

pub(crate) fn not_applicable(key: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError::NotApplicable {
        key: key.to_string(),
        reason: reason.into(),
    }
}

/// `solver.max_steps` from an f64: a whole, non-negative number (`validate` checks >= 1).
pub(crate) fn to_steps(key: &str, value: f64) -> Result<usize, ConfigError> {
    if value.is_finite() && value >= 0.0 && value.fract() == 0.0 && value <= 1e15 {
        Ok(value as usize)
    } else {
        Err(out_of_range(
            key,
            value,
            "a whole number >= 1".to_string(),
            "the step budget counts integrator steps; the default is 100000",
        ))
    }
}

impl Params {
    /// The value of a numeric parameter key, SI (pressures absolute). Errors name unknown keys
    /// and keys that do not apply (an ISO 6358 field of a mu-f line, `heat.*` without `[heat]`).
    pub fn get_si(&self, key: &str) -> Result<f64, ConfigError> {
        match param(key).map(|k| &k.kind) {
            Some(Kind::Num { at, .. }) => (at.get)(self).copied(),
            Some(Kind::Steps { at, .. }) => (at.get)(self).map(|&n| n as f64),
            _ => return Err(unknown_param(key)),
        }
        .map_err(|reason| not_applicable(key, reason))
    }

    /// Set a numeric parameter key to an SI value, then run [`Params::validate`]; on error the
    /// parameters are left as they were.
    ///
    /// Gauge pressures were resolved at load time: changing `ambient.pressure` moves no other
    /// pressure. While `lines.recovery` equals `lines.exhaust` (the default: the rod-side port
    /// serves both), setting a `lines.exhaust.*` key sets the recovery line too; set
    /// `lines.recovery.*` afterwards to make them differ. Likewise, while
    /// `cycle.return_switch_at` is at home (`machine.coordinate_offset`, its default), setting
    /// `machine.coordinate_offset` moves it along; other positions stay where they are.
    pub fn set_si(&mut self, key: &str, value: f64) -> Result<(), ConfigError> {
        let old = self.get_si(key)?;
        let old_recovery = self.lines.recovery;
        let old_return = self.cycle.return_switch_at_m;
        self.set_unchecked(key, value)?;
        if let Err(e) = self.validate() {
            // Restoring the value that was there a moment ago cannot fail.
            let _ = self.set_unchecked(key, old);
            self.lines.recovery = old_recovery;
            self.cycle.return_switch_at_m = old_return;
            return Err(e);
        }
        Ok(())
    }

    fn set_unchecked(&mut self, key: &str, value: f64) -> Result<(), ConfigError> {
        let couple = key.starts_with("lines.exhaust.") && self.lines.recovery == self.lines.exhaust;
        let home = key == "machine.coordinate_offset"
            && self.cycle.return_switch_at_m == self.machine.coordinate_offset_m;
        let na = |reason| not_applicable(key, reason);
        match param(key).map(|k| &k.kind) {
            Some(Kind::Num { at, .. }) => *(at.get_mut)(self).map_err(na)? = value,
            Some(Kind::Steps { at, .. }) => {
                *(at.get_mut)(self).map_err(na)? = to_steps(key, value)?
            }
            _ => return Err(unknown_param(key)),
        }
        if couple {
            self.lines.recovery = self.lines.exhaust;
        }
        if home {
            self.cycle.return_switch_at_m = self.machine.coordinate_offset_m;
        }
        Ok(())
    }

    /// The plant parts only (design, economics and calibration dropped): for checking a bound.
    fn plant_only(&self) -> Params {
        Params {
            machine: self.machine.clone(),
            cylinder: self.cylinder.clone(),
            supply: self.supply,
            ambient: self.ambient,
            lines: self.lines.clone(),
            recovery: self.recovery.clone(),
            gas: self.gas,
            heat: self.heat.clone(),
            solver: self.solver.clone(),
            cycle: self.cycle.clone(),
            design: None,
            economics: None,
            calibration: None,
        }
    }

    fn check_part(&self, part: Part) -> Result<(), ConfigError> {
        for (key, s) in keys().filter_map(|k| Some((k.name, k.spec()?))) {
            if s.part != part {
                continue;
            }
            match self.get_si(key) {
                Ok(v) => check_spec(key, s, v)?,
                Err(ConfigError::NotApplicable { .. }) => continue,
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// The plant's checks: every key's own range, then the checks that relate keys.
    fn validate_plant(&self) -> Result<(), ConfigError> {
        self.check_part(Part::Plant)?;
        let c = &self.cylinder;
        if c.rod_m >= c.bore_m {
            return Err(out_of_range(
                "cylinder.rod",
                c.rod_m,
                format!("[0, cylinder.bore = {})", format_value(c.bore_m, Dim::Length)),
                "the rod must be thinner than the bore: check that both are diameters in the same unit",
            ));
        }
        let rated = c.rated_pressure_pa;
        for (key, p) in [
            ("supply.pressure", self.supply.pressure_pa),
            ("recovery.precharge", self.recovery.precharge_pa),
            (
                "cylinder.initial_pressure_exhaust",
                c.initial_pressure_exhaust_pa,
            ),
        ] {
            if p > rated {
                return Err(out_of_range(
                    key,
                    p,
                    format!(
                        "<= cylinder.rated_pressure ({})",
                        format_value(rated, Dim::Pressure)
                    ),
                    "lower it, or raise cylinder.rated_pressure (default \"10 barg\") if the cylinder is rated for more",
                ));
            }
        }
        let (lo, hi) = self.stroke_span();
        let x = self.recovery.switch_at_m;
        if !(lo..=hi).contains(&x) {
            return Err(out_of_range(
                "recovery.switch_at",
                x,
                self.stroke_range_text(),
                "the valves must switch within the stroke; positions are machine coordinates (machine.coordinate_offset + piston travel)",
            ));
        }
        let x = self.cycle.return_switch_at_m;
        if !(lo..=hi).contains(&x) {
            return Err(out_of_range(
                "cycle.return_switch_at",
                x,
                self.stroke_range_text(),
                "the return switch must lie within the stroke, between home (machine.coordinate_offset, its default) and the stop; positions are machine coordinates (machine.coordinate_offset + piston travel)",
            ));
        }
        if self.recovery.precharge_source == PrechargeSource::Supply
            && self.recovery.precharge_pa > self.supply.pressure_pa
        {
            return Err(out_of_range(
                "recovery.precharge",
                self.recovery.precharge_pa,
                format!(
                    "<= supply.pressure ({}) with precharge_source = \"supply\"",
                    format_value(self.supply.pressure_pa, Dim::Pressure)
                ),
                "the supply cannot fill the volume above its own pressure: lower the precharge, or use precharge_source = \"recovered\"",
            ));
        }
        Ok(())
    }

    /// [offset, offset + stroke], machine coordinates.
    pub(super) fn stroke_span(&self) -> (f64, f64) {
        let off = self.machine.coordinate_offset_m;
        (off, off + self.cylinder.stroke_m)
    }

    fn stroke_range_text(&self) -> String {
        let (lo, hi) = self.stroke_span();
        format!(
            "[{}, {}] m (machine.coordinate_offset to offset + cylinder.stroke)",
            units::format_number(lo),
            units::format_number(hi)
        )
    }

    /// Every check of a config, in one place: `parse_str`, `load` and `set_si` all run it.
    ///
    /// Ranges of single keys, then: rod < bore; supply, precharge and initial exhaust pressure
    /// <= rated pressure; switch_at and cycle.return_switch_at within the stroke; precharge <=
    /// supply when filled from the supply; design target within the stroke, the return switch
    /// and its design bounds not beyond the target, design bounds ordered and physically
    /// possible for the plant; calibration keys known, bounds ordered and within each key's
    /// own range (not checked against the other keys, which the calibration itself moves); a
    /// `[calibration.fit]` whose keys apply, sizes match and covariance is symmetric positive
    /// semi-definite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_plant()?;
        self.check_part(Part::Design)?;
        self.check_part(Part::Economics)?;
        self.validate_design()?;
        self.validate_calibration()
    }

    /// The target within the stroke and the return switch not beyond it; each design bound
    /// ordered and a valid plant value, the return switch's not beyond the target either.
    fn validate_design(&self) -> Result<(), ConfigError> {
        let Some(d) = &self.design else { return Ok(()) };
        let (lo, hi) = self.stroke_span();
        if !(lo..=hi).contains(&d.target_x_m) {
            return Err(out_of_range(
                "design.target_x",
                d.target_x_m,
                self.stroke_range_text(),
                "the target stop coordinate must lie within the stroke (machine coordinates)",
            ));
        }
        self.check_return_switch(self.cycle.return_switch_at_m, d.target_x_m)?;
        for k in keys() {
            let Kind::Bounds {
                dim,
                target,
                optional,
                at,
            } = &k.kind
            else {
                continue;
            };
            let b = match (at.get)(self) {
                Ok(b) => *b,
                Err(_) if *optional => continue,
                Err(r) => return Err(not_applicable(k.name, r)),
            };
            check_order(k.name, b, *dim)?;
            for (which, v) in [("lower", b.lo), ("upper", b.hi)] {
                let mut plant = self.plant_only();
                plant
                    .set_unchecked(target, v)
                    .and_then(|_| plant.validate_plant())
                    .map_err(|e| ConfigError::Bound {
                        key: k.name.to_string(),
                        which,
                        value: format_value(v, *dim),
                        location: String::new(),
                        inner: Box::new(e),
                    })?;
            }
        }
        if let Some(b) = d.return_switch_at_m {
            self.check_return_switch(b.hi, d.target_x_m)
                .map_err(|e| ConfigError::Bound {
                    key: "design.return_switch_at".to_string(),
                    which: "upper",
                    value: format_value(b.hi, Dim::Length),
                    location: String::new(),
                    inner: Box::new(e),
                })?;
        }
        Ok(())
    }

    /// x_R (`cycle.return_switch_at`, or a bound of it) not beyond the target stop: the return
    /// starts from the stop, so a switch past it is never reached.
    fn check_return_switch(&self, x: f64, target: f64) -> Result<(), ConfigError> {
        if x <= target {
            return Ok(());
        }
        Err(out_of_range(
            "cycle.return_switch_at",
            x,
            format!(
                "[{}, {}] m (machine.coordinate_offset to design.target_x)",
                units::format_number(self.machine.coordinate_offset_m),
                units::format_number(target)
            ),
            "the return switch lies beyond the stop: the table would never get there on the way back; give a position between home (machine.coordinate_offset) and the stop",
        ))
    }

    /// Calibration keys known and given once, bounds ordered and within each key's range; a
    /// recorded fit whole (`fit.rs`).
    fn validate_calibration(&self) -> Result<(), ConfigError> {
        let Some(cal) = &self.calibration else {
            return Ok(());
        };
        let mut seen: Vec<&str> = Vec::new();
        for (key, b) in &cal.bounds {
            let path = format!("calibration.{}", quote_segment(key));
            if seen.contains(&key.as_str()) {
                return Err(ConfigError::Invalid {
                    key: path,
                    written: None,
                    location: String::new(),
                    advice: "this key has bounds twice: keep one".to_string(),
                });
            }
            seen.push(key);
            let k = param(key).ok_or_else(|| unknown_param(key))?;
            let s = spec_of(key).ok_or_else(|| unknown_param(key))?;
            self.get_si(key)?;
            check_order(&path, *b, s.dim)?;
            for (which, v) in [("lower", b.lo), ("upper", b.hi)] {
                let checked = match k.kind {
                    Kind::Steps { .. } => to_steps(key, v).and_then(|_| check_spec(key, s, v)),
                    _ => check_spec(key, s, v),
                };
                checked.map_err(|e| ConfigError::Bound {
                    key: path.clone(),
                    which,
                    value: format_value(v, s.dim),
                    location: String::new(),
                    inner: Box::new(e),
                })?;
            }
        }
        match &cal.fit {
            Some(fit) => super::fit::check(self, fit),
            None => Ok(()),
        }
    }
}

pub(crate) fn check_order(key: &str, b: Bounds, dim: Dim) -> Result<(), ConfigError> {
    if b.lo.is_finite() && b.hi.is_finite() && b.lo <= b.hi {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key.to_string(),
            written: Some(format!(
                "[{}, {}]",
                format_value(b.lo, dim),
                format_value(b.hi, dim)
            )),
            location: String::new(),
            advice: "bounds are [lo, hi] with lo <= hi, both finite".to_string(),
        })
    }
}
