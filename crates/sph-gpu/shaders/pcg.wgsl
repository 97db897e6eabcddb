// Conjugate gradients on the pressure matrix, preconditioned with its
// diagonal, run to a tolerance on the largest residual of any cell. The
// host records max_iterations iterations; once the residual is under the
// tolerance the small kernels set the indirect dispatch size to zero, so
// the rest cost nothing and the CPU never waits for a check. Sums are
// workgroup trees, then one workgroup over the partial sums in a fixed
// order: the same bits on every run.

struct Solve {
    // Largest residual accepted [m²/s or m²].
    tolerance: f32,
    // Which lane of cell_data is the right-hand side: 1 pressure, 2 drift.
    lane: u32,
    max_iterations: u32,
    // 1: subtract the gradient from the face velocities (pressure);
    // 0: write it as the drift displacement.
    pressure: u32,
}

struct State {
    rz: f32,
    alpha: f32,
    beta: f32,
    rmax: f32,
    iterations: u32,
    converged: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(1) var<uniform> solve: Solve;
@group(0) @binding(2) var<storage, read_write> u_faces: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> v_faces: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> cell_data: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> x: array<f32>;
@group(0) @binding(6) var<storage, read_write> r: array<f32>;
@group(0) @binding(7) var<storage, read_write> p: array<f32>;
@group(0) @binding(8) var<storage, read_write> ap: array<f32>;
// Each workgroup's (sum, max).
@group(0) @binding(9) var<storage, read_write> partial: array<vec2<f32>>;
@group(0) @binding(10) var<storage, read_write> state: State;
@group(0) @binding(11) var<storage, read_write> args: array<u32>;
@group(0) @binding(12) var<storage, read_write> solid_cells: array<u32>;
// The frame's counters: largest face speed (bits), iterations, unconverged solves.
@group(0) @binding(13) var<storage, read_write> stats: array<atomic<u32>>;

var<workgroup> sums: array<f32, 256>;
var<workgroup> maxes: array<f32, 256>;

fn diag(c: u32) -> f32 {
    return cell_data[c].x;
}

fn neighbours(c: u32) -> vec4<f32> {
    // Coefficients to the left, right, lower and upper neighbour (0 beyond the grid).
    let i = c % sim.nx;
    let j = c / sim.nx;
    var k = vec4<f32>(0.0);
    if (i > 0u) {
        k.x = u_faces[u_face(i, j)].z;
    }
    if (i + 1u < sim.nx) {
        k.y = u_faces[u_face(i + 1u, j)].z;
    }
    if (j > 0u) {
        k.z = v_faces[v_face(i, j)].z;
    }
    if (j + 1u < sim.ny) {
        k.w = v_faces[v_face(i, j + 1u)].z;
    }
    return k;
}

// Reduces each thread's (s, m) over the workgroup into partial[group].
fn reduce_group(lid: u32, group: u32, s: f32, m: f32) {
    sums[lid] = s;
    maxes[lid] = m;
    workgroupBarrier();
    for (var half = WG / 2u; half > 0u; half = half / 2u) {
        if (lid < half) {
            sums[lid] = sums[lid] + sums[lid + half];
            maxes[lid] = max(maxes[lid], maxes[lid + half]);
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        partial[group] = vec2<f32>(sums[0], maxes[0]);
    }
}

// Reduces the partial sums (one workgroup); the result in sums[0], maxes[0].
fn reduce_partials(lid: u32) {
    var s = 0.0;
    var m = 0.0;
    for (var g = lid; g < sim.groups; g = g + WG) {
        s = s + partial[g].x;
        m = max(m, partial[g].y);
    }
    sums[lid] = s;
    maxes[lid] = m;
    workgroupBarrier();
    for (var half = WG / 2u; half > 0u; half = half / 2u) {
        if (lid < half) {
            sums[lid] = sums[lid] + sums[lid + half];
            maxes[lid] = max(maxes[lid], maxes[lid + half]);
        }
        workgroupBarrier();
    }
}

fn stop(lid: u32) {
    if (lid == 0u) {
        state.converged = 1u;
        args[0] = 0u;
    }
}

@compute @workgroup_size(1)
fn begin() {
    state.converged = 0u;
    state.iterations = 0u;
    args[0] = sim.groups;
    args[1] = 1u;
    args[2] = 1u;
}

// The warm start kept only on the fluid (and dropped if not finite).
@compute @workgroup_size(256)
fn start(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c < sim.nx * sim.ny) {
        if (diag(c) <= 0.0 || !finite(x[c])) {
            x[c] = 0.0;
        }
    }
}

// r = b - A x, p = z = r / diag; partial (r . z, max |r|).
@compute @workgroup_size(256)
fn residual(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let c = id.x;
    var s = 0.0;
    var m = 0.0;
    if (c < sim.nx * sim.ny && diag(c) > 0.0) {
        let k = neighbours(c);
        let i = c % sim.nx;
        var ax = diag(c) * x[c];
        if (k.x > 0.0) { ax = ax - k.x * x[c - 1u]; }
        if (k.y > 0.0) { ax = ax - k.y * x[c + 1u]; }
        if (k.z > 0.0) { ax = ax - k.z * x[c - sim.nx]; }
        if (k.w > 0.0) { ax = ax - k.w * x[c + sim.nx]; }
        let res = cell_data[c][solve.lane] - ax;
        let z = res / diag(c);
        r[c] = res;
        p[c] = z;
        s = res * z;
        m = abs(res);
    } else if (c < sim.nx * sim.ny) {
        r[c] = 0.0;
        p[c] = 0.0;
    }
    reduce_group(lid, wid.x, s, m);
}

@compute @workgroup_size(256)
fn first(@builtin(local_invocation_index) lid: u32) {
    reduce_partials(lid);
    if (lid == 0u) {
        state.rz = sums[0];
        state.rmax = maxes[0];
        if (maxes[0] <= solve.tolerance) {
            stop(lid);
        }
    }
}

// ap = A p; partial p . ap.
@compute @workgroup_size(256)
fn apply(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let c = id.x;
    var s = 0.0;
    if (c < sim.nx * sim.ny && diag(c) > 0.0) {
        let k = neighbours(c);
        var a = diag(c) * p[c];
        if (k.x > 0.0) { a = a - k.x * p[c - 1u]; }
        if (k.y > 0.0) { a = a - k.y * p[c + 1u]; }
        if (k.z > 0.0) { a = a - k.z * p[c - sim.nx]; }
        if (k.w > 0.0) { a = a - k.w * p[c + sim.nx]; }
        ap[c] = a;
        s = p[c] * a;
    }
    reduce_group(lid, wid.x, s, 0.0);
}

@compute @workgroup_size(256)
fn step_alpha(@builtin(local_invocation_index) lid: u32) {
    // (Every thread reduces, converged or not: a barrier must be reached by
    // the whole workgroup, and the flag is not uniform to the compiler.)
    reduce_partials(lid);
    let pap = sums[0];
    if (lid == 0u && state.converged == 0u) {
        state.alpha = select(0.0, state.rz / pap, pap > 0.0);
        if (!(pap > 0.0)) {
            stop(lid);
        }
    }
}

// x += alpha p, r -= alpha ap; partial (r . z, max |r|) with z = r / diag.
@compute @workgroup_size(256)
fn update(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let c = id.x;
    var s = 0.0;
    var m = 0.0;
    if (c < sim.nx * sim.ny && diag(c) > 0.0) {
        let alpha = state.alpha;
        x[c] = x[c] + alpha * p[c];
        let res = r[c] - alpha * ap[c];
        r[c] = res;
        s = res * res / diag(c);
        m = abs(res);
    }
    reduce_group(lid, wid.x, s, m);
}

@compute @workgroup_size(256)
fn step_beta(@builtin(local_invocation_index) lid: u32) {
    reduce_partials(lid);
    let rz = sums[0];
    let rmax = maxes[0];
    if (lid == 0u && state.converged == 0u) {
        state.iterations = state.iterations + 1u;
        state.rmax = rmax;
        state.beta = select(0.0, rz / state.rz, state.rz > 0.0);
        state.rz = rz;
        if (rmax <= solve.tolerance) {
            stop(lid);
        }
    }
}

// p = z + beta p.
@compute @workgroup_size(256)
fn direction(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c < sim.nx * sim.ny && diag(c) > 0.0) {
        p[c] = r[c] / diag(c) + state.beta * p[c];
    }
}

