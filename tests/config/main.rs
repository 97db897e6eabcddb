//! The configuration and the command line: bad values named with their key
//! and file, the generated reference, moved keys, live reload, camera choice.
//! (One test binary for all of them: each binary links the whole app.)

/// Runs the binary with `args`: its exit code and its stderr.
fn run_binary(args: &[&str]) -> (Option<i32>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

mod bad_input;
mod bad_sizes_are_refused;
mod camera_choice;
mod config_reference;
mod conflicting_flags_are_refused;
mod fuzz_regressions;
mod old_sph_keys_name_their_new_place;
mod reload;
mod reload_keeps_b_and_m;
mod set_wrong_kind_in_tagged_table;
