//! `checks/app.rs`'s `config_set` on every input libFuzzer makes.
#![no_main]

#[path = "../checks/app.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::config_set(data));
