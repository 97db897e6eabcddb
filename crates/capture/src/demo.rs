//! The built-in demo: people walking in front of a white wall, drawn
//! procedurally and deterministically (the same time gives the same frame),
//! so the whole pipeline runs and can be tested on any machine.

use crate::{CaptureError, Frame, FrameSource};
use rayon::prelude::*;

/// One visitor's looks and timetable.
#[derive(Clone, Copy, Debug)]
struct Person {
    skin: [f32; 3],
    shirt: [f32; 3],
    trousers: [f32; 3],
    hair: [f32; 3],
    /// Length of the visitor's cycle: walk in, stand and wave, walk out, gone [s].
    cycle: f64,
    /// Where in the cycle the show starts [s].
    offset: f64,
    /// Walks in from the left (+1) or the right (-1).
    from: f32,
    /// Where the visitor stands, as a fraction of the frame width.
    stand: f32,
    /// Height as a fraction of the frame height.
    height: f32,
}

const PEOPLE: [Person; 2] = [
    Person {
        skin: [0.80, 0.60, 0.47],
        shirt: [0.85, 0.15, 0.20],
        trousers: [0.15, 0.20, 0.45],
        hair: [0.20, 0.12, 0.08],
        cycle: 16.0,
        offset: 0.0,
        from: 1.0,
        stand: 0.4,
        height: 0.82,
    },
    Person {
        skin: [0.55, 0.38, 0.28],
        shirt: [0.15, 0.60, 0.30],
        trousers: [0.30, 0.25, 0.20],
        hair: [0.08, 0.06, 0.05],
        cycle: 16.0,
        offset: 14.0,
        from: -1.0,
        stand: 0.62,
        height: 0.74,
    },
];

/// Phases of a cycle [s]: walking in, standing, walking out; gone after.
const WALK: f64 = 3.0;
const STAND: f64 = 6.0;

/// A procedurally drawn scene of visitors in front of a white wall.
#[derive(Debug, Clone)]
pub struct DemoSource {
    width: u32,
    height: u32,
    last_time: Option<f64>,
    fps: f64,
}

impl Default for DemoSource {
    fn default() -> Self {
        Self::new(320, 480)
    }
}

/// A capsule: a segment with a radius, in pixels.
#[derive(Clone, Copy)]
struct Capsule {
    a: [f32; 2],
    b: [f32; 2],
    r: f32,
    color: [f32; 3],
}

impl Capsule {
    fn contains(&self, p: [f32; 2]) -> bool {
        let (ax, ay) = (p[0] - self.a[0], p[1] - self.a[1]);
        let (bx, by) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let t = ((ax * bx + ay * by) / (bx * bx + by * by).max(1e-6)).clamp(0.0, 1.0);
        let (dx, dy) = (ax - t * bx, ay - t * by);
        dx * dx + dy * dy <= self.r * self.r
    }
}

