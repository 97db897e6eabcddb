//! The person rule on real photographs (`assets/photos`, public domain and
//! CC0): marked points that surely are a person and surely are not, no body
//! where nobody is, the paper's rule beside it, smoothing against flicker, a
//! failed frame, the finer grid.

use capture::{Frame, PixelizeParams, Segmentation, Segmenter, Silhouette};
use std::path::PathBuf;

fn photo(name: &str) -> Frame {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/photos")
        .join(name);
    let image = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    Frame {
        width: image.width(),
        height: image.height(),
        rgb: image.into_raw(),
    }
}

fn rule(segmentation: Segmentation) -> PixelizeParams {
    PixelizeParams {
        segmentation,
        // Columns as in the photograph, so the marks read left to right.
        mirror: false,
        ..Default::default()
    }
}

fn segment(params: PixelizeParams, frame: &Frame) -> Silhouette {
    let mut out = Silhouette::default();
    Segmenter::new(params)
        .process(frame, &mut out)
        .expect("a good frame");
    out
}

/// Whether the cell at `(x, y)`, fractions of the grid across and down,
/// is a visitor's.
fn marked(s: &Silhouette, (x, y): (f32, f32)) -> bool {
    let (col, row) = ((x * s.cols as f32) as u32, (y * s.rows as f32) as u32);
    s.cells.iter().any(|c| (c.col, c.row) == (col, row))
}

/// Points on the grid as fractions across and down.
type Points = &'static [(f32, f32)];

/// Points on the grid (the photograph's centred 2:3 crop) that surely show
/// the person, and that surely do not, read off the photographs.
const PEOPLE: [(&str, Points, Points); 3] = [
    (
        "people/astronaut.jpg",
        &[
            (0.40, 0.20),
            (0.45, 0.08),
            (0.25, 0.70),
            (0.10, 0.60),
            (0.45, 0.95),
        ],
        &[(0.05, 0.08), (0.85, 0.10), (0.92, 0.30), (0.70, 0.05)],
    ),
    (
        "people/camera.jpg",
        &[(0.45, 0.22), (0.35, 0.45), (0.20, 0.60), (0.30, 0.30)],
        &[
            (0.85, 0.15),
            (0.80, 0.85),
            (0.10, 0.10),
            (0.95, 0.50),
            (0.60, 0.95),
        ],
    ),
    (
        "people/grace-hopper.jpg",
        &[(0.50, 0.40), (0.50, 0.75), (0.30, 0.90), (0.50, 0.12)],
        &[(0.05, 0.10), (0.95, 0.30), (0.95, 0.10), (0.05, 0.45)],
    ),
];

const NOBODY: [&str; 5] = [
    "nobody/rocket.jpg",
    "nobody/coffee.jpg",
    "nobody/brick.jpg",
    "nobody/grass.jpg",
    "nobody/gravel.jpg",
];

#[test]
fn the_person_rule_finds_the_people_in_photographs() {
    for (name, person, room) in PEOPLE {
        let s = segment(rule(Segmentation::Person), &photo(name));
        assert!(s.present, "{name}: someone is there");
        let wrong: Vec<_> = person.iter().filter(|&&p| !marked(&s, p)).collect();
        assert!(
            wrong.is_empty(),
            "{name}: person points not marked: {wrong:?}"
        );
        let wrong: Vec<_> = room.iter().filter(|&&p| marked(&s, p)).collect();
        assert!(wrong.is_empty(), "{name}: room points marked: {wrong:?}");
        let share = s.cells.len() as f32 / (s.cols * s.rows) as f32;
        eprintln!("{name}: {:.0}% of the cells", share * 100.0);
    }
}

#[test]
fn photographs_with_nobody_give_no_body_where_the_white_wall_rule_takes_the_frame() {
    for name in NOBODY {
        let frame = photo(name);
        let person = segment(rule(Segmentation::Person), &frame);
        assert!(
            !person.present && person.cells.is_empty(),
            "{name}: {} cells",
            person.cells.len()
        );
        // The paper's rule on a room with no white wall: nearly all of it.
        let wall = segment(rule(Segmentation::WhiteWall), &frame);
        let share = wall.cells.len() as f32 / (wall.cols * wall.rows) as f32;
        assert!(
            wall.present && share > 0.85,
            "{name}: the white-wall rule took {share}"
        );
    }
    for (name, _, _) in PEOPLE {
        let wall = segment(rule(Segmentation::WhiteWall), &photo(name));
        let share = wall.cells.len() as f32 / (wall.cols * wall.rows) as f32;
        assert!(share > 0.85, "{name}: the white-wall rule took {share}");
    }
}

