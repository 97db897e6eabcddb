//! The show's rules, without clocks of their own: when to spawn, when to
//! clear (a key, the particle cap, a frame rate too low for too long), and
//! the smoothed frame rate they judge by. Time comes in as arguments, so the
//! rules are tested on a fake clock.

use crate::config::{ShowParams, SpawnPolicy};

/// What the show sees at the start of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs {
    /// Wall-clock time [s] (any monotonic clock).
    pub wall: f64,
    /// Show time [s] (simulated).
    pub time: f64,
    /// Someone stands in front of the camera.
    pub present: bool,
    /// Cells of the silhouette a spawn would make particles of.
    pub body_cells: usize,
    /// Particles in the tank that stay after queued removals.
    pub alive: usize,
}

/// What the show does this frame: clear first (and why), then spawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Decision {
    /// Clear the tank, for this reason.
    pub clear: Option<&'static str>,
    /// Spawn a body from the silhouette.
    pub spawn: bool,
}

/// The rules' memory between frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    fps: f32,
    last_wall: Option<f64>,
    slow_since: Option<f64>,
    last_spawn: f64,
    was_present: bool,
    spawn_requested: bool,
    clear_requested: Option<&'static str>,
}

impl Default for Policy {
    fn default() -> Self {
        Self {
            fps: 60.0,
            last_wall: None,
            slow_since: None,
            last_spawn: f64::NEG_INFINITY,
            was_present: false,
            spawn_requested: false,
            clear_requested: None,
        }
    }
}

impl Policy {
    /// Asks for a spawn at the next frame (the spawn key).
    pub fn request_spawn(&mut self) {
        self.spawn_requested = true;
    }

    /// Asks for a clear at the next frame, saying why.
    pub fn request_clear(&mut self, why: &'static str) {
        self.clear_requested = Some(why);
    }

    /// Frames per second of the loop, smoothed over about half a second.
    pub fn fps(&self) -> f32 {
        self.fps
    }

    /// The frame's decision under `params`.
    pub fn decide(&mut self, params: &ShowParams, now: Inputs) -> Decision {
        self.measure_fps(params, now);
        let mut clear = self.clear_requested.take();
        if clear.is_none()
            && self
                .slow_since
                .is_some_and(|s| now.wall - s >= params.reset_after as f64)
        {
            clear = Some("low frame rate");
            self.slow_since = None;
        }
        let due = match params.spawn {
            SpawnPolicy::Interval => {
                now.present && now.time - self.last_spawn >= params.spawn_interval as f64
            }
            SpawnPolicy::Arrival => now.present && !self.was_present,
            SpawnPolicy::Key => false,
        };
        self.was_present = now.present;
        let spawn = (due || self.spawn_requested) && now.body_cells > 0;
        self.spawn_requested = false;
        if spawn {
            let alive = if clear.is_some() { 0 } else { now.alive };
            if alive + now.body_cells > params.particle_cap {
                clear = Some("particle cap");
            }
            self.last_spawn = now.time;
        }
        Decision { clear, spawn }
    }

