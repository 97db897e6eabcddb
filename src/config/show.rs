//! The show's own parameters: `[show]` (modes, spawning, reset, the cap,
//! threads) and `[touch]` (the live shadow).

use serde::{Deserialize, Serialize};
use sph_core::ParamError;
use sph_core::params::check;

/// What spawned bodies are made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Every body is water (the paper's demo 1).
    Water,
    /// Every body is jelly (demo 2).
    #[default]
    Jelly,
    /// Bodies alternate between water and jelly.
    Mixed,
}

/// When bodies are spawned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SpawnPolicy {
    /// Every `spawn_interval` seconds while someone is present.
    #[default]
    Interval,
    /// When someone arrives (the scene goes from empty to present).
    Arrival,
    /// Only on the spawn key.
    Key,
}

/// Most simulation threads `show.threads` takes.
const MAX_THREADS: usize = 256;

/// Parameters of the show.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShowParams {
    /// Material of new bodies.
    pub mode: Mode,
    /// When to spawn.
    pub spawn: SpawnPolicy,
    /// Seconds between spawns with the interval policy.
    pub spawn_interval: f32,
    /// Top of a spawned body below the tank's top [m].
    pub spawn_margin: f32,
    /// Clear the tank when the frame rate stays below this [fps] (the paper: 10).
    pub reset_fps: f32,
    /// ... for this long [s].
    pub reset_after: f32,
    /// Most particles in the tank: a spawn that would exceed it clears first.
    pub particle_cap: usize,
    /// Simulated time per frame [s].
    pub frame_dt: f32,
    /// Capture frames no newer than this are kept; after this long without a
    /// good frame the show falls back to the demo source [s].
    pub source_timeout: f32,
    /// Drawn hexagon radius in particle spacings.
    pub particle_radius: f32,
    /// The visitor's live shadow pushes the water (settings in `[touch]`).
    pub touch: bool,
    /// Threads the simulation runs on, a pool of its own beside capture's
    /// (0: one a core, or `RAYON_NUM_THREADS` where set).
    pub threads: usize,
    /// The display the window goes fullscreen on (`--fullscreen`): its name
    /// as `rutsubo list-displays` prints it (found again when the displays
    /// come up in another order) or its index; empty: the first.
    /// `--display` overrides it.
    pub display: String,
    /// Open fullscreen (on `display`) without `--fullscreen`: what a venue's
    /// config sets.
    pub fullscreen: bool,
}

impl Default for ShowParams {
    fn default() -> Self {
        Self {
            mode: Mode::Jelly,
            spawn: SpawnPolicy::Interval,
            spawn_interval: 4.0,
            spawn_margin: 0.05,
            reset_fps: 10.0,
            reset_after: 2.0,
            particle_cap: 40_000,
            frame_dt: 1.0 / 60.0,
            source_timeout: 5.0,
            particle_radius: 0.62,
            touch: true,
            threads: 0,
            display: String::new(),
            fullscreen: false,
        }
    }
}

impl ShowParams {
    /// Checks every value; the first bad one is named with its full key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = "must be positive";
        check(
            "show.spawn_interval",
            self.spawn_interval,
            self.spawn_interval > 0.0,
            positive,
        )?;
        check(
            "show.frame_dt",
            self.frame_dt,
            self.frame_dt > 0.0 && self.frame_dt <= 0.1,
            "must lie in (0, 0.1] seconds",
        )?;
        check(
            "show.reset_after",
            self.reset_after,
            self.reset_after > 0.0,
            positive,
        )?;
        check(
            "show.source_timeout",
            self.source_timeout,
            self.source_timeout > 0.0,
            positive,
        )?;
        check(
            "show.particle_radius",
            self.particle_radius,
            self.particle_radius > 0.0,
            positive,
        )?;
        check(
            "show.reset_fps",
            self.reset_fps,
            self.reset_fps >= 0.0,
            "must be zero (off) or positive",
        )?;
        check(
            "show.spawn_margin",
            self.spawn_margin,
            self.spawn_margin >= 0.0,
            "must be zero or positive",
        )?;
        if !(1..=2_000_000).contains(&self.particle_cap) {
            return Err(ParamError {
                key: "show.particle_cap",
                value: self.particle_cap.to_string(),
                reason: "must lie in 1..=2000000",
            });
        }
        if self.threads > MAX_THREADS {
            return Err(ParamError {
                key: "show.threads",
                value: self.threads.to_string(),
                reason: "must lie in 0..=256 (0: one a core)",
            });
        }
        Ok(())
    }
}

/// How the live shadow is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ShadowStyle {
    /// Not drawn.
    Off,
    /// Filled, faintly (`touch.shadow_opacity` over the background).
    #[default]
    Faint,
    /// Its outline only.
    Outline,
}

/// The live shadow as a moving solid in the tank (`show.touch` turns it on).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TouchParams {
    /// How much of the shadow's own speed the water takes (0: a still
    /// wall that only displaces, 1: the shadow's speed).
    pub strength: f32,
    /// How far up the shadow stands: the camera frame's bottom row this
    /// high above the tank floor [m] (0: the visitor stands on the floor of
    /// the tank, so the water reaches their knees, waist or chest as the
    /// tank fills).
    pub base: f32,
    /// Time constant of the shadow's velocity estimate [s] (0: none).
    pub smoothing: f32,
    /// Fastest the shadow is taken to move [m/s]; a visitor who appears or
    /// jumps across the frame moves no faster than this.
    pub max_speed: f32,
    /// How the shadow is drawn.
    pub shadow: ShadowStyle,
    /// Opacity of the drawn shadow over the background, 0..1.
    pub shadow_opacity: f32,
    /// Colour of the drawn shadow, RGB 0..1.
    pub shadow_color: [f32; 3],
}

impl Default for TouchParams {
    fn default() -> Self {
        Self {
            strength: 1.0,
            base: 0.0,
            smoothing: 0.08,
            max_speed: 4.0,
            shadow: ShadowStyle::Faint,
            shadow_opacity: 0.22,
            shadow_color: [0.75, 0.8, 0.95],
        }
    }
}

impl TouchParams {
    /// Checks every value; the first bad one is named with its full key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let within = |v: f32, lo: f32, hi: f32| (lo..=hi).contains(&v);
        check(
            "touch.strength",
            self.strength,
            within(self.strength, 0.0, 4.0),
            "must lie in 0..=4",
        )?;
        check(
            "touch.base",
            self.base,
            within(self.base, -10.0, 10.0),
            "must lie in -10..=10 m",
        )?;
        check(
            "touch.smoothing",
            self.smoothing,
            within(self.smoothing, 0.0, 5.0),
            "must lie in 0..=5 s",
        )?;
        check(
            "touch.max_speed",
            self.max_speed,
            within(self.max_speed, 0.0, 50.0),
            "must lie in 0..=50 m/s",
        )?;
        check(
            "touch.shadow_opacity",
            self.shadow_opacity,
            within(self.shadow_opacity, 0.0, 1.0),
            "must lie in 0..=1",
        )?;
        for c in self.shadow_color {
            check(
                "touch.shadow_color",
                c,
                within(c, 0.0, 1.0),
                "each channel must lie in 0..=1",
            )?;
        }
        Ok(())
    }
}
