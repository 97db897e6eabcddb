// Shared by every kernel of the GPU FLIP: the frame's constants and the
// MAC grid's index rules, as sph-core's `Shape` lays them out. Cell (i, j)
// is centred at ((i + 1/2) dx, (j + 1/2) dx); u face (i, j) is its left
// side, v face (i, j) its bottom.

struct Sim {
    nx: u32,
    ny: u32,
    // Particles.
    n: u32,
    // Workgroups of a pass over the cells (the partial sums' length).
    groups: u32,
    dx: f32,
    inv_dx: f32,
    dt: f32,
    flip_ratio: f32,
    gravity_x: f32,
    gravity_y: f32,
    width: f32,
    height: f32,
    friction: f32,
    max_speed: f32,
    spacing: f32,
    // Half of `flip.separation`.
    separation: f32,
    // Particles a cell holds at rest.
    rest_fill: f32,
    // dx² times `flip.drift_compensation`.
    drift_scale: f32,
    rest_density: f32,
    has_solid: u32,
    // Particles a coupling (the springs) moves.
    coupled: u32,
    // Depth damping (sph-core's `Damper`): on, the depth where it starts
    // [m], 1 / the depth of its ramp [1/m], and the exponent of 2 of its
    // factor at full depth over a substep.
    damping: u32,
    damp_start: f32,
    damp_inv_ramp: f32,
    damp_rate: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> sim: Sim;

const WG: u32 = 256u;

// Fixed point of the transfer to the grid: integer sums are the same
// whatever order the threads add in. A face sums velocity times weight at
// 2^-16 m/s (the guard caps a particle at `max_speed`, so a face overflows
// only past 32,768 m/s of summed weight, over 1,600 particles at 20 m/s on
// one face), weight and density ratio times weight at 2^-20 (2,048).
const VEL_SCALE: f32 = 65536.0;
const WEIGHT_SCALE: f32 = 1048576.0;

fn cell(i: u32, j: u32) -> u32 {
    return j * sim.nx + i;
}

fn u_face(i: u32, j: u32) -> u32 {
    return j * (sim.nx + 1u) + i;
}

fn v_face(i: u32, j: u32) -> u32 {
    return j * sim.nx + i;
}

// Not a NaN or an infinity, by the bits: WGSL lets a compiler assume that
// float arithmetic never makes either, so a comparison cannot be trusted.
fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn finite2(v: vec2<f32>) -> bool {
    return finite(v.x) && finite(v.y);
}

fn fixed(x: f32, scale: f32) -> i32 {
    return i32(round(x * scale));
}

// The cell holding a point (clamped to the grid).
fn cell_of(p: vec2<f32>) -> u32 {
    let g = p * sim.inv_dx;
    let i = u32(clamp(floor(g.x), 0.0, f32(sim.nx - 1u)));
    let j = u32(clamp(floor(g.y), 0.0, f32(sim.ny - 1u)));
    return cell(i, j);
}
