//! Every coefficient of the solver, with units, defaults and validation.
//!
//! Units are SI in two dimensions: lengths in metres, masses in kilograms,
//! densities in kg/m² (a 2D density: mass per unit area).

use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;

use crate::kernels::KernelNorm;
use crate::material::{Material, MaterialProps};
use crate::melt::MeltParams;

/// Which discretisation of the pressure force, eq. (4), the solver uses.
///
/// Both forms are printed with a factor 1/2 (the paper's `(p_j - p_i)/2`,
/// Mueller's `(p_i + p_j)/2`). With it, the SPH sum estimates only half of
/// the pressure gradient (Σ V_j p_i ∇W vanishes, Σ V_j p_j ∇W is the whole
/// gradient), so water settles at twice the hydrostatic pressure. The solver
/// drops the 1/2 so that `rutsubo`'s k is the true stiffness: the printed forms
/// are these with k doubled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PressureForm {
    /// Mueller et al.'s `-Σ m (p_i + p_j) / ρ_j ∇W`. Antisymmetric between
    /// pairs, so it conserves momentum: the default, because piles of bodies
    /// must not drift sideways on their own.
    #[default]
    Symmetric,
    /// The paper's eq. (4), `Σ m (p_j - p_i) / ρ_j ∇W(r_ij)` (as in MPS).
    /// Insensitive to a constant pressure offset, but not antisymmetric,
    /// so it does not conserve momentum. Kept for comparison with the paper.
    Difference,
}

/// The tank: an axis-aligned box from (0, 0) to (width, height), y up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// Inner width of the tank [m].
    pub width: f32,
    /// Inner height of the tank [m].
    pub height: f32,
}

/// Velocity damping of deep particles (paper section 2.5.2).
///
/// Depth is measured from the top of the contiguous column of occupied grid
/// cells above a particle, so a body still falling through the air above the
/// water does not count as water above it. The damping ramps linearly from
/// nothing at `start_depth` to full at `full_depth`; at full depth the speed
/// halves every `half_life` seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthDamping {
    /// Switch the damping on or off.
    pub enabled: bool,
    /// Depth below the surface where damping begins [m].
    pub start_depth: f32,
    /// Depth where damping reaches full strength [m].
    pub full_depth: f32,
    /// Time in which full damping halves a particle's speed [s].
    pub half_life: f32,
}

impl Default for DepthDamping {
    /// Off: FLIP's deep water is at rest without it (0.07 mm/s in a tank
    /// 1.3 m deep); the paper's WCSPH set-up ([`Params::paper_wcsph`])
    /// switches it on.
    fn default() -> Self {
        Self {
            enabled: false,
            start_depth: 0.4,
            full_depth: 0.8,
            half_life: 0.1,
        }
    }
}

/// How each frame is cut into substeps (every solver).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeStepping {
    /// Upper bound on substeps per frame; when the stability limit asks for
    /// more, the substeps get longer instead, so a frame always advances its
    /// full time and the show never slows down.
    pub max_substeps: u32,
}

impl Default for TimeStepping {
    fn default() -> Self {
        Self { max_substeps: 30 }
    }
}

/// Which method advances the particles (see `solvers/`; each has its entry
/// in [`crate::solver::registration`]).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default, strum::VariantArray,
)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    /// FLIP on the GPU where the program has one and it measures faster
    /// than the CPU, else on the CPU. This crate knows no GPU: a [`crate::Solver`] alone runs `flip`, and
    /// the program that has a GPU solver installs it
    /// ([`crate::Solver::install`]).
    #[default]
    Auto,
    /// The paper's weakly compressible SPH, eqs. (2)-(8): accurate, but its
    /// time step is tied to the speed of sound.
    Wcsph,
    /// FLIP: particles carry velocity, a grid solves the pressure Poisson
    /// equation to convergence; the time step follows the flow.
    Flip,
    /// FLIP in compute shaders (the `sph-gpu` crate), after `flip` (its
    /// crate says where they differ); a program without it runs `flip`.
    GpuFlip,
}

