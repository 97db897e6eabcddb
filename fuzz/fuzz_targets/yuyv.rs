//! `checks/capture.rs`'s `yuyv` on every input libFuzzer makes.
#![no_main]

#[path = "../checks/capture.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::yuyv(data));
