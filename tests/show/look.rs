//! The styles as the show draws them (1280 x 720, the show's particle
//! size): on a settled pool `liquid` leaves no gaps inside the water, while
//! the paper's `hexagons` show the tank between their particles; a falling
//! jelly visitor carries its picture in the `picture` style.

use render::{DrawStyle, Gpu, Offscreen, ViewStyle};
use sph_core::{Params, Solver};

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn liquid_leaves_no_gaps_inside_a_settled_pool() {
    let config = rutsubo::Config::default();
    let params: Params = config.sph;
    // A pool 40 cm deep, settled for 2 s at FLIP's real gravity.
    let mut particles = sph_core::scenario::settled_tank(&params, 0.4);
    let mut solver = Solver::for_params(&params);
    for _ in 0..120 {
        solver.step_frame(&mut particles, &params, 1.0 / 60.0);
    }
    let s = params.particle_spacing;
    let mut instances = Vec::new();
    rutsubo::show::view::push_particles(
        &particles,
        config.show.particle_radius * s,
        &mut instances,
    );
    // The inside: two spacings from the walls and from the lowest surface
    // of any 10 cm column (the pool's own waves stay out)).
    let (w, h) = (params.tank.width, params.tank.height);
    let columns = (w / 0.1).ceil() as usize;
    let mut tops = vec![0.0f32; columns];
    for p in particles.pos() {
        let c = ((p.x / 0.1) as usize).min(columns - 1);
        tops[c] = tops[c].max(p.y);
    }
    let surface = tops.iter().copied().fold(f32::MAX, f32::min);
    assert!(surface > 0.3, "the pool's surface lies at {surface} m");
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("no adapter: {e}"));
    let mut pipeline = Offscreen::pipeline(&gpu);
    let target = Offscreen::new(&gpu, 1280, 720);
    // The tank 3.84 x 2.56 m letterboxed into 1280 x 720: 281.25 px per metre.
    let scale = (1280.0 / w).min(720.0 / h);
    let left = 0.5 * (1280.0 - w * scale);
    let mut water = |style| {
        let view = ViewStyle {
            style,
            ..config.view
        };
        let img = target
            .render(&gpu, &mut pipeline, [w, h], &view, &instances)
            .unwrap();
        let bg = view.background.map(|c| (c * 255.0).round() as u8);
        let (mut inside, mut wet) = (0, 0);
        for (x, y, p) in img.enumerate_pixels() {
            let tx = (x as f32 + 0.5 - left) / scale;
            let ty = (720.0 - y as f32 - 0.5) / scale;
            if tx > 2.0 * s && tx < w - 2.0 * s && ty > 2.0 * s && ty < surface - 2.0 * s {
                inside += 1;
                wet += usize::from(p.0[..3] != bg[..3]);
            }
        }
        wet as f64 / inside as f64
    };
    let (hexagons, liquid) = (water(DrawStyle::Hexagons), water(DrawStyle::Liquid));
    eprintln!(
        "{} particles; water inside the pool: hexagons {:.2}%, liquid {:.3}%",
        particles.len(),
        100.0 * hexagons,
        100.0 * liquid
    );
    assert!(
        liquid >= 0.99,
        "liquid: {:.3}% of the pool's inside is water",
        100.0 * liquid
    );
    assert!(
        hexagons < 0.99,
        "hexagons: {:.3}% water, no gaps",
        100.0 * hexagons
    );
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");
}