impl SolverKind {
    /// Whether a method of kind `running` does what this kind asks for.
    pub fn is_met_by(self, running: SolverKind) -> bool {
        self == running || (self == Self::Auto && matches!(running, Self::Flip | Self::GpuFlip))
    }
}

/// Parameters only the WCSPH solver reads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WcsphParams {
    /// Pressure stiffness k of eq. (3) [m²/s²]. It sets the speed of sound
    /// ([`Params::sound_speed`]), which limits the time step, and how much
    /// the water compresses under its own weight (about g·depth/k on average).
    pub pressure_stiffness: f32,
    /// Clamp negative pressures to zero (no tensile pull at free surfaces).
    pub clamp_negative_pressure: bool,
    /// Discretisation of eq. (4).
    pub pressure_form: PressureForm,
    /// Count the walls as fluid at rest density in the density and pressure
    /// sums, so particles near a wall are not short of neighbours (see
    /// `solvers/wcsph/walls.rs`). Off reproduces the paper's bare clamping.
    pub wall_compensation: bool,
    /// Courant number: a substep lets sound travel at most this fraction of
    /// the support radius. Dimensionless.
    pub cfl: f32,
    /// Dynamic viscosity μ of eq. (5) [kg/s in 2D]. (FLIP's viscosity is
    /// its PIC share, `1 - flip.flip_ratio`.)
    pub viscosity: f32,
}

impl Default for WcsphParams {
    fn default() -> Self {
        Self {
            pressure_stiffness: 50.0,
            clamp_negative_pressure: true,
            pressure_form: PressureForm::Symmetric,
            wall_compensation: true,
            cfl: 0.5,
            viscosity: 2.0,
        }
    }
}

/// Parameters only the FLIP solver reads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlipParams {
    /// Edge of a pressure grid cell in particle spacings. 2 puts four
    /// particles in a cell at rest, the usual FLIP density.
    pub cell_size: f32,
    /// Share of FLIP (grid velocity change) against PIC (grid velocity) in
    /// each particle's new velocity, 0..=1. Lower is calmer and more viscous.
    pub flip_ratio: f32,
    /// A substep moves no particle further than this many grid cells.
    pub cfl: f32,
    /// The pressure solve stops when no cell's volume changes by more than
    /// this fraction in a substep.
    pub pressure_tolerance: f32,
    /// Most conjugate-gradient iterations of one pressure solve.
    pub max_iterations: u32,
    /// Fraction of a cell's excess particle density pushed out per substep
    /// (drift compensation: keeps the water at rest density). 0 is off.
    pub drift_compensation: f32,
    /// Fraction of the overlap of two particles closer than their spacing
    /// removed per substep (keeps them evenly spread, no clumps). 0 is off.
    pub separation: f32,
    /// Density of jelly over the rest density of water: above 1 a body
    /// sinks, below 1 it floats. (WCSPH gives every particle the same mass.)
    pub jelly_density: f32,
}

impl Default for FlipParams {
    fn default() -> Self {
        Self {
            cell_size: 2.0,
            flip_ratio: 0.9,
            cfl: 2.0,
            pressure_tolerance: 1e-3,
            max_iterations: 100,
            drift_compensation: 0.5,
            separation: 0.3,
            jelly_density: 1.0,
        }
    }
}