/// `frame` with every channel moved by up to `amount` either way, as a
/// camera's sensor noise moves it (a small xorshift, `seed` picks the noise).
fn noisy(frame: &Frame, amount: i32, seed: u64) -> Frame {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut out = frame.clone();
    for v in &mut out.rgb {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let d = (state % (2 * amount as u64 + 1)) as i32 - amount;
        *v = (i32::from(*v) + d).clamp(0, 255) as u8;
    }
    out
}

#[test]
fn the_outline_flickers_less_with_smoothing() {
    let person = photo("people/astronaut.jpg");
    let frames: Vec<Frame> = (0..12).map(|k| noisy(&person, 40, k)).collect();
    // Cells that change between frames of the same visitor, summed.
    let flicker = |smoothing: f32| {
        let mut seg = Segmenter::new(PixelizeParams {
            person_smoothing: smoothing,
            ..rule(Segmentation::Person)
        });
        let mut out = Silhouette::default();
        let mut changed = 0;
        for (k, frame) in frames.iter().enumerate() {
            seg.process(frame, &mut out).expect("a good frame");
            assert!(out.present);
            if k > 0 {
                changed += out.changed_cells;
            }
        }
        changed
    };
    let (raw, smoothed) = (flicker(0.0), flicker(0.5));
    eprintln!("changed cells over 11 frames: {raw} unsmoothed, {smoothed} smoothed");
    assert!(raw > 0, "the noise moves no cell: the check checks nothing");
    assert!(smoothed * 3 <= raw * 2, "{smoothed} against {raw}");
}

#[test]
fn a_bad_frame_leaves_the_mask_and_a_leaving_visitor_goes() {
    let person = photo("people/astronaut.jpg");
    let room = photo("nobody/brick.jpg");
    let bad = Frame {
        rgb: vec![0; 10],
        ..person.clone()
    };
    // With and without a frame that does not decode in between: the same
    // silhouettes, the smoothing carried on from the last good frame.
    let run = |frames: &[&Frame]| {
        let mut seg = Segmenter::new(rule(Segmentation::Person));
        frames
            .iter()
            .filter_map(|f| {
                let mut out = Silhouette::default();
                seg.process(f, &mut out).ok().map(|_| out.cells)
            })
            .collect::<Vec<_>>()
    };
    let with_bad = run(&[&person, &bad, &person, &room]);
    assert_eq!(with_bad.len(), 3, "the bad frame is refused");
    assert_eq!(with_bad, run(&[&person, &person, &room]));
    assert!(!with_bad[1].is_empty());
    // The visitor is gone in the frame they left (the body is no longer
    // sure to be a person), with or without smoothing.
    assert!(with_bad[2].is_empty(), "{} cells", with_bad[2].len());
}

#[test]
fn the_person_rule_works_on_the_finer_grid_and_mirrored() {
    let frame = photo("people/astronaut.jpg");
    let plain = segment(rule(Segmentation::Person), &frame);
    let fine = segment(
        PixelizeParams {
            cols: 256,
            rows: 384,
            ..rule(Segmentation::Person)
        },
        &frame,
    );
    let share = |s: &Silhouette| s.cells.len() as f32 / (s.cols * s.rows) as f32;
    assert!(fine.present);
    assert!(
        (share(&fine) - share(&plain)).abs() < 0.03,
        "{} against {}",
        share(&fine),
        share(&plain)
    );
    let mirrored = segment(
        PixelizeParams {
            mirror: true,
            ..rule(Segmentation::Person)
        },
        &frame,
    );
    assert_eq!(mirrored.cells.len(), plain.cells.len());
    assert!(plain.cells.iter().all(|c| marked(
        &mirrored,
        (
            1.0 - (c.col as f32 + 0.5) / 64.0,
            (c.row as f32 + 0.5) / 96.0
        )
    )));
}
