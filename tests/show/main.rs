//! The show end to end: the real loop on the demo and on scripted cameras,
//! a fake camera's faults on the capture thread, touch, OSC, record and
//! replay, a one-minute soak, the styles on a pool, the camera against a
//! v4l2loopback device, the whole visitor falling as jelly, photographs of
//! rooms under the person rule.

mod app;
mod camera_faults;
mod look;
mod osc;
mod record;
mod soak;
mod touch;
mod v4l2loopback;
mod venue;
mod visitor;
