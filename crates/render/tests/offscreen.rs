//! Offscreen rendering on whatever adapter wgpu offers (lavapipe in CI):
//! pixels at centres, background far away, hexagon area, a golden image,
//! a growing instance buffer and resized targets.

use render::{Gpu, Offscreen, ParticleInstance, ViewStyle, layout_text};
use std::path::Path;

/// The GPU: the build found a driver (see the workspace's `build.rs`), or
/// these tests would be ignored.
fn gpu() -> Gpu {
    let gpu = Gpu::headless().unwrap_or_else(|e| panic!("no adapter: {e}"));
    eprintln!("adapter: {}", gpu.adapter_name());
    gpu
}

const STYLE: ViewStyle = ViewStyle {
    background: [0.0, 0.0, 0.0, 1.0],
    margin: [0.0, 0.0, 1.0, 1.0],
    outline: [1.0; 4],
    outline_width: 0.0,
};

fn px(img: &image::RgbaImage, x: u32, y: u32) -> [u8; 4] {
    img.get_pixel(x, y).0
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn known_particles_land_where_and_as_big_as_they_should() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let target = Offscreen::new(&gpu, 400, 300);
    // Tank 4 x 3 m on 400 x 300 px: 100 px per metre, y up.
    let parts = [
        ParticleInstance {
            pos: [1.0, 1.0],
            radius: 0.3,
            color: [255, 0, 0, 255],
        },
        ParticleInstance {
            pos: [3.0, 2.0],
            radius: 0.2,
            color: [10, 200, 30, 255],
        },
    ];
    let img = target
        .render(&gpu, &mut pipe, [4.0, 3.0], &STYLE, &parts)
        .unwrap();
    assert_eq!(
        px(&img, 100, 300 - 100),
        [255, 0, 0, 255],
        "centre of the red particle"
    );
    assert_eq!(
        px(&img, 300, 300 - 200),
        [10, 200, 30, 255],
        "centre of the green particle"
    );
    assert_eq!(
        px(&img, 200, 20),
        [0, 0, 0, 255],
        "background far from any particle"
    );
    let red = img.pixels().filter(|p| p.0 == [255, 0, 0, 255]).count() as f32;
    let hex = 1.5 * 3f32.sqrt() * 30.0 * 30.0;
    // Rasterisation at 30 px radius: edge pixels make ~2% difference.
    assert!(
        (red / hex - 1.0).abs() < 0.04,
        "red area {red} px, hexagon {hex} px"
    );
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_tank_is_letterboxed() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    // A square tank in a wide target: margins left and right.
    let img = Offscreen::new(&gpu, 300, 100)
        .render(&gpu, &mut pipe, [1.0, 1.0], &STYLE, &[])
        .unwrap();
    assert_eq!(px(&img, 10, 50), [0, 0, 255, 255], "left margin");
    assert_eq!(px(&img, 150, 50), [0, 0, 0, 255], "tank");
    assert_eq!(px(&img, 290, 50), [0, 0, 255, 255], "right margin");
}

