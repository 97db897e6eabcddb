//! The solver seam moved WCSPH's keys into `[sph.wcsph]`; a config or
//! `--set` of an earlier version must say where a key went, not just that it
//! is unknown.

use rutsubo::Config;

#[test]
fn a_moved_key_names_its_new_place() {
    let err = Config::load(None, &["sph.pressure_stiffness=80".into()]).expect_err("moved key");
    let msg = err.to_string();
    assert!(
        msg.contains("unknown key") && msg.contains("sph.wcsph.pressure_stiffness"),
        "{msg}"
    );
    let ok = Config::load(None, &["sph.wcsph.pressure_stiffness=80".into()]).expect("new key");
    assert_eq!(ok.sph.wcsph.pressure_stiffness, 80.0);
}
