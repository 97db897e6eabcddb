//! Offscreen rendering on whatever adapter wgpu offers (lavapipe in CI):
//! pixels at centres, background far away, hexagon area, golden images of
//! each style, the liquid's gaps and colours, positions drawn from a buffer
//! on the device, a growing instance buffer and resized targets.

use render::{
    DrawStyle, Gpu, Offscreen, ParticleInstance, ParticlePipeline, PictureMesh, PictureSlot,
    ViewStyle, layout_text,
};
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
    style: DrawStyle::Hexagons,
    highlight: 0.0,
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

/// Whether `RUTSUBO_UPDATE_GOLDEN` asks for new references.
fn updating() -> bool {
    std::env::var_os("RUTSUBO_UPDATE_GOLDEN").is_some()
}

/// A test that wrote references fails: comparing a reference with itself
/// would prove nothing.
fn fail_if_updated() {
    assert!(
        !updating(),
        "wrote the references; run again without RUTSUBO_UPDATE_GOLDEN to test against them"
    );
}

/// Compares `img` with `tests/golden/{name}.png` by the mean over pixels of
/// the largest channel difference; writes `{name}.actual.png` and
/// `{name}.diff.png` beside it when that exceeds one level. With
/// `RUTSUBO_UPDATE_GOLDEN` set it writes the reference instead.
fn compare_with_golden(name: &str, img: &image::RgbaImage) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let reference = dir.join(format!("{name}.png"));
    if updating() {
        img.save(&reference).unwrap();
        eprintln!("wrote {}", reference.display());
        return;
    }
    let want = image::open(&reference)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (RUTSUBO_UPDATE_GOLDEN=1 writes it)",
                reference.display()
            )
        })
        .to_rgba8();
    assert_eq!(img.dimensions(), want.dimensions(), "{name}: size");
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
    // Adapters may differ on which edge pixels a triangle covers and in the
    // last bits of half floats; a mean error of 1 level allows ~1% of
    // pixels to flip while catching any real change.
    if mean > 1.0 {
        img.save(dir.join(format!("{name}.actual.png"))).unwrap();
        diff.save(dir.join(format!("{name}.diff.png"))).unwrap();
        panic!(
            "mean error {mean:.3} against {}; see {name}.actual.png and {name}.diff.png",
            reference.display()
        );
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn golden_image() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let style = ViewStyle {
        style: DrawStyle::Hexagons,
        ..ViewStyle::default()
    };
    let img = Offscreen::new(&gpu, 320, 240)
        .render(&gpu, &mut pipe, [4.0, 3.0], &style, &scene())
        .unwrap();
    compare_with_golden("scene", &img);
    fail_if_updated();
}

/// Particle spacing of [`pool`] [m] and its hexagons' radius, as the show
/// draws them (0.62 spacings).
const SPACING: f32 = 0.04;
const RADIUS: f32 = 0.62 * SPACING;
const RED: [u8; 4] = [230, 40, 30, 255];
const TEAL: [u8; 4] = [20, 170, 200, 255];

/// Two bodies of water side by side on a 4 x 3 m floor, the left red and
/// the right teal, meeting in the middle (their particles jittered as a
/// settled FLIP pool's are), a few drops above them, and a shadow (weight
/// 0) standing above the pool.
fn pool() -> Vec<ParticleInstance> {
    let mut out: Vec<ParticleInstance> = (0..36)
        .flat_map(|row| (0..12).map(move |col| (row, col)))
        .map(|(row, col)| ParticleInstance {
            pos: [1.2 + 0.25 * col as f32, 1.6 + 0.1 * row as f32],
            radius: 0.06,
            color: [90, 90, 110, 0],
        })
        .collect();
    for row in 0..25 {
        for col in 0..100 {
            let k = (row * 100 + col) as f32;
            let jitter = [(k * 0.618).fract() - 0.5, (k * 0.382).fract() - 0.5];
            let x = SPACING * (col as f32 + 0.5 + 0.3 * jitter[0]);
            let color = if col < 50 { RED } else { TEAL };
            out.push(ParticleInstance {
                pos: [x, SPACING * (row as f32 + 0.5 + 0.3 * jitter[1])],
                radius: RADIUS,
                color,
            });
        }
    }
    for (k, x) in [0.7f32, 1.9, 3.1].into_iter().enumerate() {
        out.push(ParticleInstance {
            pos: [x, 1.3 + 0.2 * k as f32],
            radius: RADIUS,
            color: [250, 220, 40, 255],
        });
    }
    out
}

