//! Fuzzing of the three parsers that read user files, as property tests: the config parser,
//! the unit parser and the measurement CSV parser never panic, whatever bytes they get, and
//! what they accept round-trips (a config written back parses to the same parameters; every
//! key reads back what was set). (cargo-fuzz needs a nightly toolchain for its sanitizer flags; see
//! README "Development" for the long runs.) CI runs 256 cases each;
//! `PROPTEST_CASES=20000 cargo test --release -p recovol-inverse --test parser_fuzz` is the long run.

use std::path::Path;

use proptest::prelude::*;
use recovol_inverse::calibration::measurements::parse_measurements;
use recovol_model::units::{parse_quantity, ALL_DIMS};
use recovol_model::{config, simulate, SimOptions};

fn reference_config() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    std::fs::read_to_string(path).expect("reference config")
}

fn reference_csv() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad-inputs/good.csv");
    std::fs::read_to_string(path).expect("measurements")
}

/// Edits of a text: replace, insert or delete a character at a position (as fractions).
fn edits() -> impl Strategy<Value = Vec<(u8, f64, char)>> {
    prop::collection::vec(
        (
            0u8..3,
            0.0..1.0f64,
            prop_oneof![
                prop::char::range(' ', '~'),
                Just('\n'),
                Just('"'),
                Just('['),
                Just('='),
                Just('.'),
                Just('e'),
                Just('-'),
                Just('\u{0}'),
                Just('é'),
            ],
        ),
        1..12,
    )
}

fn mutate(text: &str, edits: &[(u8, f64, char)]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for &(kind, at, c) in edits {
        let i = ((chars.len() as f64) * at) as usize;
        match kind {
            0 if i < chars.len() => chars[i] = c,
            1 => chars.insert(i.min(chars.len()), c),
            _ if i < chars.len() => {
                chars.remove(i);
            }
            _ => {}
        }
    }
    chars.into_iter().collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// A mutated reference config parses or is refused; what parses is written back by
    /// `to_toml_string` and parses to the same parameters, every numeric key reads back what
    /// `set_si` stored, and it simulates (or fails with an error), never a panic.
    #[test]
    fn config_parser_never_panics(e in edits()) {
        let text = mutate(&reference_config(), &e);
        if let Ok(p) = config::parse_str(&text, &[]) {
            let written = config::to_toml_string(&p);
            let back = config::parse_str(&written, &[]);
            prop_assert!(matches!(&back, Ok(q) if *q == p), "written back: {back:?}\n{written}");
            for key in config::param_keys() {
                if let Ok(v) = p.get_si(key) {
                    let mut q = p.clone();
                    prop_assert!(q.set_si(key, v).is_ok(), "{key} = {v} refused");
                    prop_assert_eq!(&q, &p, "{} = {} changed the params", key, v);
                }
            }
            let _ = simulate(&p, &SimOptions::default());
        }
    }

    /// Arbitrary text as a config.
    #[test]
    fn config_parser_takes_any_text(text in "\\PC{0,400}") {
        let _ = config::parse_str(&text, &[]);
    }

    /// Quantities: number-ish and unit-ish strings in every dimension.
    #[test]
    fn unit_parser_never_panics(text in "[-+ 0-9.eE]{0,12}[ ]?[a-zA-Z°/*^()0-9 ]{0,12}", d in 0usize..ALL_DIMS.len()) {
        if let Ok(v) = parse_quantity(&text, ALL_DIMS[d], 101_325.0) {
            prop_assert!(v.is_finite(), "{text:?} gave {v}");
        }
    }

    /// A mutated measurement file parses or is refused with an error.
    #[test]
    fn csv_parser_never_panics(e in edits()) {
        let text = mutate(&reference_csv(), &e);
        if let Ok(m) = parse_measurements(&text, 101_325.0) {
            for r in &m.rows {
                prop_assert!(r.replicates_m.len() >= 2);
                prop_assert!(r.replicates_m.iter().all(|x| x.is_finite()));
            }
        }
    }
}
