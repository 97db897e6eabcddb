//! A short soak: one minute of show time through the real loop (threaded
//! capture on the demo, spawning, modes cycling, auto-clear and a low particle
//! cap so clears happen, offscreen renders every 30th frame), run as the
//! `rutsubo soak` command a technician would run.

use std::collections::HashMap;
use std::process::Command;

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn one_minute_of_show_stays_finite_contained_and_flat_in_memory() {
    let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .args(["soak", "--minutes", "1", "--render-every", "30"])
        .args([
            "--set",
            "show.particle_cap=3000",
            "--set",
            "show.spawn_interval=2.0",
        ])
        .output()
        .expect("the binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("soak:"))
        .unwrap_or_else(|| panic!("no soak line; stdout {stdout}\nstderr {stderr}"));
    eprintln!("{line}");
    assert!(out.status.success(), "soak failed: {stderr}");
    let r: HashMap<&str, f64> = line["soak:".len()..]
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k, v.parse().expect("a number")))
        .collect();
    for key in ["nan", "escaped", "panics"] {
        assert_eq!(r[key], 0.0, "{key} in {line}");
    }
    assert_eq!(r["frames"], 3600.0, "60 s at 60 frames per second");
    assert_eq!(r["sim_minutes"], 1.0);
    // The demo's visitors are there most of the time: a spawn every 2 s of
    // their presence gives well over ten bodies, and a 3000-particle cap
    // is reached again and again.
    assert!(r["spawns"] >= 10.0, "{line}");
    assert!(r["clears"] >= 3.0, "{line}");
    assert!(r["max_particles"] <= 3000.0, "{line}");
    assert_eq!(r["rendered"], 120.0, "every 30th of 3600 frames");
    // Memory: what the soak itself fails on (the end within 10% + 16 MB of
    // the plateau), and a bound of its own: a 3000-particle show needs tens of
    // MB, so 400 MB resident at any point means something grows.
    assert!(r["rss_end_mb"] > 0.0, "{line}");
    assert!(
        r["rss_end_mb"] <= 1.1 * r["rss_plateau_mb"] + 16.0,
        "memory grew after the plateau: {line}"
    );
    assert!(r["rss_max_mb"] < 400.0, "{line}");
}
