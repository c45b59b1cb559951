//! The unit parser on arbitrary text in every dimension: an error or a finite value.
#![no_main]
use libfuzzer_sys::fuzz_target;
use recovol_model::units::{parse_quantity, ALL_DIMS};

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        for dim in ALL_DIMS {
            if let Ok(v) = parse_quantity(text, dim, 101_325.0) {
                assert!(v.is_finite());
            }
        }
    }
});
