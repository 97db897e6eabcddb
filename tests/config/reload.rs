//! Live tuning: a config file saved while the show runs is taken at once
//! (solver and show settings without a clear, a new tank with one), a bad
//! edit is refused with the key named and the show goes on as it was.

use rutsubo::config::ConfigWatch;
use rutsubo::{CaptureMode, Config, Show};
use std::time::{Duration, SystemTime};

fn write(path: &std::path::Path, text: &str, age: u64) {
    std::fs::write(path, text).unwrap();
    // Distinct modification times even within one clock tick.
    let at = SystemTime::now() - Duration::from_secs(age);
    std::fs::File::options()
        .write(true)
        .open(path)
        .unwrap()
        .set_modified(at)
        .unwrap();
}

#[test]
fn a_saved_config_reaches_the_running_show() {
    let path = std::env::temp_dir().join(format!("rutsubo-reload-{}.toml", std::process::id()));
    write(&path, "[sph.wcsph]\nviscosity = 2.0\n", 30);
    let config = Config::load(Some(&path), &[]).unwrap();
    let mut show = Show::new(
        config,
        Box::new(capture::DemoSource::default()),
        None,
        CaptureMode::Inline,
    );
    let mut watch = ConfigWatch::new(&path, &["show.spawn_interval=1.0".into()], Duration::ZERO);
    assert!(watch.poll().is_none(), "nothing changed yet");
    for f in 0..240 {
        show.frame(f as f64 / 60.0);
    }
    let before = show.particles().len();
    assert!(before > 0);

    // A softer look: applies without a clear, and the --set stays on top.
    write(
        &path,
        "[sph.wcsph]\nviscosity = 5.0\n[capture]\ncols = 32\nrows = 48\n",
        20,
    );
    let c = watch.poll().expect("a change").expect("a good file");
    assert_eq!(c.show.spawn_interval, 1.0);
    assert!(!show.apply_config(c));
    show.frame(4.0);
    assert_eq!(show.config().sph.wcsph.viscosity, 5.0);
    assert!(show.particles().len() >= before, "nothing was cleared");
    // The capture grid follows from the next camera frame.
    for f in 241..300 {
        show.frame(f as f64 / 60.0);
    }
    assert_eq!((show.silhouette().cols, show.silhouette().rows), (32, 48));

    // A bad edit: refused, naming the key; the show keeps its config.
    write(&path, "[sph.wcsph]\nviscosity = -1.0\n", 10);
    let e = watch
        .poll()
        .expect("a change")
        .expect_err("a bad value")
        .to_string();
    assert!(e.contains("sph.wcsph.viscosity"), "{e}");
    assert_eq!(show.config().sph.wcsph.viscosity, 5.0);

    // A new tank: the particles in the old one cannot stay.
    write(&path, "[sph.tank]\nwidth = 2.0\nheight = 1.5\n", 0);
    let c = watch.poll().expect("a change").expect("a good file");
    assert!(show.apply_config(c));
    let stats = show.frame(5.0).clone();
    assert_eq!(stats.cleared, Some("new tank or particle size"));
    assert!(
        show.particles()
            .pos()
            .iter()
            .all(|p| p.x <= 2.0 && p.y <= 1.5)
    );
    std::fs::remove_file(&path).unwrap();
}
