//! What changes a show besides its camera: the verbs the keys, OSC and the
//! config reload call. A show that records keeps each one, in order, for the
//! frame it came before ([`crate::Show::take_journal`]); a replay calls the
//! same verbs again at the same frames.

use crate::config::{Config, ConfigChanges, Mode};

/// One verb called on the show.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// `request_spawn`.
    Spawn,
    /// `request_clear`.
    Clear,
    /// `set_mode`.
    Mode(Mode),
    /// `toggle_pause`.
    Pause,
    /// `apply_config`, with the whole configuration taken (what recordings
    /// of formats 1 and 2 hold; also kept when a configuration cannot be
    /// compared).
    Config(Box<Config>),
    /// `apply_config`, with the keys where the configuration taken differed
    /// from the show's at the time: a dragged slider is one key a frame.
    Changes(ConfigChanges),
    /// `recalibrate` (B).
    Recalibrate,
    /// `toggle_mirror` (M).
    Mirror,
    /// Not a verb: the picture a jelly body spawned in this frame was given
    /// (the `picture` style), kept so that a replay, which has no camera
    /// frames, draws the same; a replay hands it to that spawn
    /// ([`crate::Show::feed_picture`]).
    Picture(Box<capture::Picture>),
}
