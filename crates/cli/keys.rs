//! Config keys' values for a person: each in a readable unit of the key's dimension (shared by
//! `calibrate` and `calibrate --compare`).

use recovol_model::config::key_dim;
use recovol_model::units::{self, Dim};

/// The dimension of a config key (dimensionless when it has none).
pub fn dim_of(key: &str) -> Dim {
    key_dim(key).unwrap_or(Dim::Dimensionless)
}

/// `x` (SI) of `key` for a person: `digits` significant digits in a readable unit.
pub fn with_unit(x: f64, key: &str, digits: i32) -> String {
    units::readable_as(x, x, dim_of(key), digits.max(1) as usize)
}
