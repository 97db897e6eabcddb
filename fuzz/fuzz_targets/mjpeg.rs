//! `checks/capture.rs`'s `mjpeg` on every input libFuzzer makes.
#![no_main]

#[path = "../checks/capture.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::mjpeg(data));
