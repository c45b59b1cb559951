//! The config parser on arbitrary bytes: an error or params that round-trip (written back by
//! `to_toml_string` they parse to the same params), never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use recovol_model::config::{parse_str, to_toml_string};

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(p) = parse_str(text, &[]) {
            let back = parse_str(&to_toml_string(&p), &[]);
            assert!(matches!(&back, Ok(q) if *q == p), "round trip: {back:?}");
        }
    }
});
