//! Per-stage timers and event counts, printed with `Display`.

use std::fmt;
use std::time::{Duration, Instant};

/// Wall time spent in each solver stage, and what the divergence guard did,
/// summed since the last [`Counters::reset`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counters {
    /// Counting sort into the grid and gathering into cell order.
    pub neighbour_search: Duration,
    /// Density and pressure, eqs. (2)-(3).
    pub density: Duration,
    /// Pressure, viscosity and gravity, eqs. (4)-(5).
    pub forces: Duration,
    /// The extra-force hook (springs).
    pub extra_forces: Duration,
    /// Semi-implicit Euler and depth damping.
    pub integrate: Duration,
    /// Wall collisions and the divergence guard.
    pub walls: Duration,
    /// Frames stepped.
    pub frames: u64,
    /// Substeps taken.
    pub substeps: u64,
    /// Sum over substeps of the particle count.
    pub particle_substeps: u64,
    /// Particles whose speed was clamped by the guard.
    pub speed_clamped: u64,
    /// Particles found non-finite and queued for removal.
    pub diverged: u64,
}

impl Counters {
    /// Zeroes every timer and count.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Total time of all stages.
    pub fn total(&self) -> Duration {
        self.neighbour_search
            + self.density
            + self.forces
            + self.extra_forces
            + self.integrate
            + self.walls
    }
}

/// Adds the time since `start` to `slot` and returns a new start.
pub(crate) fn lap(slot: &mut Duration, start: Instant) -> Instant {
    let now = Instant::now();
    *slot += now - start;
    now
}

impl fmt::Display for Counters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        write!(
            f,
            "grid {:.2} ms | density {:.2} ms | forces {:.2} ms | extra {:.2} ms | integrate {:.2} ms | walls {:.2} ms | \
             total {:.2} ms over {} frames, {} substeps, {} clamped, {} diverged",
            ms(self.neighbour_search),
            ms(self.density),
            ms(self.forces),
            ms(self.extra_forces),
            ms(self.integrate),
            ms(self.walls),
            ms(self.total()),
            self.frames,
            self.substeps,
            self.speed_clamped,
            self.diverged,
        )
    }
}
