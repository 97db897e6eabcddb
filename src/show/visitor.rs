//! The show's own jelly case, measured: the demo's whole visitor spawned
//! as jelly where the show spawns it, falling onto the empty tank floor
//! (`visitor-drop`) or into a pool deep enough to swim in
//! (`visitor-splash`). `rutsubo simulate --scenario visitor-drop` runs it;
//! the tests hold the body to what the show needs of it (links and picture
//! kept, a visible squash and spring back).

use sph_core::{Material, Particles, scenario};

use crate::show::pictures::Pictures;
use crate::show::placement;
use crate::show::tank::Tank;
use crate::{CaptureMode, Config, Show};

/// Which of the two.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VisitorScene {
    /// Onto the empty floor.
    Drop,
    /// Into a pool [`POOL_DEPTH`] deep.
    Splash,
}

/// The pool of `visitor-splash` [m]: deeper than the visitor is tall.
pub const POOL_DEPTH: f32 = 1.0;

/// Frames after landing at which the body's height is judged against its
/// height at rest: 1.5 s.
const SETTLE_FRAMES: usize = 90;

impl VisitorScene {
    /// The scenario's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            VisitorScene::Drop => "visitor-drop",
            VisitorScene::Splash => "visitor-splash",
        }
    }

    /// The scene `name` names, if it is one of these.
    pub fn parse(name: &str) -> Option<Self> {
        [VisitorScene::Drop, VisitorScene::Splash]
            .into_iter()
            .find(|s| s.name() == name)
    }
}

/// What a run of a visitor scene measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VisitorRun {
    /// The body's particles.
    pub particles: usize,
    /// Links at spawn, and at the end.
    pub links: usize,
    pub links_kept: usize,
    /// The picture's triangles at spawn, and at the end.
    pub triangles: usize,
    pub triangles_kept: usize,
    /// The body's length head to feet [m] ([`Figure::measure`]) at spawn and after
    /// each frame.
    pub lengths: Vec<f32>,
    /// Its length at rest on the floor [m] (the same body set down there,
    /// after 1.5 s).
    pub rest: f32,
    /// The frame it landed in (its lowest particle within a spacing of the
    /// floor or the pool's surface), if it did.
    pub landed: Option<usize>,
    /// Frames and substeps stepped.
    pub frames: u64,
    pub substeps: u64,
    /// Wall time of the stepping [s].
    pub wall_s: f64,
    /// The method that ran (for `auto`, its choice; `flip` where the GPU
    /// asked for was not to be had).
    pub ran: sph_core::SolverKind,
}

impl VisitorRun {
    /// The body's least length after landing, over its length at spawn.
    pub fn lowest(&self) -> f32 {
        let from = self.landed.unwrap_or(0);
        let low = self.lengths[from..]
            .iter()
            .copied()
            .fold(f32::MAX, f32::min);
        low / self.lengths[0]
    }

    /// Its height [`SETTLE_FRAMES`] after landing over its height at rest.
    pub fn settled(&self) -> f32 {
        let at = self.landed.unwrap_or(0) + SETTLE_FRAMES;
        self.lengths[at.min(self.lengths.len() - 1)] / self.rest
    }

    /// The lengths [m] at the turns of its wobble after landing (least,
    /// greatest, least, ...), each turn at least 1% of the rest height from
    /// the last: the squash and the rebounds.
    pub fn turns(&self) -> Vec<f32> {
        let from = self.landed.unwrap_or(0);
        let h = &self.lengths[from..];
        let tol = 0.01 * self.rest;
        let mut turns = Vec::new();
        let (mut falling, mut extreme) = (true, h[0]);
        for &y in &h[1..] {
            if falling {
                if y < extreme {
                    extreme = y;
                } else if y > extreme + tol {
                    turns.push(extreme);
                    (falling, extreme) = (false, y);
                }
            } else if y > extreme {
                extreme = y;
            } else if y < extreme - tol {
                turns.push(extreme);
                (falling, extreme) = (true, y);
            }
        }
        turns
    }

    /// The `summary:` line of `rutsubo simulate`.
    pub fn summary(&self, scene: VisitorScene) -> String {
        let turns: Vec<String> = self
            .turns()
            .iter()
            .take(6)
            .map(|t| format!("{t:.3}"))
            .collect();
        format!(
            "summary: scenario={} particles={} links={} links_kept={} triangles={} triangles_kept={} \
             lowest={:.3} settled={:.3} rest_m={:.3} turns_m={} frames={} substeps={} wall_s={:.3} ms_per_frame={:.2}",
            scene.name(),
            self.particles,
            self.links,
            self.links_kept,
            self.triangles,
            self.triangles_kept,
            self.lowest(),
            self.settled(),
            self.rest,
            turns.join("/"),
            self.frames,
            self.substeps,
            self.wall_s,
            1e3 * self.wall_s / self.frames.max(1) as f64,
        )
    }
}

/// The demo frame [`demo_visitor`] takes: its first visitor whole, walking
/// in, 2.8 s into the demo, just before the second one comes into view
/// (1,202 cells).
const WHOLE_VISITOR_FRAME: u32 = 168;

/// The demo's first visitor, whole, as the show's capture makes it (the
/// show's silhouette of [`WHOLE_VISITOR_FRAME`]).
fn demo_visitor(config: &Config) -> capture::Silhouette {
    let mut config = config.clone();
    config.show.touch = false;
    config.show.spawn = crate::SpawnPolicy::Key;
    let mut show = Show::new(
        config,
        Box::new(capture::DemoSource::default()),
        None,
        CaptureMode::Inline,
    );
    for f in 0..=WHOLE_VISITOR_FRAME {
        show.frame(f64::from(f) / 60.0);
    }
    show.silhouette().clone()
}

