// The grid between the transfers: face velocities from the sums, gravity,
// walls and the moving solid's faces; then each cell's diagonal of the
// pressure matrix, the pressure and drift right-hand sides and its fill.

@group(0) @binding(1) var<storage, read_write> u_sums: array<i32>;
@group(0) @binding(2) var<storage, read_write> v_sums: array<i32>;
@group(0) @binding(3) var<storage, read_write> fill_sums: array<i32>;
@group(0) @binding(4) var<storage, read_write> counts: array<u32>;
// Each face: (velocity, velocity as transferred, coefficient, drift).
@group(0) @binding(5) var<storage, read_write> u_faces: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> v_faces: array<vec4<f32>>;
// Faces a moving solid closes: (coefficient, velocity); a negative
// coefficient leaves the face open.
@group(0) @binding(7) var<storage, read_write> solid_u: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read_write> solid_v: array<vec2<f32>>;
@group(0) @binding(9) var<storage, read_write> solid_cells: array<u32>;
// Each cell: (diagonal, pressure rhs, drift rhs, fill); diagonal 0 off the fluid.
@group(0) @binding(10) var<storage, read_write> cell_data: array<vec4<f32>>;
// Depth damping's surface: the height [m] of the top of the run of
// occupied cells (holding a particle) each cell belongs to, 0 where empty
// (sph-core's `Surface`).
@group(0) @binding(11) var<storage, read_write> top: array<f32>;

// Most excess density (a fraction of rest) drift compensation answers at
// once, and the dead band under rest where underfull cells do not contract:
// sph-core's MAX_EXCESS and CONTRACT_DEAD_BAND, set by the pipeline.
override MAX_EXCESS: f32;
override CONTRACT_DEAD_BAND: f32;

// (velocity, coefficient) of a face from its sums; weight > 0 reached.
fn average(s: vec3<i32>) -> vec3<f32> {
    let w = f32(s.y) / WEIGHT_SCALE;
    if (w > 0.0) {
        let density = f32(s.z) / WEIGHT_SCALE;
        return vec3<f32>(f32(s.x) / VEL_SCALE / w, w / density, 1.0);
    }
    return vec3<f32>(0.0, 1.0, 0.0);
}

@compute @workgroup_size(256)
fn faces(@builtin(global_invocation_id) id: vec3<u32>) {
    let f = id.x;
    let nu = (sim.nx + 1u) * sim.ny;
    let nv = sim.nx * (sim.ny + 1u);
    if (f < nu) {
        let a = average(vec3<i32>(u_sums[3u * f], u_sums[3u * f + 1u], u_sums[3u * f + 2u]));
        var vel = a.x + a.z * sim.gravity_x * sim.dt;
        var coef = a.y;
        let i = f % (sim.nx + 1u);
        if (i == 0u || i == sim.nx) {
            vel = 0.0;
        }
        if (sim.has_solid != 0u && solid_u[f].x >= 0.0) {
            coef = solid_u[f].x;
            vel = solid_u[f].y;
        }
        u_faces[f] = vec4<f32>(vel, a.x, coef, 0.0);
    } else if (f < nu + nv) {
        let g = f - nu;
        let a = average(vec3<i32>(v_sums[3u * g], v_sums[3u * g + 1u], v_sums[3u * g + 2u]));
        var vel = a.x + a.z * sim.gravity_y * sim.dt;
        var coef = a.y;
        if (g < sim.nx) {
            vel = 0.0;
        }
        if (sim.has_solid != 0u && solid_v[g].x >= 0.0) {
            coef = solid_v[g].x;
            vel = solid_v[g].y;
        }
        v_faces[g] = vec4<f32>(vel, a.x, coef, 0.0);
    }
}

fn is_fluid(i: u32, j: u32) -> bool {
    let c = cell(i, j);
    return counts[c] > 0u && (sim.has_solid == 0u || solid_cells[c] == 0u);
}

// Drift compensation's outward flux of a cell (sph-core's `DriftRule`):
// overfull cells expand; underfull ones contract only beyond a dead band
// and only where water surrounds them.
fn drift_flux(fill: f32, surrounded: bool) -> f32 {
    let excess = fill / sim.rest_fill - 1.0;
    var e = 0.0;
    if (excess >= 0.0) {
        e = min(excess, MAX_EXCESS);
    } else if (surrounded) {
        e = clamp(excess + CONTRACT_DEAD_BAND, -MAX_EXCESS, 0.0);
    }
    return sim.drift_scale * e;
}

@compute @workgroup_size(256)
fn cells(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= sim.nx * sim.ny) {
        return;
    }
    let i = c % sim.nx;
    let j = c / sim.nx;
    let fill = f32(fill_sums[c]) / WEIGHT_SCALE;
    if (!is_fluid(i, j)) {
        cell_data[c] = vec4<f32>(0.0, 0.0, 0.0, fill);
        return;
    }
    // Each face to a neighbour inside the grid adds to the diagonal, and so
    // does the open top; a wall adds nothing.
    var left = 0.0;
    if (i > 0u) {
        left = u_faces[u_face(i, j)].z;
    }
    var right = 0.0;
    if (i + 1u < sim.nx) {
        right = u_faces[u_face(i + 1u, j)].z;
    }
    var under = 0.0;
    if (j > 0u) {
        under = v_faces[v_face(i, j)].z;
    }
    let above = v_faces[v_face(i, j + 1u)].z;
    var diag = left + right + under + above;
    if (diag <= 0.0) {
        diag = 1.0;
    }
    let outflow = u_faces[u_face(i + 1u, j)].x - u_faces[u_face(i, j)].x
        + v_faces[v_face(i, j + 1u)].x - v_faces[v_face(i, j)].x;
    let inner = i > 0u && i + 1u < sim.nx && j > 0u && j + 1u < sim.ny;
    var surrounded = false;
    if (inner) {
        surrounded = is_fluid(i - 1u, j) && is_fluid(i + 1u, j) && is_fluid(i, j - 1u)
            && is_fluid(i, j + 1u);
    }
    cell_data[c] = vec4<f32>(diag, -sim.dx * outflow, drift_flux(fill, surrounded), fill);
}

// The surface a column at a time, from the top row down: an occupied cell
// takes the top of the cell above, or its own upper edge where that one is
// empty.
@compute @workgroup_size(256)
fn surface(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= sim.nx) {
        return;
    }
    var above = 0.0;
    for (var j = sim.ny; j > 0u; j--) {
        let c = cell(i, j - 1u);
        var t = 0.0;
        if (counts[c] > 0u) {
            t = select(f32(j) * sim.dx, above, above > 0.0);
        }
        top[c] = t;
        above = t;
    }
}