/// All parameters of the simulation: what every solver shares, then one
/// section per solver.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Which solver runs.
    pub solver: SolverKind,
    /// The simulation domain.
    pub tank: Tank,
    /// Distance between neighbouring particles when spawned [m]. One camera
    /// cell becomes one particle at this spacing.
    pub particle_spacing: f32,
    /// Radius of influence r_e of every kernel [m]; also the cell of the
    /// neighbour grid and of the depth measurement.
    pub support_radius: f32,
    /// Rest density ρ_0, the paper's "threshold density" [kg/m²].
    pub rest_density: f32,
    /// Body force per unit mass, eq. (1) [m/s²]. Real gravity by default;
    /// `[0, -1.5]` is the slow motion of earlier versions.
    pub gravity: Vec2,
    /// Kernel normalisation constants: 2D (correct densities) or the paper's 3D.
    pub kernel_norm: KernelNorm,
    /// Factor applied to the tangential velocity of a particle that hit a
    /// wall (section 2.5.1). 1 is frictionless, 0 sticks.
    pub wall_friction: f32,
    /// Deep-water damping (section 2.5.2).
    pub depth_damping: DepthDamping,
    /// Substepping.
    pub time_stepping: TimeStepping,
    /// Divergence guard: speeds above this are clamped and counted [m/s].
    pub max_speed: f32,
    /// The paper's WCSPH.
    pub wcsph: WcsphParams,
    /// FLIP.
    pub flip: FlipParams,
    /// Colours melting together where the water mixes (the tank's pass
    /// after each frame, [`crate::melt`]).
    pub melt: MeltParams,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            solver: SolverKind::Auto,
            tank: Tank {
                width: 3.84,
                height: 2.56,
            },
            particle_spacing: 0.01,
            support_radius: 0.02,
            rest_density: 1000.0,
            gravity: Vec2::new(0.0, -9.81),
            kernel_norm: KernelNorm::TwoD,
            wall_friction: 0.5,
            depth_damping: DepthDamping::default(),
            time_stepping: TimeStepping::default(),
            max_speed: 20.0,
            wcsph: WcsphParams::default(),
            flip: FlipParams::default(),
            melt: MeltParams::default(),
        }
    }
}

impl Params {
    /// The row of `material` in the material table.
    pub fn material(&self, material: Material) -> MaterialProps {
        match material {
            Material::Water => MaterialProps {
                density_ratio: 1.0,
                linked: false,
            },
            Material::Jelly => MaterialProps {
                density_ratio: self.flip.jelly_density,
                linked: true,
            },
        }
    }
}

impl Params {
    /// The paper's set-up as earlier versions ran it: WCSPH with the slow-motion
    /// gravity its speed of sound can afford, damped deep under the surface.
    pub fn paper_wcsph() -> Self {
        Self {
            solver: SolverKind::Wcsph,
            gravity: Vec2::new(0.0, -1.5),
            depth_damping: DepthDamping {
                enabled: true,
                ..DepthDamping::default()
            },
            ..Self::default()
        }
    }
}

/// A parameter with a value it cannot take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("parameter `{key}` = {value}: {reason}")]
pub struct ParamError {
    /// The full dotted key as in the config file, e.g. `sph.support_radius`.
    pub key: &'static str,
    /// The offending value, as written.
    pub value: String,
    /// What the value must be.
    pub reason: &'static str,
}

/// `Ok` when `value` is finite and `ok`, else the error naming `key`: the
/// rule every section's validation is written with (the app's too).
pub fn check(
    key: &'static str,
    value: f32,
    ok: bool,
    reason: &'static str,
) -> Result<(), ParamError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(ParamError {
            key,
            value: value.to_string(),
            reason,
        })
    }
}

/// One rule of [`Params::validate`], as [`check`]'s arguments: the key, its
/// value, whether the value passes, and what it must be.
type Rule = (&'static str, f32, bool, &'static str);

/// [`check`] of each rule in turn: the first that fails is the error.
fn check_all(rules: &[Rule]) -> Result<(), ParamError> {
    rules
        .iter()
        .try_for_each(|&(key, value, ok, reason)| check(key, value, ok, reason))
}

/// The rule that `value` is finite, which [`check`] asks of every value.
fn finite(key: &'static str, value: f32, reason: &'static str) -> Rule {
    (key, value, true, reason)
}

