//! Flag values: the typed readings of the strings a user gives for a flag (lengths, payloads,
//! overrides, grid axes, tolerances), shared by the CLI's flags (clap value parsers) and the
//! service's `args`, so both accept the same strings and refuse the rest with the same words.
//! Each error names the value, its unit and the allowed range ("...; allowed: ...").

use std::str::FromStr;

use recovol_inverse::design::{Optimizer, Payload};
use recovol_inverse::studies::GridAxis;
use recovol_model::config;
use recovol_model::units::{parse_quantity, readable, Dim, STANDARD_ATMOSPHERE_PA};

/// A length flag (`--target-x 400mm`): metres when bare.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Length {
    pub m: f64,
    /// Given as a bare number, read as metres: a number beyond the stroke may have meant mm.
    pub bare: bool,
}

impl FromStr for Length {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let (m, bare) = number_or(text, Dim::Length)
            .map_err(|e| format!("{e}; allowed: a finite length (bare numbers are m)"))?;
        Ok(Length { m, bare })
    }
}

impl From<Length> for recovol_inverse::request::TargetX {
    fn from(x: Length) -> Self {
        recovol_inverse::request::TargetX {
            m: x.m,
            bare: x.bare,
        }
    }
}

/// A length tolerance (`--tol-x-stop 0.2mm`), m: zero or more.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToleranceLength(pub f64);

impl FromStr for ToleranceLength {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let allowed = "allowed: a length >= 0 (bare numbers are m), e.g. 0.2mm";
        let m = Length::from_str(text)
            .map_err(|_| format!("cannot read a length in {text:?}; {allowed}"))?
            .m;
        if m < 0.0 {
            return Err(format!(
                "{} is negative; {allowed}",
                readable(m, Dim::Length)
            ));
        }
        Ok(ToleranceLength(m))
    }
}

/// A duration tolerance (`--tol-cycle-time 10ms`), s: zero or more.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToleranceDuration(pub f64);

impl FromStr for ToleranceDuration {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let allowed = "allowed: a duration >= 0 (bare numbers are s), e.g. 10ms";
        let (s, _) = number_or(text, Dim::Time)
            .map_err(|_| format!("cannot read a duration in {text:?}; {allowed}"))?;
        if !s.is_finite() {
            return Err(format!("{text:?} is not finite; {allowed}"));
        }
        if s < 0.0 {
            return Err(format!("{} is negative; {allowed}", readable(s, Dim::Time)));
        }
        Ok(ToleranceDuration(s))
    }
}

/// A fraction (`0.01`) or a percentage (`1%`), zero or more.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fraction(pub f64);

impl FromStr for Fraction {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let t = text.trim();
        let (num, scale) = match t.strip_suffix('%') {
            Some(n) => (n.trim(), 0.01),
            None => (t, 1.0),
        };
        match num.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(Fraction(v * scale)),
            _ => Err("allowed: a tolerance >= 0, a fraction (0.01) or a percentage (1%)".into()),
        }
    }
}

/// `--set KEY=VALUE`: a config key (dotted path) and its value as the config would write it.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    pub key: String,
    pub value: String,
    /// The flag's text, as given.
    pub text: String,
}

impl FromStr for Override {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let (key, value) = config::parse_override(text).map_err(|e| e.to_string())?;
        Ok(Override {
            key,
            value,
            text: text.to_string(),
        })
    }
}

/// The overrides as the config loader takes them: (key, value) pairs.
pub fn pairs(set: &[Override]) -> Vec<(String, String)> {
    set.iter()
        .map(|o| (o.key.clone(), o.value.clone()))
        .collect()
}

/// A bare number (SI, flagged as bare) or a string with a unit; gauge pressures add the
/// standard atmosphere.
pub fn number_or(text: &str, dim: Dim) -> Result<(f64, bool), String> {
    let t = text.trim();
    if let Ok(v) = t.parse::<f64>() {
        if v.is_finite() {
            return Ok((v, true));
        }
    }
    parse_quantity(t, dim, STANDARD_ATMOSPHERE_PA)
        .map(|v| (v, false))
        .map_err(|e| e.to_string())
}

/// `--payload`: `34kg` or `30kg..38kg` (bare numbers are kg), positive masses, LO < HI.
pub fn parse_payload(text: &str) -> Result<Payload, String> {
    let mass = |t: &str| -> Result<f64, String> {
        let m = number_or(t, Dim::Mass)
            .map_err(|e| format!("{e}; allowed: a mass > 0 kg (bare numbers are kg)"))?
            .0;
        if m > 0.0 {
            Ok(m)
        } else {
            Err(format!(
                "a payload is a positive mass, not {}; allowed: > 0 kg",
                readable(m, Dim::Mass)
            ))
        }
    };
    match text.split_once("..") {
        None => Ok(Payload::Single(mass(text)?)),
        Some((lo, hi)) => {
            let (lo, hi) = (mass(lo)?, mass(hi)?);
            if lo < hi {
                Ok(Payload::Range { lo, hi })
            } else {
                Err(format!(
                    "the range runs from {} to {}; allowed: LO..HI with 0 kg < LO < HI",
                    readable(lo, Dim::Mass),
                    readable(hi, Dim::Mass)
                ))
            }
        }
    }
}

/// A whole number.
pub fn whole(text: &str) -> Result<usize, String> {
    text.trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a whole number"))
}

/// `--grid`: what `Optimizer::with_grid` accepts.
pub fn parse_grid(text: &str) -> Result<usize, String> {
    let n = whole(text)?;
    Optimizer::default()
        .with_grid(n)
        .map_err(|e| e.to_string())?;
    Ok(n)
}

