//! Sizes from the command line that used to break a run: `--size` was not
//! checked (large sizes overflowed the readback arithmetic and exceeded the
//! device's texture limits), and `simulate --particles 4000000000` tried to
//! allocate ~150 GB and aborted. Both are now refused with a message that
//! names the flag or key, before anything is allocated.

/// Whether the binary succeeded with `args`, and its stderr.
fn rutsubo(args: &[&str]) -> (bool, String) {
    let (code, err) = crate::run_binary(args);
    (code == Some(0), err)
}

#[test]
fn a_headless_size_beyond_any_texture_is_refused_naming_size() {
    let dir = std::env::temp_dir().join(format!("rutsubo-size-{}", std::process::id()));
    let dir = dir.to_str().unwrap();
    for size in ["100000x100000", "0x10", "4294967295x2"] {
        let (ok, err) = rutsubo(&["render", "--frames", "1", "--size", size, "--out", dir]);
        assert!(!ok, "--size {size} was accepted");
        assert!(
            err.contains("--size") && err.contains(size),
            "--size {size}: {err}"
        );
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_headless_size_the_device_cannot_read_back_is_refused_naming_size() {
    // 16384 x 16384 passes the flag's own bounds but needs a 1 GB readback
    // buffer, more than wgpu's default limit.
    let dir = std::env::temp_dir().join(format!("rutsubo-size-dev-{}", std::process::id()));
    let (ok, err) = rutsubo(&[
        "render",
        "--frames",
        "1",
        "--size",
        "16384x16384",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok, "a 16384x16384 readback was accepted");
    assert!(
        err.contains("--size") && err.contains("16384x16384"),
        "{err}"
    );
}

#[test]
fn simulate_with_billions_of_particles_is_refused_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("rutsubo-sim-{}", std::process::id()));
    let (ok, err) = rutsubo(&[
        "simulate",
        "--scenario",
        "block",
        "--particles",
        "4000000000",
        "--seconds",
        "0.1",
        "--dump-every",
        "0",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!ok, "4e9 particles were accepted");
    assert!(err.contains("scenario.particles"), "{err}");
}