impl DemoSource {
    /// A demo drawn at `width` x `height` pixels, 30 frames per second.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width: width.max(8),
            height: height.max(8),
            last_time: None,
            fps: 30.0,
        }
    }

    /// Where person `k` is at `time`: centre x as a fraction of the width and
    /// walking phase, or `None` when away.
    fn placement(p: &Person, time: f64) -> Option<(f32, f32, bool)> {
        let u = (time + p.offset).rem_euclid(p.cycle);
        let outside = if p.from > 0.0 { -0.25 } else { 1.25 };
        let exit = if p.from > 0.0 { 1.25 } else { -0.25 };
        if u < WALK {
            let s = (u / WALK) as f32;
            Some((outside + (p.stand - outside) * s, u as f32, true))
        } else if u < WALK + STAND {
            Some((p.stand, u as f32, false))
        } else if u < 2.0 * WALK + STAND {
            let s = ((u - WALK - STAND) / WALK) as f32;
            Some((p.stand + (exit - p.stand) * s, u as f32, true))
        } else {
            None
        }
    }

    /// The body parts of a person, back to front, in pixels.
    fn parts(
        &self,
        p: &Person,
        cx: f32,
        t: f32,
        walking: bool,
    ) -> ([Capsule; 9], ([f32; 2], f32, [f32; 3])) {
        let h = p.height * self.height as f32;
        let floor = self.height as f32 * 0.97;
        let top = floor - h;
        let y = |f: f32| top + f * h;
        let x = cx * self.width as f32;
        let w = h * 0.06; // limb scale
        let stride = if walking { (t * 5.0).sin() * 0.35 } else { 0.0 };
        let wave = if walking {
            0.0
        } else {
            ((t * 6.0).sin() * 0.5 + 0.5) * 1.6
        };
        let hip = [x, y(0.53)];
        let shoulder_l = [x - 1.7 * w, y(0.22)];
        let shoulder_r = [x + 1.7 * w, y(0.22)];
        let leg = |side: f32, s: f32| [x + side * 0.7 * w + s * h * 0.25, floor - 0.02 * h];
        let arm_l = [x - 2.1 * w - stride * h * 0.2, y(0.5)];
        // The right arm swings when walking and waves above the head when standing.
        let (ax, ay) = if walking {
            (x + 2.1 * w + stride * h * 0.2, y(0.5))
        } else {
            let ang = 0.3 + wave;
            (
                shoulder_r[0] + (ang.sin()) * 0.3 * h,
                shoulder_r[1] + ang.cos() * 0.3 * h,
            )
        };
        let parts = [
            Capsule {
                a: [hip[0] - 0.6 * w, hip[1]],
                b: leg(-1.0, stride),
                r: 0.6 * w,
                color: p.trousers,
            },
            Capsule {
                a: [hip[0] + 0.6 * w, hip[1]],
                b: leg(1.0, -stride),
                r: 0.6 * w,
                color: p.trousers,
            },
            Capsule {
                a: [x, y(0.27)],
                b: [x, y(0.5)],
                r: 1.35 * w,
                color: p.shirt,
            },
            Capsule {
                a: shoulder_l,
                b: shoulder_r,
                r: 0.6 * w,
                color: p.shirt,
            },
            Capsule {
                a: shoulder_l,
                b: arm_l,
                r: 0.42 * w,
                color: p.shirt,
            },
            Capsule {
                a: shoulder_r,
                b: [ax, ay],
                r: 0.42 * w,
                color: p.shirt,
            },
            Capsule {
                a: arm_l,
                b: arm_l,
                r: 0.45 * w,
                color: p.skin,
            },
            Capsule {
                a: [ax, ay],
                b: [ax, ay],
                r: 0.45 * w,
                color: p.skin,
            },
            Capsule {
                a: [x, y(0.14)],
                b: [x, y(0.19)],
                r: 0.45 * w,
                color: p.skin,
            },
        ];
        let head = ([x, y(0.075)], 1.05 * w, p.skin);
        (parts, head)
    }

    /// The frame at show time `time` [s].
    pub fn render(&self, time: f64) -> Frame {
        let (w, h) = (self.width, self.height);
        let people: Vec<_> = PEOPLE
            .iter()
            .filter_map(|p| {
                Self::placement(p, time).map(|(cx, t, walking)| (p, self.parts(p, cx, t, walking)))
            })
            .collect();
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        rgb.par_chunks_mut((w * 3) as usize)
            .enumerate()
            .for_each(|(row, line)| {
                for col in 0..w as usize {
                    let pt = [col as f32 + 0.5, row as f32 + 0.5];
                    // A white wall, slightly warmer towards the floor.
                    let shade = 1.0 - 0.04 * row as f32 / h as f32;
                    let mut c = [shade, shade, 0.98 * shade];
                    for (person, (parts, (centre, radius, skin))) in &people {
                        for part in parts {
                            if part.contains(pt) {
                                c = part.color;
                            }
                        }
                        let (dx, dy) = (pt[0] - centre[0], pt[1] - centre[1]);
                        if dx * dx + dy * dy <= radius * radius {
                            // Hair on the top half of the head.
                            c = if dy < -0.25 * radius {
                                person.hair
                            } else {
                                *skin
                            };
                        }
                    }
                    for k in 0..3 {
                        line[col * 3 + k] = (c[k] * 255.0).round() as u8;
                    }
                }
            });
        Frame {
            width: w,
            height: h,
            rgb,
        }
    }
}

impl FrameSource for DemoSource {
    fn name(&self) -> String {
        "built-in demo".into()
    }

    fn frame_at(&mut self, time: f64) -> Result<Option<Frame>, CaptureError> {
        // The demo "camera" runs at 30 fps: a new frame only when it ticks.
        let tick = (time * self.fps).floor() / self.fps;
        if self.last_time == Some(tick) {
            return Ok(None);
        }
        self.last_time = Some(tick);
        Ok(Some(self.render(tick)))
    }
}
