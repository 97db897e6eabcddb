//! `checks/capture.rs`'s `image_file` on every input libFuzzer makes, in a
//! scratch folder of this process.
#![no_main]

#[path = "../checks/capture.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let scratch = std::env::temp_dir().join(format!("rutsubo-fuzz-image-{}", std::process::id()));
    checks::image_file(data, &scratch);
});
