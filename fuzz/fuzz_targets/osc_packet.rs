//! `checks/app.rs`'s `osc_packet` on every input libFuzzer makes.
#![no_main]

#[path = "../checks/app.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::osc_packet(data));
