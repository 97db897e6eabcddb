//! What is drawn: the renderer's instances (the live shadow behind the
//! particles) and the overlay's text.

use render::{ParticleInstance, ViewStyle};
use sph_core::{KinematicSolid, Particles, Vec2};

use crate::config::{ShadowStyle, TouchParams};

/// The renderer's instances for `particles`, hexagons of circumradius
/// `radius` [m], appended to `out`.
pub fn push_particles(particles: &Particles, radius: f32, out: &mut Vec<ParticleInstance>) {
    out.extend(
        particles
            .pos()
            .iter()
            .zip(particles.color())
            .map(|(p, c)| ParticleInstance {
                pos: p.to_array(),
                radius,
                color: [quantize(c[0]), quantize(c[1]), quantize(c[2]), 255],
            }),
    );
}

/// The live shadow's cells, appended to `out` (drawn before the particles,
/// so they cover it): filled or outlined as `touch.shadow` says, in
/// `touch.shadow_color` mixed over the background by `touch.shadow_opacity`.
pub fn push_shadow(
    solid: &KinematicSolid,
    touch: &TouchParams,
    view: &ViewStyle,
    radius: f32,
    out: &mut Vec<ParticleInstance>,
) {
    let (cols, _, cell, _) = solid.layout();
    let edge = match touch.shadow {
        ShadowStyle::Off => return,
        ShadowStyle::Faint => f32::INFINITY,
        // The cells that touch the outside: within a cell of the surface.
        ShadowStyle::Outline => cell,
    };
    let a = touch.shadow_opacity;
    let mix = |k: usize| quantize(view.background[k] * (1.0 - a) + touch.shadow_color[k] * a);
    // Weight 0: a hexagon in every style, never part of the water.
    let color = [mix(0), mix(1), mix(2), 0];
    let radius = radius.max(0.6 * cell);
    for (c, &phi) in solid.distances().iter().enumerate() {
        if phi < 0.0 && -phi < edge {
            let p: Vec2 = solid.cell_centre(c % cols, c / cols);
            out.push(ParticleInstance {
                pos: p.to_array(),
                radius,
                color,
            });
        }
    }
}

/// 0..1 to a byte; NaN becomes 0.
fn quantize(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// What happened in one frame, for logs, the overlay and tests.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Particles after the frame.
    pub particles: usize,
    /// A body was spawned.
    pub spawned: bool,
    /// The tank was cleared (key, cap or low frame rate).
    pub cleared: Option<&'static str>,
    /// Substeps taken.
    pub substeps: u32,
    /// Smoothed frames per second of the real loop.
    pub fps: f32,
    /// Time capture spent on its newest frame [ms] (on its own thread when
    /// capture runs on one).
    pub capture_ms: f32,
    /// The live shadow's distance field and velocity [ms].
    pub touch_ms: f32,
    /// Particles inside the shadow this frame, pushed out (summed over substeps).
    pub touched: u64,
    /// Simulation [ms].
    pub sim_ms: f32,
    /// Instance building [ms].
    pub build_ms: f32,
    /// Bytes the solver moved to and from a device this frame (a GPU method).
    pub bus_bytes: u64,
    /// Times the solver waited on a device this frame (a GPU method).
    pub device_waits: u64,
}

/// What the overlay says about the show.
#[derive(Clone, Copy, Debug)]
pub struct OverlayFacts<'a> {
    /// The frame's numbers.
    pub stats: &'a FrameStats,
    /// Material of new bodies.
    pub mode: crate::config::Mode,
    /// Frame source in use.
    pub source: &'a str,
    /// Nothing moves.
    pub paused: bool,
    /// The live shadow pushes the water.
    pub touch: bool,
}

/// The overlay's lines: rate, count, mode, source; per-stage timings (and
/// what crossed the bus, where the solver runs on a device).
pub fn overlay_lines(f: OverlayFacts<'_>) -> [String; 2] {
    let s = f.stats;
    let paused = if f.paused { " | paused" } else { "" };
    let touch = if f.touch { " | touch" } else { "" };
    let bus = if s.bus_bytes > 0 || s.device_waits > 0 {
        format!(
            " | bus {:.1} KiB, {} waits",
            s.bus_bytes as f64 / 1024.0,
            s.device_waits
        )
    } else {
        String::new()
    };
    [
        format!(
            "{:.0} fps | {} particles | {} | source: {}{touch}{paused}",
            s.fps,
            s.particles,
            format!("{:?}", f.mode).to_lowercase(),
            f.source,
        ),
        format!(
            "capture {:.1} ms | touch {:.1} ms | sim {:.1} ms ({} substeps) | build {:.1} ms{bus}",
            s.capture_ms, s.touch_ms, s.sim_ms, s.substeps, s.build_ms
        ),
    ]
}