fn styled(style: DrawStyle) -> ViewStyle {
    ViewStyle {
        style,
        ..ViewStyle::default()
    }
}

/// The [`pool`] with a pictured body lying squashed in it, its particles
/// after the pool's (drawn by the picture style alone), its picture handed
/// to `pipe`.
fn pictured_pool(gpu: &Gpu, pipe: &mut ParticlePipeline) -> Vec<ParticleInstance> {
    let picture = face(32, 48);
    let slot = slot_of(&picture, 1);
    let (w, h) = (picture.width(), picture.height());
    let body = lattice(
        8,
        12,
        |u, v| {
            [
                1.6 + 0.9 * u + 0.15 * (1.0 - v),
                0.3 + 1.2 * (1.0 - v) * (1.0 - 0.1 * u),
            ]
        },
        [w as f32 / 64.0, h as f32 / 64.0],
    );
    let mut instances = pool();
    let mesh = body.mesh(instances.len() as u32);
    instances.extend(&body.particles);
    pipe.set_pictures(&gpu.device, &gpu.queue, (64, 64), &[slot], mesh);
    instances
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn golden_images_of_each_style() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let target = Offscreen::new(&gpu, 320, 240);
    let instances = pictured_pool(&gpu, &mut pipe);
    for &style in DrawStyle::ALL {
        let img = target
            .render(&gpu, &mut pipe, [4.0, 3.0], &styled(style), &instances)
            .unwrap();
        compare_with_golden(&format!("pool-{}", style.name()), &img);
    }
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");
    fail_if_updated();
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn positions_on_the_device_draw_as_the_instances_own_and_do_not_cross() {
    use wgpu::util::DeviceExt;
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let target = Offscreen::new(&gpu, 320, 240);
    // The shadow first (its own positions), then the particles, whose
    // positions a buffer on the device holds as a solver leaves them.
    let instances = pictured_pool(&gpu, &mut pipe);
    let first = instances.iter().position(|i| i.color[3] == 255).unwrap();
    let positions: Vec<[f32; 2]> = instances[first..].iter().map(|i| i.pos).collect();
    let vertex = |device: &wgpu::Device, usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("solver positions"),
            contents: bytemuck::cast_slice(&positions),
            usage,
        })
    };
    let buffer = vertex(&gpu.device, wgpu::BufferUsages::VERTEX);
    // The CPU's copy of the particles elsewhere: only the device's are drawn.
    let mut stale = instances.clone();
    for i in &mut stale[first..] {
        i.pos = [0.1, 2.9];
    }
    let on = |buffer, all| render::Instances {
        all,
        positions: Some(render::DevicePositions {
            buffer,
            first,
            count: instances.len() - first,
        }),
    };
    for &style in DrawStyle::ALL {
        let view = styled(style);
        let own = target
            .render(&gpu, &mut pipe, [4.0, 3.0], &view, &instances)
            .unwrap();
        let before = pipe.bytes_written();
        let again = target
            .render(&gpu, &mut pipe, [4.0, 3.0], &view, &instances)
            .unwrap();
        let own_bytes = pipe.bytes_written() - before;
        let first_time = target
            .render(&gpu, &mut pipe, [4.0, 3.0], &view, on(&buffer, &stale))
            .unwrap();
        let before = pipe.bytes_written();
        let device = target
            .render(&gpu, &mut pipe, [4.0, 3.0], &view, on(&buffer, &stale))
            .unwrap();
        let device_bytes = pipe.bytes_written() - before;
        assert!(
            own == again && own == first_time && own == device,
            "{}: the drawings differ",
            style.name()
        );
        // The looks did not change since the frame before: only the
        // positions crossed, and of those on the device none.
        assert_eq!(
            own_bytes - device_bytes,
            8 * (instances.len() - first) as u64,
            "{}",
            style.name()
        );
    }
    // Positions in a buffer that is no vertex buffer, or too short, are
    // not drawn from: the instances' own are.
    let storage_only = vertex(&gpu.device, wgpu::BufferUsages::STORAGE);
    let view = styled(DrawStyle::Hexagons);
    let own = target
        .render(&gpu, &mut pipe, [4.0, 3.0], &view, &instances)
        .unwrap();
    let mut short = on(&buffer, &instances);
    short.positions.as_mut().unwrap().count += 1;
    for drawn in [on(&storage_only, &instances), short] {
        let img = target
            .render(&gpu, &mut pipe, [4.0, 3.0], &view, drawn)
            .unwrap();
        assert!(img == own, "drawn from a buffer it cannot draw from");
    }
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");
}

