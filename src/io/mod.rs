//! What goes in and out of a running show: OSC commands and events,
//! record/replay, the [`driver::Driver`] that feeds them to a show each
//! frame, and the frame source the command line names.

pub mod driver;
pub mod osc;
pub mod record;
pub mod source;
