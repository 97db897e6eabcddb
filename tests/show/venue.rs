//! Any room: the real loop on folders of photographs (`assets/photos`). The
//! person rule spawns a body shaped like the person where someone is and
//! none where nobody is; the paper's white-wall rule, in rooms with no white
//! wall, spawns nearly the whole frame on both.

use capture::{ImageSequence, Segmentation, Segmenter, Silhouette};
use rutsubo::{CaptureMode, Config, Show};
use std::path::PathBuf;

fn folder(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/photos")
        .join(name)
}

/// Two seconds of the show on `name`'s photographs (one a second, the
/// first at once) under `rule`: the spawns, and the particles of the first
/// body as it appeared.
fn show_on(name: &str, rule: Segmentation) -> (u64, Option<usize>) {
    let mut config = Config::default();
    config.capture.segmentation = rule;
    config.show.spawn_interval = 0.5;
    let source = ImageSequence::open(&folder(name), 1.0).expect("the photographs");
    let mut show = Show::new(config, Box::new(source), None, CaptureMode::Inline);
    let mut first = None;
    for f in 0..120 {
        show.frame(f as f64 / 60.0);
        if first.is_none() && show.spawns() == 1 {
            first = Some(show.particles().len());
        }
    }
    (show.spawns(), first)
}

/// The first photograph of `name` (in the folder's order) segmented as
/// the show segments it.
fn first_silhouette(name: &str, rule: Segmentation) -> Silhouette {
    let mut source = ImageSequence::open(&folder(name), 1.0).expect("the photographs");
    let frame = capture::FrameSource::frame_at(&mut source, 0.0)
        .expect("a frame")
        .expect("a first frame");
    let mut params = Config::default().capture;
    params.segmentation = rule;
    let mut out = Silhouette::default();
    Segmenter::new(params)
        .process(&frame, &mut out)
        .expect("a good frame");
    out
}

#[test]
fn the_person_rule_spawns_people_and_nobody_where_the_white_wall_rule_spawns_the_room() {
    let cells = |s: &Silhouette| s.cells.len();
    let grid = {
        let c = Config::default().capture;
        (c.cols * c.rows) as usize
    };

    let (spawns, first) = show_on("people", Segmentation::Person);
    assert!(spawns >= 1, "no body from the people");
    // The first body is the first photograph's person: one particle a
    // cell of the person's mask, well short of the whole frame.
    let person = first_silhouette("people", Segmentation::Person);
    assert_eq!(first, Some(cells(&person)));
    assert!(
        cells(&person) < grid * 7 / 10,
        "{} of {grid} cells",
        cells(&person)
    );

    let (spawns, first) = show_on("nobody", Segmentation::Person);
    assert_eq!((spawns, first), (0, None), "a body from nobody");

    for name in ["people", "nobody"] {
        let (spawns, first) = show_on(name, Segmentation::WhiteWall);
        let n = first.expect("the white-wall rule spawns");
        assert!(
            spawns >= 1 && n > grid * 85 / 100,
            "{name}: {n} of {grid} cells"
        );
    }
}
