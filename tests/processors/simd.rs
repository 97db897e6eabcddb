//! Every vector path gives the same bits: `simulate`'s dumps for both solvers
//! and a recorded show (jelly, water and touch) replayed under another path
//! are byte-identical whatever `RUTSUBO_SIMD` selects; a path that is not
//! there is refused with its name.

use sph_core::simd::{ENV, Path};
use std::path::PathBuf;
use std::process::Command;

/// A fresh folder of this test process.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rutsubo-simd-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the binary with `args` on `path`; panics with its output unless it
/// succeeds. Returns standard output and error together.
fn run(path: Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .env(ENV, path.name())
        .args(args)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{path}: {args:?}\n{text}");
    text
}

/// Every dump `simulate` writes under each compiled path, byte for byte.
fn dumps_agree(case: &str, args: &[&str]) {
    let mut first: Option<(Path, Vec<Vec<u8>>)> = None;
    for &path in Path::compiled() {
        let dir = scratch(&format!("{case}-{path}"));
        let mut all = vec!["simulate", "--out", dir.to_str().unwrap()];
        all.extend_from_slice(args);
        run(path, &all);
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        names.sort();
        assert!(names.len() >= 2, "{case}: {names:?}");
        let dumps: Vec<Vec<u8>> = names.iter().map(|p| std::fs::read(p).unwrap()).collect();
        std::fs::remove_dir_all(&dir).ok();
        match &first {
            None => first = Some((path, dumps)),
            Some((p0, d0)) => {
                for (k, (a, b)) in d0.iter().zip(&dumps).enumerate() {
                    assert!(a == b, "{case}: dump {k} differs between {p0} and {path}");
                }
                assert_eq!(d0.len(), dumps.len(), "{case}");
            }
        }
    }
    if Path::compiled().len() < 2 {
        eprintln!("{case}: this build has one vector path only; nothing to compare");
    }
}

#[test]
fn wcsph_dumps_are_the_same_on_every_path() {
    dumps_agree(
        "wcsph",
        &[
            "--scenario",
            "block",
            "--particles",
            "4000",
            "--seconds",
            "0.5",
            "--dump-every",
            "0.25",
            "--set",
            "sph.solver=wcsph",
        ],
    );
}

#[test]
fn flip_dumps_are_the_same_on_every_path() {
    dumps_agree(
        "flip",
        &[
            "--scenario",
            "dam-break",
            "--particles",
            "6000",
            "--seconds",
            "1.0",
            "--dump-every",
            "0.5",
        ],
    );
}

/// A show of water and jelly bodies with touch on, recorded under one path,
/// replays to the same last picture under every other.
#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_recording_replays_the_same_under_every_path() {
    let base = scratch("replay");
    let rec = base.join("rec");
    let live = base.join("live");
    let last = "frame_00180.png";
    for solver in ["wcsph", "flip"] {
        std::fs::remove_dir_all(&rec).ok();
        let record_path = Path::compiled()[0];
        let args = [
            "render",
            "--source",
            "demo",
            "--mode",
            "mixed",
            "--frames",
            "180",
            "--every",
            "180",
            "--size",
            "160x112",
            "--set",
            "show.spawn_interval=0.8",
            "--set",
            "show.touch=true",
            "--set",
            &format!("sph.solver={solver}"),
            "--out",
            live.to_str().unwrap(),
            "--record",
            rec.to_str().unwrap(),
        ];
        let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
            .env(ENV, record_path.name())
            .args(args)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(out.status.success(), "{text}");
        let want = std::fs::read(live.join(last)).unwrap();
        for &path in Path::compiled() {
            let out_dir = base.join(format!("replay-{solver}-{path}"));
            let text = run(
                path,
                &[
                    "replay",
                    rec.to_str().unwrap(),
                    "--every",
                    "180",
                    "--size",
                    "160x112",
                    "--out",
                    out_dir.to_str().unwrap(),
                ],
            );
            assert!(text.contains("replayed 180 frames"), "{text}");
            let got = std::fs::read(out_dir.join(last)).unwrap();
            assert!(
                got == want,
                "{solver}: recorded under {record_path}, the replay under {path} differs"
            );
        }
    }
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn a_path_that_is_not_there_is_refused_by_name() {
    for (value, says) in [
        ("avx512", "no AVX-512 path"),
        ("neon", "RUTSUBO_SIMD=\"neon\": not a vector path"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
            .env(ENV, value)
            .args(["print-config"])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{value} accepted");
        assert!(text.contains(says), "{value}: {text}");
    }
}