/// `--starts` of `optimize`: what `Optimizer::with_starts` accepts.
pub fn parse_starts(text: &str) -> Result<usize, String> {
    let n = whole(text)?;
    Optimizer::default()
        .with_starts(n)
        .map_err(|e| e.to_string())?;
    Ok(n)
}

/// `--starts` of `calibrate`: 1 or more.
pub fn parse_at_least_one(text: &str) -> Result<usize, String> {
    match whole(text)? {
        0 => Err("allowed: 1 or more".into()),
        n => Ok(n),
    }
}

/// `--confidence` of `optimize` and `report`: what `Optimizer::with_confidence` accepts, a
/// probability strictly between 0 and 1.
pub fn parse_confidence(text: &str) -> Result<f64, String> {
    let allowed = "allowed: a probability strictly between 0 and 1, e.g. 0.95";
    let p: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number; {allowed}"))?;
    Optimizer::default()
        .with_confidence(p)
        .map_err(|_| format!("{p} is not a probability strictly between 0 and 1; {allowed}"))?;
    Ok(p)
}

/// `--alpha`: strictly between 0 and 1.
pub fn parse_alpha(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(a) if a > 0.0 && a < 1.0 => Ok(a),
        _ => Err("allowed: a number strictly between 0 and 1, e.g. 0.05".into()),
    }
}

/// `--precharge` of `map`: a pressure axis (bare numbers are Pa).
pub fn parse_precharge_axis(text: &str) -> Result<GridAxis, String> {
    parse_axis(text, Dim::Pressure, "0barg..6barg:50")
}

/// `--volume` of `map`: a volume axis (bare numbers are m3).
pub fn parse_volume_axis(text: &str) -> Result<GridAxis, String> {
    parse_axis(text, Dim::Volume, "10cm3..200cm3:50")
}

/// `LO..HI:N` (N evenly spaced values, both ends included) or one value; each end a bare SI
/// number or a string with a unit.
pub fn parse_axis(text: &str, dim: Dim, example: &str) -> Result<GridAxis, String> {
    let syntax = |why: &str| format!("{why}; write LO..HI:N, e.g. {example}");
    let end = |t: &str| -> Result<f64, String> {
        if t.trim().is_empty() {
            return Err(syntax("LO or HI is empty"));
        }
        number_or(t, dim)
            .map(|(v, _)| v)
            .map_err(|e| format!("{e} (bare numbers are {})", dim.si_unit()))
    };
    let t = text.trim();
    let (lo, hi, n) = match t.split_once("..") {
        None if t.contains(':') => return Err(syntax("a point count needs a range LO..HI")),
        None => {
            let v = end(t)?;
            (v, v, 1)
        }
        Some((lo, rest)) => {
            let (hi, n) = rest
                .rsplit_once(':')
                .ok_or_else(|| syntax("the number of points `:N` is missing"))?;
            let n = whole(n).map_err(|e| syntax(&format!("N = {e}")))?;
            (end(lo)?, end(hi)?, n)
        }
    };
    GridAxis::new("the axis", dim.si_unit(), lo, hi, n).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_remember_a_bare_number() {
        assert_eq!(
            "400".parse::<Length>(),
            Ok(Length {
                m: 400.0,
                bare: true
            })
        );
        let l: Length = "400 mm".parse().unwrap();
        assert!((l.m - 0.4).abs() < 1e-15 && !l.bare);
        let e = "far".parse::<Length>().unwrap_err();
        assert!(e.contains("length") && e.contains("allowed"), "{e}");
        let e = "-1mm".parse::<ToleranceLength>().unwrap_err();
        assert!(e.contains("-1.000 mm") && e.contains(">= 0"), "{e}");
    }

    #[test]
    fn payloads_are_positive_and_ordered() {
        assert_eq!(parse_payload("34kg"), Ok(Payload::Single(34.0)));
        assert_eq!(parse_payload("34"), Ok(Payload::Single(34.0)));
        assert_eq!(
            parse_payload("32kg..36 kg"),
            Ok(Payload::Range { lo: 32.0, hi: 36.0 })
        );
        let e = parse_payload("-34kg").unwrap_err();
        assert!(e.contains("-34.00 kg") && e.contains("> 0 kg"), "{e}");
        let e = parse_payload("38kg..30kg").unwrap_err();
        assert!(e.contains("LO < HI"), "{e}");
        assert!(parse_payload("34 parsecs").unwrap_err().contains("mass"));
    }

    #[test]
    fn fractions_overrides_and_axes() {
        assert_eq!("1%".parse::<Fraction>(), Ok(Fraction(0.01)));
        assert!("-0.1".parse::<Fraction>().is_err());
        let o: Override = "recovery.precharge = 4 bar".parse().unwrap();
        assert_eq!(
            (o.key.as_str(), o.value.as_str()),
            ("recovery.precharge", "4 bar")
        );
        assert!("no-equals".parse::<Override>().is_err());
        let a = parse_precharge_axis("100kPa..700kPa:4").unwrap();
        assert_eq!((a.lo, a.hi, a.n), (1e5, 7e5, 4));
        assert_eq!(parse_volume_axis("42cm3").unwrap().n, 1);
        assert!(parse_volume_axis("10cm3..20cm3")
            .unwrap_err()
            .contains(":N"));
        assert!(parse_volume_axis("10cm3:3").unwrap_err().contains("LO..HI"));
        assert!(parse_alpha("1").is_err() && parse_alpha("0.05").is_ok());
        assert_eq!(parse_confidence("0.95"), Ok(0.95));
        for bad in ["1.5", "1", "0", "-0.5", "NaN", "95%"] {
            let e = parse_confidence(bad).unwrap_err();
            assert!(e.contains("strictly between 0 and 1"), "{bad}: {e}");
        }
        assert!(parse_grid("1").is_err() && parse_starts("3").is_ok());
    }
}