/// A picture of `w` x `h` pixels: a warm disc (a face) with two dark eyes
/// on a blue ground, cut out (alpha 0) outside an ellipse.
fn face(w: u32, h: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(w, h, |x, y| {
        let (u, v) = ((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
        let inside = (u - 0.5).powi(2) / 0.25 + (v - 0.5).powi(2) / 0.25 <= 1.0;
        let head = (u - 0.5).powi(2) + (v - 0.35).powi(2) < 0.06;
        let eye = ((u - 0.38).powi(2) + (v - 0.3).powi(2))
            .min((u - 0.62).powi(2) + (v - 0.3).powi(2))
            < 0.003;
        let c = if eye {
            [20, 20, 30]
        } else if head {
            [240, 190, 150]
        } else {
            [40, 80, 220]
        };
        if inside {
            image::Rgba([c[0], c[1], c[2], 255])
        } else {
            image::Rgba([0; 4])
        }
    })
}

fn slot_of(picture: &image::RgbaImage, generation: u64) -> PictureSlot<'_> {
    PictureSlot {
        index: 0,
        rect: [0, 0, picture.width(), picture.height()],
        generation,
        rgba: picture.as_raw(),
    }
}

/// A pictured body's particles, their places in the atlas and the
/// triangles over them.
struct Body {
    /// Drawn by nothing but the picture: no size, no weight in the water.
    particles: Vec<ParticleInstance>,
    uv: Vec<[f32; 2]>,
    corners: Vec<u32>,
}

impl Body {
    /// A body of `particles` at their places `uv`, its triangles `corners`.
    fn new(points: &[([f32; 2], [f32; 2])], corners: Vec<u32>) -> Self {
        let particle = |&(pos, _): &([f32; 2], [f32; 2])| ParticleInstance {
            pos,
            radius: 0.0,
            color: [0; 4],
        };
        Self {
            particles: points.iter().map(particle).collect(),
            uv: points.iter().map(|&(_, uv)| uv).collect(),
            corners,
        }
    }

    /// Its mesh, particle 0 being instance `first`; a new generation each
    /// time, so that it is uploaded.
    fn mesh(&self, first: u32) -> PictureMesh<'_> {
        static MESHES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        PictureMesh {
            generation: MESHES.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            first,
            uv: &self.uv,
            corners: &self.corners,
        }
    }
}

/// Two triangles a cell of a `cols` x `rows` lattice, corner (u, v) (0..1,
/// v down the picture) at `place(u, v)` in the tank, sampling the atlas
/// from (0, 0) to `uv_max`.
fn lattice(cols: u32, rows: u32, place: impl Fn(f32, f32) -> [f32; 2], uv_max: [f32; 2]) -> Body {
    let mut points = Vec::new();
    for r in 0..=rows {
        for c in 0..=cols {
            let (u, v) = (c as f32 / cols as f32, r as f32 / rows as f32);
            points.push((place(u, v), [u * uv_max[0], v * uv_max[1]]));
        }
    }
    let at = |c: u32, r: u32| r * (cols + 1) + c;
    let mut corners = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            corners.extend([at(c, r), at(c + 1, r), at(c + 1, r + 1)]);
            corners.extend([at(c, r), at(c + 1, r + 1), at(c, r + 1)]);
        }
    }
    Body::new(&points, corners)
}

/// Hands `pipe` an 8 x 8 atlas holding `picture` at `generation` in slot
/// 0, and `body`'s triangles (its particles the first instances).
fn set_picture(
    gpu: &Gpu,
    pipe: &mut ParticlePipeline,
    picture: &image::RgbaImage,
    generation: u64,
    body: &Body,
) {
    let slot = [slot_of(picture, generation)];
    pipe.set_pictures(&gpu.device, &gpu.queue, (8, 8), &slot, body.mesh(0));
}

