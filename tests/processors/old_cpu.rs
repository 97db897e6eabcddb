//! On a processor older than the build's target the program says what it
//! needs instead of stopping with an illegal instruction; on one that has
//! it, the program runs. The processors are emulated by `qemu-x86_64`
//! (Debian's `qemu-user`); where the build found none, the tests are
//! ignored (see `build.rs`), unless CI asked for everything.

use std::process::{Command, Output};

/// The binary under `qemu-x86_64 -cpu MODEL` with `args`.
fn emulated(model: &str, args: &[&str]) -> Output {
    Command::new("qemu-x86_64")
        .args(["-cpu", model, env!("CARGO_BIN_EXE_rutsubo")])
        .args(args)
        .output()
        .expect("qemu-x86_64 runs")
}

#[test]
#[cfg_attr(
    any(
        rutsubo_no_qemu,
        not(all(target_arch = "x86_64", target_feature = "avx2"))
    ),
    ignore = "needs qemu-x86_64 (Debian: qemu-user) and a build that needs AVX2"
)]
fn an_older_processor_is_told_what_the_build_needs() {
    // Nehalem (2008): SSE4.2, no AVX.
    let out = emulated("Nehalem", &["--version"]);
    let text = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains(sph_core::simd::OLD_CPU), "{text}");
}

#[test]
#[cfg_attr(
    any(rutsubo_no_qemu, not(target_arch = "x86_64")),
    ignore = "needs qemu-x86_64 (Debian: qemu-user) and an x86-64 build"
)]
fn a_processor_with_avx2_and_fma_runs_the_build() {
    // The emulator's own model: every feature it emulates, AVX2 and FMA among them.
    let out = emulated("max", &["--version"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.starts_with("rutsubo "), "{text}");
}
