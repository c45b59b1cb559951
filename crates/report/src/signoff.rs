//! The sign-off report's types (`recovol report`): the numbers of
//! `recovol_inverse::studies::signoff` (the design of `recovol optimize` and the studies around
//! it) with the header of who made the report, from what; the HTML (`html`) and the JSON
//! ([`SignOff::json`]) format them. Nothing here computes.

use schemars::JsonSchema;
use serde::Serialize;

use recovol_inverse::design::DesignResult;
use recovol_inverse::studies::signoff::SignoffResult;
use recovol_inverse::InverseError;

pub use recovol_inverse::studies::robustness::{Factor, PayloadStop, Perturbed, Robustness};
/// The header's hash of the config (the study's of its data files).
pub use recovol_inverse::studies::signoff::sha256_hex;
pub use recovol_inverse::studies::signoff::{
    Air, AirPart, CalibrationCheck, CalibrationRow, CycleAirParts, DesignMap, Economics, Geometry,
    LimitsConfigured, MapPoint, Priced, Provenance, Timing, ValueSource,
};
pub use recovol_inverse::studies::traces::{FromConfigured, LegSpan, Traces};
pub use recovol_inverse::studies::tradeoff::{judged_air, Pareto, ParetoPoint};

/// Why a report could not be made: the report crate's one error type.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A study (the optimisation, a map, the traces) failed, or setting one up did.
    #[error(transparent)]
    Inverse(#[from] Box<InverseError>),
    /// Drawing a plot failed.
    #[error("drawing {what}: {message}")]
    Plot { what: String, message: String },
}

impl From<InverseError> for ReportError {
    fn from(e: InverseError) -> Self {
        Box::new(e).into()
    }
}

impl ReportError {
    /// Whether the user's input is at fault (exit 2).
    pub fn is_input_error(&self) -> bool {
        match self {
            ReportError::Inverse(e) => e.is_input_error(),
            ReportError::Plot { .. } => false,
        }
    }
}

/// Who made the report, from what.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Header {
    /// The machine, as the config's first comment line names it (else the file name).
    pub machine: String,
    pub config_path: String,
    /// SHA-256 of the config file's bytes, hex.
    pub config_sha256: String,
    pub recovol_version: String,
    /// UTC, `YYYY-MM-DD hh:mm:ss UTC`.
    pub date_utc: String,
    pub command_line: String,
    /// The `--set KEY=VALUE` overrides, as given.
    pub overrides: Vec<String>,
}

/// The report: the design exactly as `optimize` returns it, and the rest.
#[derive(Clone, Debug)]
pub struct SignOff {
    pub design: DesignResult,
    pub extras: Extras,
}

/// `report.json`: every field of `recovol optimize --json`, plus `report`.
#[derive(Serialize, JsonSchema)]
pub struct ReportJson<'a> {
    #[serde(flatten)]
    pub design: &'a DesignResult,
    pub report: &'a Extras,
}

impl SignOff {
    pub fn json(&self) -> ReportJson<'_> {
        ReportJson {
            design: &self.design,
            report: &self.extras,
        }
    }
}

/// Everything in the report beyond the design result.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Extras {
    pub header: Header,
    pub geometry: Geometry,
    pub limits_configured: LimitsConfigured,
    pub air: Air,
    pub traces: Traces,
    pub map: DesignMap,
    pub pareto: Pareto,
    pub robustness: Robustness,
    pub provenance: Provenance,
    /// Wall time of each stage, s.
    pub timing: Timing,
}

impl SignOff {
    /// The report of the sign-off study's numbers, made by `header`.
    pub fn new(header: Header, study: SignoffResult) -> Self {
        SignOff {
            design: study.design,
            extras: Extras {
                header,
                geometry: study.geometry,
                limits_configured: study.limits_configured,
                air: study.air,
                traces: study.traces,
                map: study.map,
                pareto: study.pareto,
                robustness: study.robustness,
                provenance: study.provenance,
                timing: study.timing,
            },
        }
    }
}

// ------------------------------------------------------------------------------------------

/// `YYYY-MM-DD hh:mm:ss UTC` of a time in seconds since the Unix epoch.
pub fn utc_date(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    // H. Hinnant's days-to-civil algorithm (proleptic Gregorian calendar).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        secs / 3600,
        secs % 3600 / 60,
        secs % 60
    )
}

/// The current time as [`utc_date`] formats it.
pub fn now_utc() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    utc_date(s)
}

/// The machine's name: the config's first comment line, else `fallback`.
pub fn machine_name(config_text: &str, fallback: &str) -> String {
    for line in config_text.lines() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if let Some(c) = t.strip_prefix('#') {
            let c = c.trim();
            if !c.is_empty() {
                return c.trim_end_matches(':').to_string();
            }
            continue;
        }
        break;
    }
    fallback.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc_date(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc_date(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc_date(1_700_000_000), "2023-11-14 22:13:20 UTC");
        assert_eq!(utc_date(4_107_542_399), "2100-02-28 23:59:59 UTC");
    }

    #[test]
    fn machine_name_is_the_opening_comment() {
        let text = "# Machine X: the test rig\n# second\n\n[machine]\nmass = \"34 kg\"\n";
        assert_eq!(machine_name(text, "f"), "Machine X: the test rig");
        assert_eq!(machine_name("[a]\n", "f"), "f");
    }
}
