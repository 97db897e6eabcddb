//! Per-stage timers and event counts, printed with `Display`. Each solver
//! names its own stages, so the overlay and the benches show what ran.

use std::fmt;
use std::time::{Duration, Instant};

/// Most stages a solver may time.
const MAX_STAGES: usize = 10;

/// Wall time spent in each solver stage, and what the divergence guard did,
/// summed since the last [`Counters::reset`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counters {
    /// `(stage name, time)` in the order the stages first ran.
    stages: Vec<(&'static str, Duration)>,
    /// Frames stepped.
    pub frames: u64,
    /// Substeps taken.
    pub substeps: u64,
    /// Sum over substeps of the particle count.
    pub particle_substeps: u64,
    /// Iterations of the pressure solver (solvers that have one).
    pub pressure_iterations: u64,
    /// Pressure solves that stopped at the iteration cap before converging.
    pub pressure_unconverged: u64,
    /// Particles whose speed was clamped by the guard.
    pub speed_clamped: u64,
    /// Particles found non-finite and queued for removal.
    pub diverged: u64,
    /// Particles pushed out of a moving solid (summed over substeps).
    pub touched: u64,
    /// Bytes that crossed the bus to and from a device (a GPU method's
    /// uploads and readbacks).
    pub bus_bytes: u64,
    /// Times the host waited on a device (for a readback).
    pub device_waits: u64,
}

impl Counters {
    /// Zeroes every timer and count.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Counts a substep over `particles` particles; returns the count, so
    /// a solver can skip an empty tank.
    pub fn count_substep(&mut self, particles: usize) -> usize {
        self.substeps += 1;
        self.particle_substeps += particles as u64;
        particles
    }

    /// Total time of all stages.
    pub fn total(&self) -> Duration {
        self.stages.iter().map(|(_, d)| *d).sum()
    }

    /// Time of the stage called `name` (zero when it never ran).
    pub fn stage(&self, name: &str) -> Duration {
        self.stages
            .iter()
            .find(|(n, _)| *n == name)
            .map_or(Duration::ZERO, |(_, d)| *d)
    }

    /// The stages in the order they first ran.
    pub fn stages(&self) -> &[(&'static str, Duration)] {
        &self.stages
    }

    /// Adds the time since `start` to stage `name` and returns a new start.
    pub fn lap(&mut self, name: &'static str, start: Instant) -> Instant {
        let now = Instant::now();
        self.add(name, now - start);
        now
    }

    /// Adds `time` to stage `name`.
    pub fn add(&mut self, name: &'static str, time: Duration) {
        if let Some(slot) = self.stages.iter_mut().find(|(n, _)| *n == name) {
            slot.1 += time;
        } else if self.stages.len() < MAX_STAGES {
            self.stages.push((name, time));
        }
    }
}

impl fmt::Display for Counters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        for (name, d) in &self.stages {
            write!(f, "{name} {:.2} ms | ", ms(*d))?;
        }
        write!(
            f,
            "total {:.2} ms over {} frames, {} substeps",
            ms(self.total()),
            self.frames,
            self.substeps,
        )?;
        if self.pressure_iterations > 0 {
            write!(
                f,
                ", {} pressure iterations ({} unconverged)",
                self.pressure_iterations, self.pressure_unconverged
            )?;
        }
        write!(
            f,
            ", {} clamped, {} diverged",
            self.speed_clamped, self.diverged
        )?;
        if self.touched > 0 {
            write!(f, ", {} pushed by a solid", self.touched)?;
        }
        if self.device_waits > 0 {
            write!(
                f,
                ", {} bytes across the bus in {} waits",
                self.bus_bytes, self.device_waits
            )?;
        }
        Ok(())
    }
}
