//! The styles on a settled pool as the show draws it (1280 x 720, the
//! show's particle size): `liquid` leaves no gaps inside the water, while
//! the paper's `hexagons` show the tank between their particles.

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
        solver.step_frame_with(&mut particles, &params, 1.0 / 60.0, &mut ());
    }
    let s = params.particle_spacing;
    let mut instances = Vec::new();
    rutsubo::view::push_particles(&particles, config.show.particle_radius * s, &mut instances);
    // The inside: two spacings from the walls and from the lowest surface
    // of any 10 cm column (the pool's own waves stay out).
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
