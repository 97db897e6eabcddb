//! The runners: the window (with its panel and display choice), the
//! headless render, the soak, and `simulate`.

pub mod display;
pub mod headless;
pub mod panel;
pub mod simulate;
pub mod soak;
pub mod window;
