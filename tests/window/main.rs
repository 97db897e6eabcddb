//! The real window under Xvfb with real X input (xdotool): the window drill,
//! quitting, a window closed from outside, the tuning panel, the choice of
//! display.

mod common;
mod destroyed_from_outside;
mod displays;
mod drill;
mod panel;