/// The rule that `value` is greater than zero.
fn positive(key: &'static str, value: f32, reason: &'static str) -> Rule {
    (key, value, value > 0.0, reason)
}

/// The rule that `value` is zero or greater.
fn not_negative(key: &'static str, value: f32, reason: &'static str) -> Rule {
    (key, value, value >= 0.0, reason)
}

/// The rule that `value` lies in `range`.
fn within(key: &'static str, value: f32, range: RangeInclusive<f32>, reason: &'static str) -> Rule {
    (key, value, range.contains(&value), reason)
}

/// The rule that `value` is a fraction, in 0..=1.
fn fraction(key: &'static str, value: f32) -> Rule {
    within(key, value, 0.0..=1.0, "must lie in 0..=1")
}

/// The rule that `value` lies in (0, `max`].
fn positive_up_to(key: &'static str, value: f32, max: f32, reason: &'static str) -> Rule {
    (key, value, value > 0.0 && value <= max, reason)
}

/// The rule that the count `value` lies in `range`.
fn count_within(
    key: &'static str,
    value: u32,
    range: RangeInclusive<u32>,
    reason: &'static str,
) -> Rule {
    (key, value as f32, range.contains(&value), reason)
}

impl Params {
    /// Checks every value; the first bad one is named in the error.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_all(&self.shared_rules())?;
        check_all(&self.damping_and_limit_rules())?;
        check_all(&self.wcsph_rules())?;
        check_all(&self.flip_rules())?;
        check_all(&self.melt_rules())
    }

    /// The rules of the colours' melting.
    fn melt_rules(&self) -> [Rule; 3] {
        [
            within(
                "sph.melt.rate",
                self.melt.rate,
                0.0..=100.0,
                "must lie in 0..=100 per second (0: off)",
            ),
            positive_up_to(
                "sph.melt.mixing_speed",
                self.melt.mixing_speed,
                100.0,
                "must lie in (0, 100] m/s",
            ),
            positive_up_to(
                "sph.melt.reach",
                self.melt.reach,
                1.0,
                "must lie in (0, 1] m",
            ),
        ]
    }

    /// The rules of what every solver shares: the tank, the particles, the
    /// kernel and its grid, gravity and the walls.
    fn shared_rules(&self) -> [Rule; 9] {
        let (spacing, radius) = (self.particle_spacing, self.support_radius);
        let (side, length) = self.longer_side();
        [
            positive(
                "sph.tank.width",
                self.tank.width,
                "must be a positive length in metres",
            ),
            positive(
                "sph.tank.height",
                self.tank.height,
                "must be a positive length in metres",
            ),
            positive("sph.particle_spacing", spacing, "must be positive [m]"),
            (
                "sph.support_radius",
                radius,
                radius >= spacing && radius <= 4.0 * spacing,
                "must lie between 1 and 4 times sph.particle_spacing [m]",
            ),
            (
                side,
                length,
                self.cells_of_edge(radius) <= 64.0e6,
                "tank too large for the support radius (more than 64 million grid cells)",
            ),
            positive(
                "sph.rest_density",
                self.rest_density,
                "must be positive [kg/m²]",
            ),
            finite("sph.gravity.x", self.gravity.x, "must be finite [m/s²]"),
            finite("sph.gravity.y", self.gravity.y, "must be finite [m/s²]"),
            fraction("sph.wall_friction", self.wall_friction),
        ]
    }

    /// The rules of deep-water damping, of substepping and of the speed limit.
    fn damping_and_limit_rules(&self) -> [Rule; 5] {
        let d = &self.depth_damping;
        [
            not_negative(
                "sph.depth_damping.start_depth",
                d.start_depth,
                "must be zero or positive [m]",
            ),
            (
                "sph.depth_damping.full_depth",
                d.full_depth,
                d.full_depth > d.start_depth,
                "must be greater than depth_damping.start_depth [m]",
            ),
            positive(
                "sph.depth_damping.half_life",
                d.half_life,
                "must be positive [s]",
            ),
            count_within(
                "sph.time_stepping.max_substeps",
                self.time_stepping.max_substeps,
                1..=1000,
                "must lie in 1..=1000",
            ),
            positive("sph.max_speed", self.max_speed, "must be positive [m/s]"),
        ]
    }

    /// The rules of the WCSPH section.
    fn wcsph_rules(&self) -> [Rule; 3] {
        let w = &self.wcsph;
        [
            positive(
                "sph.wcsph.pressure_stiffness",
                w.pressure_stiffness,
                "must be positive [m²/s²]",
            ),
            positive_up_to("sph.wcsph.cfl", w.cfl, 1.0, "must lie in (0, 1]"),
            not_negative(
                "sph.wcsph.viscosity",
                w.viscosity,
                "must be zero or positive [kg/s]",
            ),
        ]
    }

    /// The rules of the FLIP section.
    fn flip_rules(&self) -> [Rule; 9] {
        let f = &self.flip;
        // Named like the kernel grid's rule: the tank side, with the cell
        // size in the reason, so a tank set too large is named as such.
        let (side, length) = self.longer_side();
        let pressure_cells = self.cells_of_edge(f.cell_size * self.particle_spacing);
        [
            within(
                "sph.flip.cell_size",
                f.cell_size,
                1.0..=4.0,
                "must lie in 1..=4 particle spacings",
            ),
            (
                side,
                length,
                pressure_cells <= 16.0e6,
                "tank too large for sph.flip.cell_size (more than 16 million pressure cells)",
            ),
            fraction("sph.flip.flip_ratio", f.flip_ratio),
            positive_up_to("sph.flip.cfl", f.cfl, 5.0, "must lie in (0, 5] grid cells"),
            positive_up_to(
                "sph.flip.pressure_tolerance",
                f.pressure_tolerance,
                0.1,
                "must lie in (0, 0.1]",
            ),
            count_within(
                "sph.flip.max_iterations",
                f.max_iterations,
                1..=10_000,
                "must lie in 1..=10000",
            ),
            fraction("sph.flip.drift_compensation", f.drift_compensation),
            fraction("sph.flip.separation", f.separation),
            within(
                "sph.flip.jelly_density",
                f.jelly_density,
                0.2..=5.0,
                "must lie in 0.2..=5 (times the rest density of water)",
            ),
        ]
    }

    /// The key and length [m] of the tank's longer side (the width when
    /// they are equal): the side that a rule on the tank's cell count names.
    fn longer_side(&self) -> (&'static str, f32) {
        if self.tank.height > self.tank.width {
            ("sph.tank.height", self.tank.height)
        } else {
            ("sph.tank.width", self.tank.width)
        }
    }

    /// How many square cells of edge `cell` [m] cover the tank.
    fn cells_of_edge(&self, cell: f32) -> f64 {
        (self.tank.width / cell) as f64 * (self.tank.height / cell) as f64
    }

    /// Speed of sound c = sqrt(k) of the linear equation of state [m/s].
    pub fn sound_speed(&self) -> f32 {
        self.wcsph.pressure_stiffness.sqrt()
    }
}

impl Params {
    /// Particle mass [kg] such that a square lattice at `particle_spacing`
    /// has exactly the rest density, so a freshly spawned body neither
    /// explodes nor collapses.
    pub fn particle_mass(&self) -> f32 {
        let k = crate::kernels::Kernels::new(self.support_radius, self.kernel_norm);
        let s = self.particle_spacing;
        let n = (self.support_radius / s).ceil() as i32;
        let mut sum = 0.0f64;
        for a in -n..=n {
            for b in -n..=n {
                let r = s * ((a * a + b * b) as f32).sqrt();
                sum += k.poly6(r) as f64;
            }
        }
        (self.rest_density as f64 / sum) as f32
    }
}