/// The atlas is uploaded by generation, a picture lands on its triangles
/// wherever they are, is cut out where its alpha is 0, and a triangle left
/// out (a torn link) leaves a hole.
#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_picture_follows_its_triangles_is_cut_out_and_tears_with_them() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let target = Offscreen::new(&gpu, 400, 400);
    let style = ViewStyle {
        style: DrawStyle::Picture,
        ..STYLE
    };
    // A 4 x 4 picture: left half red, right half green, its bottom-right
    // quarter cut away.
    let mut picture = image::RgbaImage::from_fn(4, 4, |x, y| {
        if x >= 2 && y >= 2 {
            image::Rgba([0; 4])
        } else if x < 2 {
            image::Rgba([255, 0, 0, 255])
        } else {
            image::Rgba([0, 255, 0, 255])
        }
    });
    // One quad over the tank's [1, 3] x [1, 3] (of 4 x 4 m), its top edge
    // pushed 0.5 m right: a sheared body. uv spans the picture's texels'
    // centres, as a lattice of particles at cell centres does.
    let (a, b) = (0.5 / 8.0, 3.5 / 8.0);
    let (tl, tr, br, bl) = (0, 1, 2, 3);
    let points = [
        ([1.5, 3.0], [a, a]),
        ([3.5, 3.0], [b, a]),
        ([3.0, 1.0], [b, b]),
        ([1.0, 1.0], [a, b]),
    ];
    let quad = Body::new(&points, vec![tl, tr, br, tl, br, bl]);
    set_picture(&gpu, &mut pipe, &picture, 1, &quad);
    let particles = &quad.particles;
    let draw = |pipe: &mut ParticlePipeline| {
        target
            .render(&gpu, pipe, [4.0, 4.0], &style, particles)
            .unwrap()
    };
    let img = draw(&mut pipe);
    // 100 px a metre, y up: the tank point (x, y) is pixel (100x, 400 - 100y).
    let at = |img: &image::RgbaImage, x: f32, y: f32| {
        px(img, (100.0 * x) as u32, (400.0 - 100.0 * y) as u32)
    };
    assert_eq!(at(&img, 1.6, 2.5), [255, 0, 0, 255], "top left: red");
    assert_eq!(
        at(&img, 3.0, 2.5),
        [0, 255, 0, 255],
        "top right, sheared: green"
    );
    assert_eq!(at(&img, 1.4, 1.5), [255, 0, 0, 255], "bottom left: red");
    assert_eq!(
        at(&img, 2.8, 1.3),
        [0, 0, 0, 255],
        "the cut-away quarter shows the tank"
    );
    assert_eq!(
        at(&img, 1.2, 2.8),
        [0, 0, 0, 255],
        "left of the sheared edge: nothing drawn"
    );
    // The same generation is not uploaded again; a new one is.
    for p in picture.pixels_mut().filter(|p| p.0[3] > 0) {
        p.0[..3].copy_from_slice(&[0, 0, 255]);
    }
    set_picture(&gpu, &mut pipe, &picture, 1, &quad);
    assert_eq!(
        at(&draw(&mut pipe), 1.6, 2.5),
        [255, 0, 0, 255],
        "generation 1 kept"
    );
    set_picture(&gpu, &mut pipe, &picture, 2, &quad);
    assert_eq!(
        at(&draw(&mut pipe), 1.6, 2.5),
        [0, 0, 255, 255],
        "generation 2 uploaded"
    );
    // One triangle left out: its half of the quad is a hole.
    let half = Body::new(&points, vec![tl, tr, br]);
    set_picture(&gpu, &mut pipe, &picture, 2, &half);
    let torn = draw(&mut pipe);
    assert_eq!(at(&torn, 3.0, 2.5), [0, 0, 255, 255], "the kept triangle");
    assert_eq!(at(&torn, 1.4, 1.5), [0, 0, 0, 255], "the torn one");
    // Other styles draw no pictures.
    let liquid = target
        .render(
            &gpu,
            &mut pipe,
            [4.0, 4.0],
            &ViewStyle {
                style: DrawStyle::Liquid,
                ..STYLE
            },
            particles,
        )
        .unwrap();
    assert_eq!(at(&liquid, 3.0, 2.5), [0, 0, 0, 255]);
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");
}