/// The `picture` style on the demo: a jelly visitor just spawned is drawn
/// as its picture (the frame it was cut from, at the demo's resolution),
/// where the `liquid` style draws a blur of its colours; falling, the
/// picture stays on every triangle. Torn links and their triangles:
/// `pictures::tests`.
#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_jelly_body_is_drawn_as_its_picture_and_carries_it_as_it_falls() {
    let mut config = rutsubo::Config::default();
    config.show.mode = rutsubo::Mode::Jelly;
    config.show.spawn = rutsubo::SpawnPolicy::Key;
    config.show.touch = false;
    let source = Box::new(capture::DemoSource::default());
    let mut show = rutsubo::Show::new(config, source, None, rutsubo::CaptureMode::Inline);
    // The spawn key once a whole visitor stands in the frame.
    let mut f = 0;
    while show.spawns() == 0 {
        assert!(f < 900, "no visitor came in 15 s of the demo");
        if show.silhouette().cells.len() > 1200 {
            show.request_spawn();
        }
        show.frame(f as f64 / 60.0);
        f += 1;
    }
    let at_spawn = show.pictures().triangles();
    assert!(at_spawn > 1000, "{at_spawn} triangles on a visitor's body");
    assert_eq!(show.pictures().len(), 1, "the body's picture is kept");

    // What each pixel of the body should show: the picture, read at the
    // place of the lattice the pixel lies on. The body has not deformed
    // yet (one frame of uniform fall), so that place is linear in the pixel.
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("no adapter: {e}"));
    let mut pipeline = Offscreen::pipeline(&gpu);
    let (w, h) = (1280u32, 720u32);
    let target = Offscreen::new(&gpu, w, h);
    let c = show.config().clone();
    let (tw, th, s) = (c.sph.tank.width, c.sph.tank.height, c.sph.particle_spacing);
    let scale = (w as f32 / tw).min(h as f32 / th);
    let left = 0.5 * (w as f32 - tw * scale);
    let slot = show.pictures().slots()[0];
    let [_, _, pw, ph] = slot.rect;
    let (cols, rows) = (show.silhouette().cols as f32, show.silhouette().rows as f32);
    let (p0, [c0, r0]) = (show.particles().pos()[0], show.tank().lattice()[0]);
    // Tank place of the centre of cell (0, 0).
    let (x0, y0) = (p0.x - f32::from(c0) * s, p0.y + f32::from(r0) * s);
    let lattice = show.tank().lattice().to_vec();
    let (cmin, cmax) = lattice
        .iter()
        .fold((u16::MAX, 0), |(a, b), l| (a.min(l[0]), b.max(l[0])));
    let (rmin, rmax) = lattice
        .iter()
        .fold((u16::MAX, 0), |(a, b), l| (a.min(l[1]), b.max(l[1])));
    let want = |x: u32, y: u32| -> Option<[u8; 3]> {
        let tx = (x as f32 + 0.5 - left) / scale;
        let ty = (h as f32 - y as f32 - 0.5) / scale;
        let (u, v) = ((tx - x0) / s, (y0 - ty) / s);
        let inside = u > f32::from(cmin)
            && u < f32::from(cmax)
            && v > f32::from(rmin)
            && v < f32::from(rmax);
        let (qx, qy) = ((u + 0.5) / cols * pw as f32, (v + 0.5) / rows * ph as f32);
        if !inside || qx < 1.0 || qy < 1.0 || qx >= pw as f32 - 1.0 || qy >= ph as f32 - 1.0 {
            return None;
        }
        // Well inside the cut-out: the pixel and its neighbours opaque.
        let at = |dx: i32, dy: i32| {
            let (px, py) = ((qx as i32 + dx) as u32, (qy as i32 + dy) as u32);
            let i = ((py * pw + px) * 4) as usize;
            [
                slot.rgba[i],
                slot.rgba[i + 1],
                slot.rgba[i + 2],
                slot.rgba[i + 3],
            ]
        };
        let around = [(-1, -1), (1, -1), (-1, 1), (1, 1), (0, 0)];
        around
            .iter()
            .all(|&(dx, dy)| at(dx, dy)[3] == 255)
            .then(|| {
                let p = at(0, 0);
                [p[0], p[1], p[2]]
            })
    };
    let mut error = |style| {
        let view = ViewStyle { style, ..c.view };
        show.set_pictures(&gpu, &mut pipeline);
        let img = target
            .render(&gpu, &mut pipeline, [tw, th], &view, show.instances())
            .unwrap();
        let (mut sum, mut n) = (0u64, 0u64);
        for (x, y, p) in img.enumerate_pixels() {
            if let Some(q) = want(x, y) {
                sum += (0..3)
                    .map(|k| p.0[k].abs_diff(q[k]) as u64)
                    .max()
                    .unwrap_or(0);
                n += 1;
            }
        }
        (sum as f64 / n.max(1) as f64, n)
    };
    let ((picture, n), (liquid, _)) = (error(DrawStyle::Picture), error(DrawStyle::Liquid));
    eprintln!(
        "{at_spawn} triangles, {n} pixels of the body compared: mean error against its picture: picture style {picture:.1}, liquid {liquid:.1} levels"
    );
    assert!(n > 5000, "only {n} pixels compared");
    // The picture is sampled between its own pixels (filtered) and the
    // body has moved a frame: a few levels; the liquid's blur of the
    // colours misses every line of the picture.
    assert!(
        picture < 12.0,
        "the picture style is {picture:.1} levels off its picture"
    );
    assert!(
        picture < 0.5 * liquid,
        "picture {picture:.1} against liquid {liquid:.1}: no closer to the visitor"
    );
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");

    // A third of a second: falling, the picture moves with the body, whole.
    for _ in 0..20 {
        show.frame(f as f64 / 60.0);
        f += 1;
    }
    let falling = show.pictures().triangles();
    assert_eq!(falling, at_spawn, "triangles lost in free fall");
}
