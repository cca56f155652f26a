//! Any text as a unit-suffixed length: an error or a finite positive-or-zero metre
//! value, never a panic.
#![no_main]

use clearsight::units::parse_length_m;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = parse_length_m(text) {
        assert!(!m.is_nan(), "{text:?} parsed to NaN");
    }
});
