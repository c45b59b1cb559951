//! The config parser on arbitrary bytes: an error or valid params, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(p) = recovol_model::config::parse_str(text, &[]) {
            assert!(p.validate().is_ok());
        }
    }
});
