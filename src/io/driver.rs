//! The one driver behind every runner: the window, a headless render, the
//! soak and a replay. A clock and the inputs (remote control, the config
//! file, a tape that records or plays) step the show a frame at a time; the
//! runner only draws the result where it draws (a window, PNG files, or
//! nowhere). Keys and the panel reach the show through its methods, as the
//! inputs here do, so a recording holds them all the same way.

use crate::config::ConfigWatch;
use crate::io::osc::{Listener, Publisher};
use crate::io::record::{Recorder, Replay};
use crate::{Error, Show};
use std::time::Instant;

/// Where a run's time comes from.
#[derive(Clone, Copy, Debug)]
pub enum Clock {
    /// Seconds since the run began: the exhibition and the soak, whose
    /// low-frame-rate rule must see the machine's real speed.
    Real(Instant),
    /// Frame n at n / `rate` seconds, whatever the machine's speed: a
    /// headless render, the same frame for frame every time.
    Fixed {
        /// Frames a second.
        rate: f64,
    },
}

impl Clock {
    /// A real clock starting now.
    pub fn real() -> Self {
        Clock::Real(Instant::now())
    }

    /// The time of frame `frame` [s].
    fn at(&self, frame: u64) -> f64 {
        match self {
            Clock::Real(start) => start.elapsed().as_secs_f64(),
            Clock::Fixed { rate } => frame as f64 / rate,
        }
    }
}

/// What the driver records or plays.
#[derive(Debug, Default)]
pub enum Tape {
    /// Neither.
    #[default]
    None,
    /// Every frame recorded.
    Record(Recorder),
    /// Every frame played from a recording, at the recorded times; the
    /// clock and the live inputs are not read.
    Replay(Replay),
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// A frame was stepped.
    Stepped,
    /// The recording played has no frame left; nothing was stepped.
    TapeEnded,
}

/// A clock, the inputs and a tape, stepping a show.
#[derive(Debug)]
pub struct Driver {
    clock: Clock,
    osc: Option<Listener>,
    osc_out: Option<Publisher>,
    watch: Option<ConfigWatch>,
    tape: Tape,
    frames: u64,
}

impl Driver {
    /// A driver on `clock` with no inputs and no tape.
    pub fn new(clock: Clock) -> Self {
        Self {
            clock,
            osc: None,
            osc_out: None,
            watch: None,
            tape: Tape::None,
            frames: 0,
        }
    }

    /// Takes remote-control messages from `osc` before each frame.
    pub fn with_osc(mut self, osc: Option<Listener>) -> Self {
        self.osc = osc;
        self
    }

    /// Sends the show's events through `publisher` after each live frame.
    pub fn with_osc_out(mut self, publisher: Option<Publisher>) -> Self {
        self.osc_out = publisher;
        self
    }

    /// The remote-control listener, if any.
    pub fn osc(&self) -> Option<&Listener> {
        self.osc.as_ref()
    }

    /// Does what the remote control sent since the last frame, now.
    pub fn poll_osc(&mut self, show: &mut Show) {
        if let Some(osc) = &mut self.osc {
            osc.poll(show);
        }
    }

    /// The event sender, if any.
    pub fn osc_out(&self) -> Option<&Publisher> {
        self.osc_out.as_ref()
    }

    /// Takes the config file's saved edits, when [`Self::reload`] looks.
    pub fn with_watch(mut self, watch: Option<ConfigWatch>) -> Self {
        self.watch = watch;
        self
    }

    /// Records every frame, or plays them from a recording.
    pub fn with_tape(mut self, tape: Tape) -> Self {
        self.tape = tape;
        self
    }

    /// Frames stepped.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Whether it plays a recording.
    pub fn replaying(&self) -> bool {
        matches!(self.tape, Tape::Replay(_))
    }

    /// The config file it watches, if any.
    pub fn config_path(&self) -> Option<&std::path::Path> {
        self.watch.as_ref().map(|w| w.path())
    }

    /// Steps the next frame: the live inputs and the clock's time, or the
    /// recording's next frame. A frame that panics is caught and the tank
    /// started afresh ([`Show::frame_guarded`]). An error only when the
    /// recording played cannot be read on.
    pub fn step(&mut self, show: &mut Show) -> Result<Step, Error> {
        match &mut self.tape {
            Tape::Replay(replay) => {
                if !replay.step(show)? {
                    return Ok(Step::TapeEnded);
                }
            }
            tape => {
                if let Some(osc) = &mut self.osc {
                    osc.poll(show);
                }
                let wall = self.clock.at(self.frames);
                let outcome = show.frame_guarded(wall);
                if let Some(out) = &mut self.osc_out {
                    out.after_frame(wall, show.stats(), outcome.as_ref().err());
                }
                if let Tape::Record(recorder) = tape {
                    recorder.record(wall, show);
                }
            }
        }
        self.frames += 1;
        Ok(Step::Stepped)
    }

    /// Takes the config file's new state when it changed (at once when
    /// `now`), and says so in a line for the overlay: a bad edit is logged
    /// and the show goes on as it was. None when there was nothing to take.
    pub fn reload(&mut self, show: &mut Show, now: bool) -> Option<String> {
        let watch = self.watch.as_mut()?;
        let result = if now {
            Some(watch.load())
        } else {
            watch.poll()
        };
        match result? {
            Ok(config) => {
                let cleared = show.apply_config(config);
                let msg = format!(
                    "config reloaded from {}{}",
                    watch.path().display(),
                    if cleared { " (new tank: cleared)" } else { "" }
                );
                log::warn!("{msg}");
                Some(msg)
            }
            Err(e) => {
                log::error!("{e}; keeping the running config");
                Some(format!("config not reloaded: {e}"))
            }
        }
    }
}
