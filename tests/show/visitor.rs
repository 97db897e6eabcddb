//! The show's own jelly case: the demo's whole visitor (1,202 particles,
//! 4,169 links, 0.79 m) spawned where the show spawns it, falling about
//! 1.8 m onto the floor and into a pool, with each solver. It must land
//! whole (99% of its links and of its picture's triangles kept after 5 s),
//! squash visibly and spring back, and cost FLIP no extra substeps; the
//! drop under gpu-flip too.

use rutsubo::Config;
use rutsubo::show::visitor::{self, VisitorRun, VisitorScene};
use sph_core::SolverKind;

fn run(scene: VisitorScene, solver: SolverKind) -> VisitorRun {
    let mut config = Config::default();
    config.sph.solver = solver;
    let run = visitor::run(&config, scene, 5.0, |_, _| {});
    eprintln!("{solver:?}: {}", run.summary(scene));
    run
}

/// What every landing keeps: links and triangles, and a whole number of
/// particles (none lost).
fn check_whole(run: &VisitorRun, what: &str) {
    assert_eq!(
        (run.particles, run.links),
        (1202, 4169),
        "{what}: not the demo's whole visitor"
    );
    assert!(
        run.links_kept as f32 >= 0.99 * run.links as f32,
        "{what}: {} of {} links kept",
        run.links_kept,
        run.links
    );
    assert!(
        run.triangles_kept as f32 >= 0.99 * run.triangles as f32,
        "{what}: {} of {} triangles kept",
        run.triangles_kept,
        run.triangles
    );
    assert!(run.landed.is_some(), "{what}: never landed");
}

/// A landing on the floor squashes the body by 10% or more, it is back
/// within 5% of its length at rest 1.5 s later, and it wobbles: at least
/// two rebounds (a least length, then a greatest, twice).
fn check_wobble(run: &VisitorRun, what: &str) {
    assert!(
        run.lowest() <= 0.9,
        "{what}: squashed only to {:.3} of its length",
        run.lowest()
    );
    assert!(
        (run.settled() - 1.0).abs() <= 0.05,
        "{what}: 1.5 s after landing at {:.3} of its length at rest",
        run.settled()
    );
    let turns = run.turns();
    assert!(turns.len() >= 4, "{what}: turns of its wobble {turns:?}");
}

#[test]
fn a_whole_visitor_lands_on_the_floor_whole_and_wobbles_back() {
    for solver in [SolverKind::Flip, SolverKind::Wcsph] {
        let run = run(VisitorScene::Drop, solver);
        let what = format!("{solver:?} drop");
        check_whole(&run, &what);
        check_wobble(&run, &what);
        if solver == SolverKind::Flip {
            // One substep a frame at rest, as with water alone; the fall
            // itself (6 m/s) asks for a second in some frames.
            let per_frame = run.substeps as f32 / run.frames as f32;
            assert!(per_frame <= 1.5, "{what}: {per_frame} substeps a frame");
        }
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_whole_visitor_lands_whole_under_gpu_flip_as_under_flip() {
    // The drop alone (1,202 particles, no pool: lavapipe's frames are slow),
    // held to what flip keeps.
    let run = run(VisitorScene::Drop, SolverKind::GpuFlip);
    assert_eq!(run.ran, SolverKind::GpuFlip, "the GPU's FLIP did not run");
    check_whole(&run, "GpuFlip drop");
    check_wobble(&run, "GpuFlip drop");
    let per_frame = run.substeps as f32 / run.frames as f32;
    assert!(
        per_frame <= 1.5,
        "GpuFlip drop: {per_frame} substeps a frame"
    );
}

#[test]
fn a_whole_visitor_falls_into_a_pool_whole() {
    for solver in [SolverKind::Flip, SolverKind::Wcsph] {
        let run = run(VisitorScene::Splash, solver);
        let what = format!("{solver:?} splash");
        check_whole(&run, &what);
        // The water takes the fall: no squash asked, but back to its shape.
        assert!(
            (run.settled() - 1.0).abs() <= 0.05,
            "{what}: 1.5 s after landing at {:.3} of its length at rest",
            run.settled()
        );
        if solver == SolverKind::Flip {
            let per_frame = run.substeps as f32 / run.frames as f32;
            assert!(per_frame <= 1.5, "{what}: {per_frame} substeps a frame");
        }
    }
}
