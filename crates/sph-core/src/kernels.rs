//! The smoothing kernels of eqs. (6)-(8), with 2D or the paper's 3D constants.
//!
//! All kernels vanish at and beyond the support radius r_e. The solver uses
//! the `*_coef` constants directly in its vectorised loops; the functions here
//! are the readable reference the tests check against.

use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

/// Normalisation of the kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum KernelNorm {
    /// Kernels normalised over the plane: densities come out in kg/m².
    #[default]
    TwoD,
    /// The constants printed in the paper (normalised over space). Only
    /// rescales k and μ, but densities then have no physical meaning.
    ThreeD,
}

/// Precomputed kernel constants for one support radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernels {
    /// Support radius r_e [m].
    pub h: f32,
    /// r_e².
    pub h2: f32,
    /// W_rho(r) = poly6_coef · (r_e² - r²)³, eq. (6).
    pub poly6_coef: f32,
    /// ∇W_press(r) = -spiky_coef · (r_e - r)² · r/|r|, eq. (7).
    pub spiky_coef: f32,
    /// ∇²W_vis(r) = visc_coef · (r_e - r), eq. (8).
    pub visc_coef: f32,
}

impl Kernels {
    /// Kernel constants for support radius `h` and the chosen normalisation.
    pub fn new(h: f32, norm: KernelNorm) -> Self {
        let (poly6_coef, spiky_coef, visc_coef) = match norm {
            KernelNorm::TwoD => (
                4.0 / (PI * h.powi(8)),
                30.0 / (PI * h.powi(5)),
                40.0 / (PI * h.powi(5)),
            ),
            KernelNorm::ThreeD => (
                315.0 / (64.0 * PI * h.powi(9)),
                45.0 / (PI * h.powi(6)),
                45.0 / (PI * h.powi(6)),
            ),
        };
        Self {
            h,
            h2: h * h,
            poly6_coef,
            spiky_coef,
            visc_coef,
        }
    }

    /// Density kernel W_rho at distance `r`, eq. (6).
    pub fn poly6(&self, r: f32) -> f32 {
        if r >= self.h {
            return 0.0;
        }
        let t = self.h2 - r * r;
        self.poly6_coef * t * t * t
    }

    /// Gradient of the pressure kernel for the offset vector `(dx, dy)`, eq. (7).
    pub fn spiky_grad(&self, dx: f32, dy: f32) -> [f32; 2] {
        let r = (dx * dx + dy * dy).sqrt();
        if r >= self.h || r == 0.0 {
            return [0.0, 0.0];
        }
        let t = self.h - r;
        let s = -self.spiky_coef * t * t / r;
        [s * dx, s * dy]
    }

    /// The spiky kernel itself, whose gradient is eq. (7) (2D normalisation:
    /// 10/(π h⁵) (h - r)³). Used to check the gradient numerically.
    pub fn spiky(&self, r: f32) -> f32 {
        if r >= self.h {
            return 0.0;
        }
        self.spiky_coef / 3.0 * (self.h - r).powi(3)
    }

    /// Laplacian of the viscosity kernel at distance `r`, eq. (8).
    pub fn visc_lap(&self, r: f32) -> f32 {
        if r >= self.h {
            return 0.0;
        }
        self.visc_coef * (self.h - r)
    }
}
