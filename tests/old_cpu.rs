//! On a processor older than the build's target the program says what it
//! needs instead of stopping with an illegal instruction; on one that has
//! it, the program runs. The processors are emulated by `qemu-x86_64`
//! (Debian's `qemu-user`); without it the test is skipped, unless CI asked
//! for everything (`RUTSUBO_REQUIRE_GPU`), where it fails.

use std::process::{Command, Output};

/// The binary under `qemu-x86_64 -cpu MODEL` with `args`, or `None` where
/// qemu is not installed.
fn emulated(model: &str, args: &[&str]) -> Option<Output> {
    if Command::new("qemu-x86_64")
        .arg("--version")
        .output()
        .is_err()
    {
        assert!(
            std::env::var_os(render::REQUIRE_GPU_ENV).is_none(),
            "{} is set but qemu-x86_64 (qemu-user) is not installed",
            render::REQUIRE_GPU_ENV
        );
        eprintln!("skipping: qemu-x86_64 is not installed");
        return None;
    }
    Some(
        Command::new("qemu-x86_64")
            .args(["-cpu", model, env!("CARGO_BIN_EXE_rutsubo")])
            .args(args)
            .output()
            .expect("qemu-x86_64 runs"),
    )
}

#[test]
fn an_older_processor_is_told_what_the_build_needs() {
    if !cfg!(all(target_arch = "x86_64", target_feature = "avx2")) {
        return eprintln!("skipping: this build does not need AVX2");
    }
    // Nehalem (2008): SSE4.2, no AVX.
    let Some(out) = emulated("Nehalem", &["--version"]) else {
        return;
    };
    let text = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains(sph_core::simd::OLD_CPU), "{text}");
}

#[test]
fn a_processor_with_avx2_and_fma_runs_the_build() {
    if !cfg!(target_arch = "x86_64") {
        return eprintln!("skipping: not an x86-64 build");
    }
    // The emulator's own model: every feature it emulates, AVX2 and FMA among them.
    let Some(out) = emulated("max", &["--version"]) else {
        return;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.starts_with("rutsubo "), "{text}");
}
