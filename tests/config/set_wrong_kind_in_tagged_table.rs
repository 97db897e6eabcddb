//! Regression: `--set springs.stiffness.frequency_hz=true` was rejected with
//! "invalid type: boolean `true`, expected f32 in `springs.stiffness`", which
//! names the table but not the key that was wrong (found by the property
//! tests in `bad_input.rs`). `--set` now checks the kind of the new value
//! against the default's and names the key and the kind it expects.

use rutsubo::Config;

fn error(set: &str) -> String {
    Config::load(None, &[set.to_string()])
        .expect_err(set)
        .to_string()
}

#[test]
fn a_wrong_kind_inside_an_enum_table_names_the_key() {
    let e = error("springs.stiffness.frequency_hz=true");
    assert!(
        e.contains("springs.stiffness.frequency_hz") && e.contains("expected a number"),
        "{e}"
    );
    let e = error("show.particle_cap=2.5");
    assert!(
        e.contains("show.particle_cap") && e.contains("whole number"),
        "{e}"
    );
    let e = error("sph.gravity=[0.0]");
    assert!(
        e.contains("sph.gravity") && e.contains("same length"),
        "{e}"
    );
}

#[test]
fn integers_are_accepted_where_floats_are_expected_also_in_vectors() {
    let c = Config::load(
        None,
        &["sph.gravity=[0, -2]".into(), "sph.wcsph.viscosity=3".into()],
    )
    .expect("integers for floats");
    assert_eq!(c.sph.gravity.to_array(), [0.0, -2.0]);
    assert_eq!(c.sph.wcsph.viscosity, 3.0);
}