/// Largest minus smallest channel: how saturated a colour is.
fn saturation(p: [u8; 4]) -> i32 {
    let c = [p[0] as i32, p[1] as i32, p[2] as i32];
    c.iter().max().unwrap() - c.iter().min().unwrap()
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn liquid_water_has_no_gaps_keeps_its_colours_and_mixes_them_saturated() {
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    // 200 px per metre: 8 px per spacing.
    let target = Offscreen::new(&gpu, 800, 600);
    let tank = [4.0, 3.0];
    let background = {
        let b = ViewStyle::default()
            .background
            .map(|c| (c * 255.0).round() as u8);
        [b[0], b[1], b[2], 255]
    };
    // Pixels of the pool's inside (a spacing in from its sides and top)
    // showing the tank's background.
    let gaps = |img: &image::RgbaImage| {
        let inside = |x: u32, y: u32| {
            let (tx, ty) = (x as f32 / 200.0, (600 - y) as f32 / 200.0);
            tx > SPACING && tx < 4.0 - SPACING && ty < 24.0 * SPACING
        };
        let all = img.enumerate_pixels().filter(|(x, y, _)| inside(*x, *y));
        let (n, bare) = all.fold((0, 0), |(n, bare), (_, _, p)| {
            (n + 1, bare + usize::from(p.0 == background))
        });
        bare as f64 / n as f64
    };
    let hex = target
        .render(&gpu, &mut pipe, tank, &styled(DrawStyle::Hexagons), &pool())
        .unwrap();
    let liquid = target
        .render(&gpu, &mut pipe, tank, &styled(DrawStyle::Liquid), &pool())
        .unwrap();
    let (hex_gaps, liquid_gaps) = (gaps(&hex), gaps(&liquid));
    eprintln!(
        "background inside the pool: hexagons {:.1}%, liquid {:.2}%",
        100.0 * hex_gaps,
        100.0 * liquid_gaps
    );
    assert!(hex_gaps > 0.05, "hexagons leave gaps: {hex_gaps}");
    assert_eq!(liquid_gaps, 0.0, "the liquid has holes");
    // Inside each body, away from the other and from the surface, the
    // particles' own colour (the rim's highlight is at the surface only).
    let at = |img: &image::RgbaImage, x: f32, y: f32| {
        px(img, (x * 200.0) as u32, 600 - (y * 200.0) as u32)
    };
    for (x, want) in [(0.8, RED), (3.2, TEAL)] {
        let got = at(&liquid, x, 0.3);
        let off = (0..3)
            .map(|k| (got[k] as i32 - want[k] as i32).abs())
            .max()
            .unwrap();
        assert!(
            off <= 2,
            "at x = {x} m the water is {got:?}, its particles {want:?}"
        );
    }
    // Where the bodies meet the colours mix, as saturated as either.
    let mixed = at(&liquid, 2.0, 0.3);
    assert!(
        mixed[0] > 60 && mixed[2] > 60,
        "red and teal meet as {mixed:?}: no mix"
    );
    let least = saturation(RED).min(saturation(TEAL));
    assert!(
        saturation(mixed) >= least - 4,
        "the mix {mixed:?} is greyer than its colours (saturation {} < {least})",
        saturation(mixed)
    );
    // A lone drop still shows, and the shadow (weight 0) stays a hexagon
    // where no water covers it.
    assert_ne!(
        at(&liquid, 1.9, 1.5),
        background,
        "the drop at (1.9, 1.5) m"
    );
    assert_eq!(at(&liquid, 1.2, 2.5), [90, 90, 110, 255], "the shadow");
    assert_eq!(gpu.errors(), 0, "wgpu reported errors");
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

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_device_that_does_not_answer_fails_the_readback_instead_of_freezing() {
    // A readback waits at most its patience: with a microsecond, a frame of
    // 2,000 x 2,000 pixels and 200,000 particles (milliseconds on lavapipe)
    // is still in flight, and the readback fails naming the hang.
    let gpu = gpu();
    let mut pipe = Offscreen::pipeline(&gpu);
    let many: Vec<ParticleInstance> = (0..200_000)
        .map(|i| ParticleInstance {
            pos: [(i % 500) as f32 * 0.002, (i / 500) as f32 * 0.002],
            radius: 0.01,
            color: [0, 128, 255, 255],
        })
        .collect();
    let mut target = Offscreen::new(&gpu, 2000, 2000);
    target.set_patience(std::time::Duration::from_micros(1));
    let err = target
        .render(&gpu, &mut pipe, [1.0, 1.0], &STYLE, &many)
        .expect_err("the frame outlasts a microsecond");
    eprintln!("{err}");
    assert!(err.to_string().contains("did not answer"), "{err}");
}
