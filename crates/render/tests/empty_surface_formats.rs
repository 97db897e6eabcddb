//! A window whose surface offered no texture format panicked when it opened
//! (the format was `formats[0]`). The choice is now a function that gives an
//! error for an empty list.

use render::pick_format;
use wgpu::TextureFormat as F;

#[test]
fn an_empty_list_of_surface_formats_is_an_error_not_a_panic() {
    let err = pick_format(&[]).expect_err("no format to pick");
    assert!(err.to_string().contains("no texture format"), "{err}");
}

#[test]
fn the_first_non_srgb_format_is_preferred_else_the_first() {
    let mixed = [F::Bgra8UnormSrgb, F::Bgra8Unorm, F::Rgba8Unorm];
    assert_eq!(pick_format(&mixed).unwrap(), F::Bgra8Unorm);
    assert_eq!(
        pick_format(&[F::Rgba8UnormSrgb]).unwrap(),
        F::Rgba8UnormSrgb
    );
}