/// A tank holding `sil` as one jelly body, spawned as the show spawns it,
/// or lowered onto the floor (`on_floor`), over `pool` when there is one;
/// with the body's id and its picture.
fn tank_with_body(
    config: &Config,
    sil: &capture::Silhouette,
    pool: Option<Particles>,
    on_floor: bool,
) -> (Tank, u32, Pictures) {
    let sph = &config.sph;
    let mut tank = Tank::new(sph, config.springs, config.show.particle_cap + 4096);
    tank.set_threads(config.show.threads);
    if let Some(pool) = pool {
        tank.load(pool, sph);
    }
    let mut body = placement::body(sil, sph, config.show.spawn_margin);
    if on_floor {
        let low = body.iter().map(|p| p.pos.y).fold(f32::MAX, f32::min);
        for p in &mut body {
            p.pos.y -= low - 0.5 * sph.particle_spacing;
        }
    }
    let id = tank.spawn(body, &placement::cells(sil), Material::Jelly, sph);
    let mut pictures = Pictures::default();
    if let Some(made) = Pictures::cut_out(sil) {
        pictures.keep(id, made, (sil.cols, sil.rows));
    }
    (tank, id, pictures)
}

/// Rows of the picture grid at each end of a body whose centroids
/// [`Figure::measure`] measures its length between: 8 cm (the head, the
/// feet).
const END_ROWS: u16 = 8;

/// The largest piece of body `id` that its links join (a silhouette may
/// hold a sliver of a second visitor walking in), by its cells of the
/// picture grid, which follow the particles in the tank.
struct Figure {
    id: u32,
    cells: std::collections::HashSet<[u16; 2]>,
    /// Its top and bottom rows of the picture grid.
    rows: (u16, u16),
}

impl Figure {
    fn new(tank: &mut Tank, id: u32) -> Self {
        let pieces = tank.linked_pieces();
        let body = tank.particles().body();
        let main = pieces
            .iter()
            .filter(|p| p.first().is_some_and(|&i| body[i as usize] == id))
            .max_by_key(|p| p.len());
        let cells: std::collections::HashSet<[u16; 2]> = main
            .into_iter()
            .flatten()
            .map(|&i| tank.lattice()[i as usize])
            .collect();
        let top = cells.iter().map(|c| c[1]).min().unwrap_or(0);
        let bottom = cells.iter().map(|c| c[1]).max().unwrap_or(0);
        Self {
            id,
            cells,
            rows: (top, bottom),
        }
    }

    /// Its length [m] along itself, head to feet: the distance between the
    /// centroids of its top and bottom [`END_ROWS`] rows, whichever way it
    /// lies (a tall body that topples keeps its length; a squash shortens
    /// it); and its lowest particle's height [m].
    fn measure(&self, tank: &Tank) -> (f32, f32) {
        let p = tank.particles();
        let (top, bottom) = self.rows;
        let (mut head, mut feet) = ((sph_core::Vec2::ZERO, 0.0), (sph_core::Vec2::ZERO, 0.0));
        let mut low = f32::MAX;
        for ((q, cell), b) in p.pos().iter().zip(tank.lattice()).zip(p.body()) {
            if *b != self.id || !self.cells.contains(cell) {
                continue;
            }
            low = low.min(q.y);
            if cell[1] < top + END_ROWS {
                head = (head.0 + *q, head.1 + 1.0);
            }
            if cell[1] + END_ROWS > bottom {
                feet = (feet.0 + *q, feet.1 + 1.0);
            }
        }
        ((head.0 / head.1 - feet.0 / feet.1).length(), low)
    }
}

/// Runs `scene` for `seconds` of show time with `config`'s solver and
/// springs (its mode and touch are not used: the body is jelly, and no
/// shadow stands in the tank).
pub fn run(
    config: &Config,
    scene: VisitorScene,
    seconds: f32,
    mut each_frame: impl FnMut(usize, &Tank),
) -> VisitorRun {
    let sil = demo_visitor(config);
    let sph = &config.sph;
    let dt = config.show.frame_dt;
    let s = sph.particle_spacing;
    // Its height at rest: the same body set on the floor, after 1.5 s.
    let (mut lying, id, _) = tank_with_body(config, &sil, None, true);
    let figure = Figure::new(&mut lying, id);
    for _ in 0..SETTLE_FRAMES {
        lying.step(sph, dt, None);
    }
    let rest = figure.measure(&lying).0;
    drop(lying);

    let pool = (scene == VisitorScene::Splash).then(|| scenario::settled_tank(sph, POOL_DEPTH));
    let floor = if pool.is_some() { POOL_DEPTH } else { 0.0 };
    let (mut tank, id, mut pictures) = tank_with_body(config, &sil, pool, false);
    let mut run = VisitorRun {
        particles: tank.particles().body().iter().filter(|b| **b == id).count(),
        links: tank.springs().links().len(),
        triangles: pictures.build(&tank),
        rest,
        ..Default::default()
    };
    let figure = Figure::new(&mut tank, id);
    run.lengths.push(figure.measure(&tank).0);
    let frames = (seconds / dt).round().max(1.0) as usize;
    let start = std::time::Instant::now();
    for f in 0..frames {
        let report = tank.step(sph, dt, None);
        run.frames += 1;
        run.substeps += u64::from(report.substeps);
        each_frame(f + 1, &tank);
        let (height, low) = figure.measure(&tank);
        run.lengths.push(height);
        if run.landed.is_none() && low <= floor + s {
            run.landed = Some(f + 1);
        }
    }
    run.wall_s = start.elapsed().as_secs_f64();
    run.ran = tank.solver_kind();
    pictures.follow(&tank);
    run.links_kept = tank.springs().links().len();
    run.triangles_kept = pictures.build(&tank);
    run
}