// Counts the solve into the frame's counters.
@compute @workgroup_size(1)
fn finish() {
    atomicAdd(&stats[1], state.iterations);
    if (state.rmax > solve.tolerance) {
        atomicAdd(&stats[2], 1u);
    }
}

fn is_fluid(c: u32) -> bool {
    return diag(c) > 0.0;
}

fn is_solid(c: u32) -> bool {
    return sim.has_solid != 0u && solid_cells[c] != 0u;
}

// The potential's gradient over each face's density, on the faces next to
// the fluid (the side walls and the floor keep their zero; above the grid
// the potential is 0): subtracted from the velocity, or the drift.
@compute @workgroup_size(256)
fn gradient(@builtin(global_invocation_id) id: vec3<u32>) {
    let f = id.x;
    let nu = (sim.nx + 1u) * sim.ny;
    let nv = sim.nx * (sim.ny + 1u);
    var g = 0.0;
    var face = vec4<f32>(0.0);
    if (f < nu) {
        let i = f % (sim.nx + 1u);
        let j = f / (sim.nx + 1u);
        face = u_faces[f];
        if (i > 0u && i < sim.nx) {
            let l = cell(i - 1u, j);
            let rr = cell(i, j);
            if ((is_fluid(l) || is_fluid(rr)) && !is_solid(l) && !is_solid(rr)) {
                g = (x[rr] - x[l]) * sim.inv_dx * face.z;
            }
        }
    } else if (f < nu + nv) {
        let h = f - nu;
        let i = h % sim.nx;
        let j = h / sim.nx;
        face = v_faces[h];
        if (j > 0u) {
            let b = cell(i, j - 1u);
            var top_fluid = false;
            var top_solid = false;
            var top_x = 0.0;
            if (j < sim.ny) {
                let t = cell(i, j);
                top_fluid = is_fluid(t);
                top_solid = is_solid(t);
                top_x = x[t];
            }
            if ((is_fluid(b) || top_fluid) && !is_solid(b) && !top_solid) {
                g = (top_x - x[b]) * sim.inv_dx * face.z;
            }
        }
    } else {
        return;
    }
    if (solve.pressure != 0u) {
        face.x = face.x - g;
        atomicMax(&stats[0], bitcast<u32>(abs(face.x)));
    } else {
        face.w = -g;
    }
    if (f < nu) {
        u_faces[f] = face;
    } else {
        v_faces[f - nu] = face;
    }
}