fn scene() -> Vec<ParticleInstance> {
    (0..200)
        .map(|i| {
            let t = i as f32;
            ParticleInstance {
                pos: [
                    0.2 + (t * 0.37).fract() * 3.6,
                    0.2 + (t * 0.61).fract() * 2.6,
                ],
                radius: 0.04 + 0.06 * (t * 0.13).fract(),
                color: [
                    (i * 37 % 256) as u8,
                    (i * 91 % 256) as u8,
                    (i * 53 % 256) as u8,
                    255,
                ],
            }
        })
        .collect()
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn golden_image() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let style = ViewStyle::default();
    let img = Offscreen::new(&gpu, 320, 240)
        .render(&gpu, &mut pipe, [4.0, 3.0], &style, &scene())
        .unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let reference = dir.join("scene.png");
    if std::env::var_os("RUTSUBO_UPDATE_GOLDEN").is_some() {
        // Comparing the new reference with itself would prove nothing.
        img.save(&reference).unwrap();
        panic!(
            "wrote {}; run again without RUTSUBO_UPDATE_GOLDEN to test against it",
            reference.display()
        );
    }
    let want = image::open(&reference)
        .expect("tests/golden/scene.png (RUTSUBO_UPDATE_GOLDEN=1 writes it)")
        .to_rgba8();
    let mut diff = image::RgbaImage::new(img.width(), img.height());
    let mut total = 0u64;
    for (x, y, p) in img.enumerate_pixels() {
        let q = want.get_pixel(x, y);
        let d = (0..3)
            .map(|k| (p.0[k] as i32 - q.0[k] as i32).unsigned_abs())
            .max()
            .unwrap();
        total += d as u64;
        diff.put_pixel(x, y, image::Rgba([d.min(255) as u8, 0, 0, 255]));
    }
    let mean = total as f64 / (img.width() * img.height()) as f64;
    // Adapters may differ on which edge pixels a triangle covers; a mean
    // error of 1 level allows ~1% of pixels to flip while catching any real change.
    if mean > 1.0 {
        img.save(dir.join("scene.actual.png")).unwrap();
        diff.save(dir.join("scene.diff.png")).unwrap();
        panic!(
            "mean error {mean:.3} against {}; see scene.actual.png and scene.diff.png",
            reference.display()
        );
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_growing_buffer_and_resized_targets_render_correctly() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let one = [ParticleInstance {
        pos: [0.5, 0.5],
        radius: 0.1,
        color: [255, 255, 0, 255],
    }];
    let small = Offscreen::new(&gpu, 64, 64);
    let img = small
        .render(&gpu, &mut pipe, [1.0, 1.0], &STYLE, &one)
        .unwrap();
    assert_eq!(px(&img, 32, 32), [255, 255, 0, 255]);
    // 200,000 particles on a 500 x 400 lattice; the last one is magenta.
    let mut many: Vec<ParticleInstance> = (0..200_000)
        .map(|i| ParticleInstance {
            pos: [
                0.001 + (i % 500) as f32 * 0.002,
                0.001 + (i / 500) as f32 * 0.002,
            ],
            radius: 0.0012,
            color: [0, 128, 255, 255],
        })
        .collect();
    many.last_mut().unwrap().color = [255, 0, 255, 255];
    let big = Offscreen::new(&gpu, 500, 400);
    let img = big
        .render(&gpu, &mut pipe, [1.0, 0.8], &STYLE, &many)
        .unwrap();
    assert!(pipe.capacity() >= 200_000);
    assert_eq!(
        px(&img, 250, 200),
        [0, 128, 255, 255],
        "middle of the lattice"
    );
    assert_eq!(
        px(&img, 499, 0),
        [255, 0, 255, 255],
        "the 200,000th particle"
    );
    // Back to a small odd-sized target (row padding 4·33 → 256 bytes).
    let odd = Offscreen::new(&gpu, 33, 17);
    let img = odd
        .render(&gpu, &mut pipe, [1.0, 1.0], &STYLE, &one)
        .unwrap();
    assert_eq!(img.dimensions(), (33, 17));
    assert_eq!(px(&img, 16, 8), [255, 255, 0, 255]);
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_overlay_draws_readable_text_on_a_translucent_box() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let mut overlay = Offscreen::overlay(&gpu);
    let target = Offscreen::new(&gpu, 200, 100);
    let scale = 4;
    overlay.set_text(&["L"], scale);
    // A 1 x 1 tank in a 200 x 100 target: the left 50 px are blue margin.
    let img = target
        .render_with_overlay(&gpu, &mut pipe, Some(&mut overlay), [1.0, 1.0], &STYLE, &[])
        .unwrap();
    let rects = layout_text(&["L"], scale);
    // The box is translucent; the glyph runs are opaque.
    let text: Vec<_> = rects.iter().filter(|r| r.color[3] == 255).collect();
    assert!(!text.is_empty());
    // Opaque text lands exactly (alpha 1 blends to the source colour).
    let lit = |x: f32, y: f32| px(&img, x as u32, y as u32)[..3] == [235, 235, 235];
    for r in &text {
        let [x, y, w, h] = r.rect;
        assert!(lit(x + w / 2.0, y + h / 2.0), "text rect {:?}", r.rect);
    }
    // Every lit pixel belongs to a glyph run: their areas add up.
    let area: f32 = text.iter().map(|r| r.rect[2] * r.rect[3]).sum();
    let count = img.pixels().filter(|p| p.0[..3] == [235, 235, 235]).count();
    assert_eq!(count as f32, area);
    // "L", not its mirror image: the stem (font columns 1-2) is lit in the
    // middle of the glyph and column 5 is not.
    let (left, top, s) = (16.0, 16.0, scale as f32);
    assert!(lit(left + 1.5 * s, top + 3.5 * s));
    assert!(!lit(left + 5.5 * s, top + 3.5 * s));
    // Inside the box but off the glyph, the blue margin shows through at
    // (255 - 170) / 255 of its strength, within a level of rounding.
    let [r, g, b, _] = px(&img, 7, 7);
    assert_eq!((r, g), (0, 0));
    assert!((b as i32 - 85).abs() <= 1, "blended blue {b}");
    // Outside the box the picture is untouched.
    assert_eq!(px(&img, 30, 90), [0, 0, 255, 255]);
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");
}
