//! The measurement CSV parser on arbitrary bytes: an error or rows with finite replicates.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(m) = recovol_inverse::calibration::measurements::parse_measurements(text, 101_325.0) {
            for r in &m.rows {
                assert!(r.replicates_m.len() >= 2 && r.replicates_m.iter().all(|x| x.is_finite()));
            }
        }
    }
});
