//! Kernels: 2D normalisation, gradients against finite differences, and the
//! support radius.

use sph_core::{KernelNorm, Kernels};
use std::f64::consts::PI;

const H: f32 = 0.02;

/// ∫ W dA over the disk, by the midpoint rule on rings.
fn integrate_radial(f: impl Fn(f32) -> f32) -> f64 {
    let rings = 20_000;
    let dr = H as f64 / rings as f64;
    (0..rings)
        .map(|k| (k as f64 + 0.5) * dr)
        .map(|r| f(r as f32) as f64 * 2.0 * PI * r * dr)
        .sum()
}

#[test]
fn two_d_density_kernel_integrates_to_one() {
    let k = Kernels::new(H, KernelNorm::TwoD);
    let total = integrate_radial(|r| k.poly6(r));
    // Midpoint rule with 20,000 rings: error far below 1e-4.
    assert!((total - 1.0).abs() < 1e-4, "∫W_rho = {total}");
}

#[test]
fn two_d_spiky_kernel_integrates_to_one() {
    let k = Kernels::new(H, KernelNorm::TwoD);
    let total = integrate_radial(|r| k.spiky(r));
    assert!((total - 1.0).abs() < 1e-4, "∫W_spiky = {total}");
}

#[test]
fn two_d_viscosity_laplacian_matches_its_kernel() {
    // Mueller's viscosity kernel is normalised through its Laplacian: the
    // 2D constant 40/(π h⁵) makes ∫ (h - r) · 40/(π h⁵) · r² ... consistent with
    // the 3D one up to dimension; here we check the closed form of the integral
    // of the Laplacian weight (h - r) over the disk: π h³ / 3.
    let k = Kernels::new(H, KernelNorm::TwoD);
    let total = integrate_radial(|r| k.visc_lap(r));
    let expected = k.visc_coef as f64 * PI * (H as f64).powi(3) / 3.0;
    assert!(
        (total / expected - 1.0).abs() < 1e-4,
        "∫∇²W = {total}, expected {expected}"
    );
    assert!(
        (k.visc_coef as f64 - 40.0 / (PI * (H as f64).powi(5))).abs() / (k.visc_coef as f64) < 1e-6
    );
}

#[test]
fn three_d_constants_are_the_papers() {
    let k = Kernels::new(H, KernelNorm::ThreeD);
    let h = H as f64;
    let rel = |a: f32, b: f64| (a as f64 / b - 1.0).abs();
    assert!(rel(k.poly6_coef, 315.0 / (64.0 * PI * h.powi(9))) < 1e-5);
    assert!(rel(k.spiky_coef, 45.0 / (PI * h.powi(6))) < 1e-5);
    assert!(rel(k.visc_coef, 45.0 / (PI * h.powi(6))) < 1e-5);
}

#[test]
fn spiky_gradient_matches_finite_differences() {
    let k = Kernels::new(H, KernelNorm::TwoD);
    let eps = 1e-6f64;
    for &(x, y) in &[
        (0.003f32, 0.001f32),
        (-0.01, 0.004),
        (0.0, -0.015),
        (0.012, 0.012),
        (0.0005, 0.0),
    ] {
        let [gx, gy] = k.spiky_grad(x, y);
        let w = |x: f64, y: f64| {
            let r = (x * x + y * y).sqrt();
            if r >= H as f64 {
                0.0
            } else {
                k.spiky_coef as f64 / 3.0 * (H as f64 - r).powi(3)
            }
        };
        let (xd, yd) = (x as f64, y as f64);
        let fx = (w(xd + eps, yd) - w(xd - eps, yd)) / (2.0 * eps);
        let fy = (w(xd, yd + eps) - w(xd, yd - eps)) / (2.0 * eps);
        let scale = (fx.abs() + fy.abs()).max(1.0);
        // f32 kernel against an f64 central difference: 1e-4 relative.
        assert!(
            (gx as f64 - fx).abs() / scale < 1e-4,
            "d/dx at ({x},{y}): {gx} vs {fx}"
        );
        assert!(
            (gy as f64 - fy).abs() / scale < 1e-4,
            "d/dy at ({x},{y}): {gy} vs {fy}"
        );
    }
}

#[test]
fn poly6_gradient_is_consistent_with_the_kernel_shape() {
    // W_rho'(r) = -6 r c (h² - r²)²: check by finite differences at a few radii.
    let k = Kernels::new(H, KernelNorm::TwoD);
    for &r in &[0.002f32, 0.007, 0.013, 0.019] {
        let e = 1e-5;
        let fd = (k.poly6(r + e) - k.poly6(r - e)) / (2.0 * e);
        let exact = -6.0 * r * k.poly6_coef * (k.h2 - r * r).powi(2);
        assert!(
            (fd / exact - 1.0).abs() < 2e-2,
            "W' at {r}: {fd} vs {exact}"
        );
    }
}

#[test]
fn all_kernels_vanish_at_and_beyond_the_support() {
    for norm in [KernelNorm::TwoD, KernelNorm::ThreeD] {
        let k = Kernels::new(H, norm);
        for r in [H, H * 1.0001, 2.0 * H, 10.0] {
            assert_eq!(k.poly6(r), 0.0, "W_rho({r})");
            assert_eq!(k.spiky(r), 0.0, "W_spiky({r})");
            assert_eq!(k.visc_lap(r), 0.0, "lapW_vis({r})");
            assert_eq!(k.spiky_grad(r, 0.0), [0.0, 0.0], "gradW({r})");
        }
        assert!(k.poly6(0.999 * H) > 0.0);
    }
}
