//! The show end to end: the real loop on the demo and on scripted cameras,
//! touch, OSC, record and replay, a one-minute soak, the styles on a pool.

mod app;
mod look;
mod osc;
mod record;
mod soak;
mod touch;
