// Finds what the tests that go beyond Rust need: a graphics driver wgpu can
// use, `xvfb-run` for the window tests, `xdotool` for their input, and
// `qemu-x86_64` for the old-processor test. For each piece that is missing
// it sets a cfg under which those tests are ignored, with the reason, so
// that `cargo test`'s own summary counts what did not run and says why.
// With `RUTSUBO_REQUIRE_GPU` set (CI) nothing is ignored: a missing piece
// fails its tests. `crates/render/build.rs` includes this file.
//
// The cfgs: `rutsubo_no_gpu`; `rutsubo_no_xvfb` (no `xvfb-run`, or no
// driver to draw the window with); `rutsubo_no_xdotool` (no `xdotool`, or
// no window); `rutsubo_no_xlib` (no Debian `python3-xlib` to read the
// pointer's image under Xvfb, or no window); `rutsubo_no_qemu`; `rutsubo_no_v4l2loopback` (no v4l2loopback
// module loaded: a kernel module, which CI's container cannot load, so it
// is the one piece `RUTSUBO_REQUIRE_GPU` does not require).

use std::path::{Path, PathBuf};

/// The variable with which CI asks for every test to run.
const REQUIRE: &str = "RUTSUBO_REQUIRE_GPU";

/// Debian's python3-xlib, for the system's /usr/bin/python3.
const XLIB: &str = "/usr/lib/python3/dist-packages/Xlib/ext/xfixes.py";

/// Where Vulkan drivers describe themselves (lavapipe among them).
const ICD_DIRS: [&str; 3] = [
    "/usr/share/vulkan/icd.d",
    "/etc/vulkan/icd.d",
    "/usr/local/share/vulkan/icd.d",
];

/// Where the Vulkan loader and Mesa's EGL are installed.
const LIB_DIRS: [&str; 6] = [
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/lib/x86_64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
];

fn main() {
    for cfg in [
        "rutsubo_no_gpu",
        "rutsubo_no_xvfb",
        "rutsubo_no_xdotool",
        "rutsubo_no_xlib",
        "rutsubo_no_qemu",
        "rutsubo_no_v4l2loopback",
    ] {
        println!("cargo::rustc-check-cfg=cfg({cfg})");
    }
    // Not watched (cargo would scan all of /dev or /sys at every build):
    // after loading the module, `touch build.rs` for its test to run.
    if !Path::new("/sys/module/v4l2loopback").is_dir() {
        println!("cargo::rustc-cfg=rutsubo_no_v4l2loopback");
    }
    println!("cargo::rerun-if-changed=build.rs");
    for var in [REQUIRE, "PATH", "VK_ICD_FILENAMES", "VK_DRIVER_FILES"] {
        println!("cargo::rerun-if-env-changed={var}");
    }
    let path: Vec<PathBuf> = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect())
        .unwrap_or_default();
    // Installing a driver or a tool changes one of these folders, and the
    // probe runs again.
    for dir in ICD_DIRS
        .iter()
        .map(PathBuf::from)
        .chain(path.iter().cloned())
    {
        if dir.is_dir() {
            println!("cargo::rerun-if-changed={}", dir.display());
        }
    }
    if std::env::var_os(REQUIRE).is_some() {
        return;
    }
    let on_path = |tool: &str| path.iter().any(|dir| dir.join(tool).is_file());
    let gpu = has_graphics_driver();
    let xvfb = gpu && on_path("xvfb-run");
    let xdotool = xvfb && on_path("xdotool");
    let xlib = xdotool && Path::new(XLIB).is_file();
    for (missing, cfg) in [
        (!gpu, "rutsubo_no_gpu"),
        (!xvfb, "rutsubo_no_xvfb"),
        (!xdotool, "rutsubo_no_xdotool"),
        (!xlib, "rutsubo_no_xlib"),
        (!on_path("qemu-x86_64"), "rutsubo_no_qemu"),
    ] {
        if missing {
            println!("cargo::rustc-cfg={cfg}");
        }
    }
}

/// Whether wgpu will find a driver: on Linux a Vulkan driver and the
/// loader, or Mesa's EGL (OpenGL); elsewhere the system's own API (Metal,
/// Direct3D) is always there.
fn has_graphics_driver() -> bool {
    if !cfg!(target_os = "linux") {
        return true;
    }
    let lib = |name: &str| {
        LIB_DIRS
            .iter()
            .any(|dir| Path::new(dir).join(name).exists())
    };
    let listed = ["VK_ICD_FILENAMES", "VK_DRIVER_FILES"]
        .iter()
        .any(|var| std::env::var_os(var).is_some());
    let icd = listed
        || ICD_DIRS.iter().any(|dir| {
            std::fs::read_dir(dir).is_ok_and(|entries| {
                entries
                    .flatten()
                    .any(|e| e.path().extension().is_some_and(|x| x == "json"))
            })
        });
    (icd && lib("libvulkan.so.1")) || lib("libEGL_mesa.so.0")
}
