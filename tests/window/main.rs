//! The real window under Xvfb with real X input (xdotool): the window drill,
//! quitting, a window closed from outside, the tuning panel.

mod common;
mod destroyed_from_outside;
mod drill;
mod panel;
