//! The solver seam moved each method's keys into its section (`[sph.wcsph]`,
//! `[sph.flip]`), and `capture.background` became `capture.segmentation`; a config or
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

#[test]
fn a_moved_key_in_a_config_file_names_the_file_and_its_new_place() {
    let dir = std::env::temp_dir().join(format!("rutsubo-moved-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "[sph]\npressure_stiffness = 80.0\n",
            "sph.pressure_stiffness",
            "moved to sph.wcsph.pressure_stiffness",
        ),
        (
            "[sph]\nviscosity = 3.0\n",
            "sph.viscosity",
            "moved to sph.wcsph.viscosity",
        ),
        (
            "[sph]\njelly_density = 1.4\n",
            "sph.jelly_density",
            "moved to sph.flip.jelly_density",
        ),
        (
            "[sph.time_stepping]\ncfl = 0.4\n",
            "sph.time_stepping.cfl",
            "moved to sph.wcsph.cfl (sound) or sph.flip.cfl (flow)",
        ),
        (
            "[capture]\nbackground = \"calibrated\"\n",
            "capture.background",
            "moved to capture.segmentation",
        ),
    ];
    for (k, (text, key, hint)) in cases.into_iter().enumerate() {
        let path = dir.join(format!("old-{k}.toml"));
        std::fs::write(&path, text).unwrap();
        let msg = Config::load(Some(&path), &[])
            .expect_err("moved key")
            .to_string();
        assert!(
            msg.starts_with(&path.display().to_string())
                && msg.contains(&format!("unknown key `{key}`"))
                && msg.contains(hint),
            "{msg}"
        );
    }
    // The key in its new place loads.
    let path = dir.join("new.toml");
    std::fs::write(&path, "[sph.wcsph]\npressure_stiffness = 80.0\n").unwrap();
    let ok = Config::load(Some(&path), &[]).expect("new key");
    assert_eq!(ok.sph.wcsph.pressure_stiffness, 80.0);
    std::fs::remove_dir_all(&dir).ok();
}