    fn measure_fps(&mut self, params: &ShowParams, now: Inputs) {
        if let Some(last) = self.last_wall {
            let dt = (now.wall - last).max(1e-6);
            // Smooth over about half a second of wall time, whatever the rate.
            let alpha = 1.0 - (-dt / 0.5).exp() as f32;
            self.fps += (1.0 / dt as f32 - self.fps) * alpha;
            let reset = params.reset_fps;
            if reset > 0.0 && self.fps < reset && now.alive > 0 {
                self.slow_since.get_or_insert(now.wall);
            } else {
                self.slow_since = None;
            }
        }
        self.last_wall = Some(now.wall);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(wall: f64, present: bool, alive: usize) -> Inputs {
        Inputs {
            wall,
            time: wall,
            present,
            body_cells: 1000,
            alive,
        }
    }

    #[test]
    fn interval_spawns_every_interval_while_someone_is_there() {
        let params = ShowParams::default();
        let mut policy = Policy::default();
        let spawns: Vec<f64> = (0..600)
            .map(|f| f as f64 / 60.0)
            .filter(|&t| policy.decide(&params, at(t, t < 6.0, 0)).spawn)
            .collect();
        assert_eq!(
            spawns,
            [0.0, 4.0],
            "every {} s, not after leaving",
            params.spawn_interval
        );
    }

    #[test]
    fn arrival_spawns_once_per_arrival() {
        let params = ShowParams {
            spawn: SpawnPolicy::Arrival,
            ..ShowParams::default()
        };
        let mut policy = Policy::default();
        let present = |f: u32| (10..100).contains(&f) || (200..220).contains(&f);
        let spawns: Vec<u32> = (0..300)
            .filter(|&f| {
                policy
                    .decide(&params, at(f as f64 / 60.0, present(f), 0))
                    .spawn
            })
            .collect();
        assert_eq!(spawns, [10, 200]);
    }

    #[test]
    fn the_key_spawns_only_with_a_silhouette_and_clears_once() {
        let params = ShowParams {
            spawn: SpawnPolicy::Key,
            ..ShowParams::default()
        };
        let mut policy = Policy::default();
        assert!(!policy.decide(&params, at(0.0, true, 0)).spawn);
        policy.request_spawn();
        let empty = Inputs {
            body_cells: 0,
            ..at(0.1, true, 0)
        };
        assert!(!policy.decide(&params, empty).spawn, "nothing to spawn");
        assert!(
            !policy.decide(&params, at(0.2, true, 0)).spawn,
            "the request was used"
        );
        policy.request_clear("key");
        assert_eq!(policy.decide(&params, at(0.3, true, 10)).clear, Some("key"));
        assert_eq!(policy.decide(&params, at(0.4, true, 10)).clear, None);
    }

    #[test]
    fn a_spawn_past_the_cap_clears_first() {
        let params = ShowParams {
            particle_cap: 2500,
            ..ShowParams::default()
        };
        let mut policy = Policy::default();
        let d = policy.decide(&params, at(0.0, true, 1000));
        assert_eq!(
            d,
            Decision {
                clear: None,
                spawn: true
            }
        );
        let d = policy.decide(&params, at(4.0, true, 2000));
        assert_eq!(
            d,
            Decision {
                clear: Some("particle cap"),
                spawn: true
            }
        );
    }

    #[test]
    fn a_low_frame_rate_clears_after_reset_after_seconds_and_not_before() {
        let params = ShowParams::default();
        let mut policy = Policy::default();
        // 60 fps for a second, then 5 fps (below the 10 fps rule).
        let mut wall = 0.0;
        let mut cleared_at = None;
        for f in 0..200 {
            wall += if f < 60 { 1.0 / 60.0 } else { 0.2 };
            let d = policy.decide(&params, at(wall, false, 5000));
            if let Some(why) = d.clear {
                assert_eq!(why, "low frame rate");
                cleared_at = Some(wall);
                break;
            }
        }
        let slow_from = 1.0;
        let at = cleared_at.expect("the rule never fired");
        // The smoothed rate falls below 10 fps within a second of slowing
        // down; the rule then waits `reset_after`.
        assert!(
            at >= slow_from + params.reset_after as f64,
            "cleared at {at}"
        );
        assert!(
            at <= slow_from + params.reset_after as f64 + 1.5,
            "cleared at {at}"
        );
        assert!(policy.fps() < 10.0);
    }

    #[test]
    fn an_empty_tank_is_never_reset_for_its_frame_rate() {
        let params = ShowParams::default();
        let mut policy = Policy::default();
        for f in 0..100 {
            let d = policy.decide(&params, at(f as f64 * 0.5, false, 0));
            assert_eq!(d.clear, None);
        }
    }
}
