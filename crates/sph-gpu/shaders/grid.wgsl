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
// The pockets' flood: 1 where a cell reaches the air through open faces.
@group(0) @binding(12) var<storage, read_write> open: array<u32>;

// The weak tie of a pocket's faces to the solid (sph-core's SOLID_LEAK),
// set by the pipeline.
override SOLID_LEAK: f32;
// Rounds of the flood at most: each sweeps whole rows (or whole columns)
// both ways, so a round carries it around a corner; a pocket's water the
// flood has not reached by then is tied like a pocket's.
const FLOOD_ROUNDS: u32 = 64u;

// Whether any thread's sweep of this round opened a cell, and that word
// read by all.
var<workgroup> spread: atomic<u32>;
var<workgroup> spread_all: u32;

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

// Whether the flood goes on into cell (i, j) through a face of
// coefficient k.
fn floods(i: u32, j: u32, k: f32) -> bool {
    return k > 0.0 && open[cell(i, j)] == 0u && is_fluid(i, j);
}

// The flood of one row both ways (a round of rows); whether it opened a cell.
fn flood_row(j: u32) -> bool {
    var opened = false;
    for (var i = 1u; i < sim.nx; i++) {
        if (open[cell(i - 1u, j)] != 0u && floods(i, j, u_faces[u_face(i, j)].z)) {
            open[cell(i, j)] = 1u;
            opened = true;
        }
    }
    for (var i = sim.nx - 1u; i > 0u; i--) {
        if (open[cell(i, j)] != 0u && floods(i - 1u, j, u_faces[u_face(i, j)].z)) {
            open[cell(i - 1u, j)] = 1u;
            opened = true;
        }
    }
    return opened;
}

// The flood of one column both ways (a round of columns).
fn flood_column(i: u32) -> bool {
    var opened = false;
    for (var j = 1u; j < sim.ny; j++) {
        if (open[cell(i, j - 1u)] != 0u && floods(i, j, v_faces[v_face(i, j)].z)) {
            open[cell(i, j)] = 1u;
            opened = true;
        }
    }
    for (var j = sim.ny - 1u; j > 0u; j--) {
        if (open[cell(i, j)] != 0u && floods(i, j - 1u, v_faces[v_face(i, j)].z)) {
            open[cell(i, j - 1u)] = 1u;
            opened = true;
        }
    }
    return opened;
}

// The water a moving solid shuts off from the air (sph-core's
// `tie_pockets`), one workgroup between `faces` and `cells`: a flood from
// the air cells and the open top through faces with a coefficient, then
// each face between a pocket's cell and the solid gets SOLID_LEAK. The
// rounds alternate rows and columns, each thread a row (column) of its own,
// until a round opens nothing (after the first, that is the whole flood:
// the same cells as the CPU's, in any order).
@compute @workgroup_size(256)
fn pockets(@builtin(local_invocation_index) t: u32) {
    let cells = sim.nx * sim.ny;
    for (var c = t; c < cells; c += WG) {
        let i = c % sim.nx;
        let j = c / sim.nx;
        let fluid = is_fluid(i, j);
        let air = !fluid && solid_cells[c] == 0u;
        let top = j == sim.ny - 1u && fluid && v_faces[v_face(i, sim.ny)].z > 0.0;
        open[c] = u32(air || top);
    }
    for (var round = 0u; round < FLOOD_ROUNDS; round++) {
        if (t == 0u) {
            atomicStore(&spread, 0u);
        }
        storageBarrier();
        workgroupBarrier();
        var opened = false;
        if (round % 2u == 0u) {
            for (var j = t; j < sim.ny; j += WG) {
                opened = flood_row(j) || opened;
            }
        } else {
            for (var i = t; i < sim.nx; i += WG) {
                opened = flood_column(i) || opened;
            }
        }
        if (opened) {
            atomicStore(&spread, 1u);
        }
        storageBarrier();
        workgroupBarrier();
        if (t == 0u) {
            spread_all = atomicLoad(&spread);
        }
        if (workgroupUniformLoad(&spread_all) == 0u && round > 0u) {
            break;
        }
    }
    for (var c = t; c < cells; c += WG) {
        let i = c % sim.nx;
        let j = c / sim.nx;
        if (!is_fluid(i, j) || open[c] != 0u) {
            continue;
        }
        if (i > 0u && solid_cells[c - 1u] != 0u) {
            u_faces[u_face(i, j)].z = SOLID_LEAK;
        }
        if (i + 1u < sim.nx && solid_cells[c + 1u] != 0u) {
            u_faces[u_face(i + 1u, j)].z = SOLID_LEAK;
        }
        if (j > 0u && solid_cells[c - sim.nx] != 0u) {
            v_faces[v_face(i, j)].z = SOLID_LEAK;
        }
        if (j + 1u < sim.ny && solid_cells[c + sim.nx] != 0u) {
            v_faces[v_face(i, j + 1u)].z = SOLID_LEAK;
        }
    }
}
