//! B switched the segmenter to a calibrated background but the show's config
//! still said white-wall, so the next reload that touched any capture key
//! silently undid it (and a reload undid M's mirror the same way). The
//! show's config now holds that state, and a reload changes it only when the
//! file itself changed the key.

use capture::Segmentation;
use rutsubo::{CaptureMode, Config, Show};

fn show() -> Show {
    Show::new(
        Config::default(),
        Box::new(capture::DemoSource::default()),
        None,
        CaptureMode::Inline,
    )
}

#[test]
fn a_reload_touching_capture_keeps_the_background_that_b_calibrated() {
    let mut show = show();
    show.recalibrate();
    assert_eq!(show.config().capture.segmentation, Segmentation::Calibrated);
    // The file (still white-wall) changes another capture key.
    let mut edited = Config::default();
    edited.capture.threshold = 0.6;
    show.apply_config(edited);
    assert_eq!(show.config().capture.threshold, 0.6);
    assert_eq!(
        show.config().capture.segmentation,
        Segmentation::Calibrated,
        "the reload undid B"
    );
}

#[test]
fn a_reload_keeps_the_mirror_that_m_toggled() {
    let mut show = show();
    let before = show.config().capture.mirror;
    show.toggle_mirror();
    let mut edited = Config::default();
    edited.capture.threshold = 0.6;
    show.apply_config(edited);
    assert_eq!(show.config().capture.mirror, !before, "the reload undid M");
}

#[test]
fn a_reload_that_changes_the_background_key_itself_is_followed() {
    let mut show = show();
    show.recalibrate();
    // The file says calibrated, then white-wall: the second edit is the
    // operator's word and wins over the earlier B.
    let mut calibrated = Config::default();
    calibrated.capture.segmentation = Segmentation::Calibrated;
    show.apply_config(calibrated);
    assert_eq!(show.config().capture.segmentation, Segmentation::Calibrated);
    show.apply_config(Config::default());
    assert_eq!(show.config().capture.segmentation, Segmentation::WhiteWall);
}
