// Conjugate gradients on the pressure matrix, preconditioned with a
// multigrid V-cycle (mg.wgsl, between `update` and `rz`), run to a
// tolerance on the largest residual of any cell. Each kernel reduces what
// it needs of the last one's workgroup partials itself (every workgroup
// the same sum in the same order, so the same bits, and no dispatch of a
// single thread). The host records a block of iterations and never waits
// on them: each begins with gate.wgsl's `gate`, which sets the iteration's
// dispatch sizes to nothing once the residual is under the tolerance, so
// the iterations past convergence cost an empty dispatch each and change
// nothing.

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
    iterations: u32,
    converged: u32,
    rmax: f32,
    _pad: u32,
}

@group(0) @binding(1) var<uniform> solve: Solve;
@group(0) @binding(2) var<storage, read_write> u_faces: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> v_faces: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> cell_data: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> x: array<f32>;
@group(0) @binding(6) var<storage, read_write> r: array<f32>;
@group(0) @binding(7) var<storage, read_write> p: array<f32>;
@group(0) @binding(8) var<storage, read_write> ap: array<f32>;
// Each workgroup's p . Ap.
@group(0) @binding(9) var<storage, read_write> partial_pap: array<f32>;
// Each workgroup's (r . z, max |r|) before this iteration's update (old)
// and after it (new); the host swaps the two every iteration.
@group(0) @binding(10) var<storage, read_write> partial_old: array<vec2<f32>>;
@group(0) @binding(11) var<storage, read_write> partial_new: array<vec2<f32>>;
@group(0) @binding(12) var<storage, read_write> state: State;
@group(0) @binding(13) var<storage, read_write> solid_cells: array<u32>;
// The frame's counters: largest face speed (bits), iterations, unconverged solves.
@group(0) @binding(14) var<storage, read_write> stats: array<atomic<u32>>;
// The preconditioned residual.
@group(0) @binding(15) var<storage, read_write> z: array<f32>;

var<workgroup> sums: array<f32, 256>;
var<workgroup> maxes: array<f32, 256>;

fn diag(c: u32) -> f32 {
    return cell_data[c].x;
}

// The potential x (of_x) or the direction p at cell c.
fn at(c: u32, of_x: bool) -> f32 {
    return select(p[c], x[c], of_x);
}

// (A v)_c for v = x (of_x) or p, zero off the fluid.
fn apply_at(c: u32, of_x: bool) -> f32 {
    let i = c % sim.nx;
    let j = c / sim.nx;
    var a = diag(c) * at(c, of_x);
    if (i > 0u) { a = a - u_faces[u_face(i, j)].z * at(c - 1u, of_x); }
    if (i + 1u < sim.nx) { a = a - u_faces[u_face(i + 1u, j)].z * at(c + 1u, of_x); }
    if (j > 0u) { a = a - v_faces[v_face(i, j)].z * at(c - sim.nx, of_x); }
    if (j + 1u < sim.ny) { a = a - v_faces[v_face(i, j + 1u)].z * at(c + sim.nx, of_x); }
    return a;
}

var<workgroup> sums16: array<f32, 16>;
var<workgroup> maxes16: array<f32, 16>;

// The workgroup's sum and max of each thread's (s, m), the same in every
// thread: sixteen threads add sixteen values each, then every thread the
// sixteen sums, in a fixed order. (Two barriers: a software rasteriser
// pays dearly for each.)
fn reduce(lid: u32, s: f32, m: f32) -> vec2<f32> {
    sums[lid] = s;
    maxes[lid] = m;
    workgroupBarrier();
    if (lid < 16u) {
        var a = 0.0;
        var b = 0.0;
        for (var t = 0u; t < 16u; t++) {
            a = a + sums[16u * lid + t];
            b = max(b, maxes[16u * lid + t]);
        }
        sums16[lid] = a;
        maxes16[lid] = b;
    }
    workgroupBarrier();
    var total = vec2<f32>(0.0);
    for (var t = 0u; t < 16u; t++) {
        total = vec2<f32>(total.x + sums16[t], max(total.y, maxes16[t]));
    }
    return total;
}

// The whole grid's (sum, max) of partial_old, partial_new or partial_pap
// (which = 0, 1, 2), the same in every workgroup.
fn total(lid: u32, which: u32) -> vec2<f32> {
    var s = 0.0;
    var m = 0.0;
    for (var g = lid; g < sim.groups; g = g + WG) {
        var v = vec2<f32>(0.0);
        if (which == 0u) {
            v = partial_old[g];
        } else if (which == 1u) {
            v = partial_new[g];
        } else {
            v = vec2<f32>(partial_pap[g], 0.0);
        }
        s = s + v.x;
        m = max(m, v.y);
    }
    return reduce(lid, s, m);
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
    if (c == 0u) {
        state.iterations = 0u;
        state.converged = 0u;
    }
}

// r = b - A x.
@compute @workgroup_size(256)
fn residual(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c < sim.nx * sim.ny) {
        var res = 0.0;
        if (diag(c) > 0.0) {
            res = cell_data[c][solve.lane] - apply_at(c, true);
        }
        r[c] = res;
    }
}

// p = z; partial_new = (r . z, max |r|).
@compute @workgroup_size(256)
fn first(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let c = id.x;
    var s = 0.0;
    var m = 0.0;
    if (c < sim.nx * sim.ny) {
        p[c] = z[c];
        s = r[c] * z[c];
        m = abs(r[c]);
    }
    let t = reduce(lid, s, m);
    if (lid == 0u) {
        partial_new[wid.x] = t;
    }
}

// ap = A p; partial_pap = p . ap (nothing once converged).
@compute @workgroup_size(256)
fn apply(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let old = total(lid, 0u);
    let c = id.x;
    var s = 0.0;
    if (old.y > solve.tolerance && c < sim.nx * sim.ny && diag(c) > 0.0) {
        let a = apply_at(c, false);
        ap[c] = a;
        s = p[c] * a;
    }
    let t = reduce(lid, s, 0.0);
    if (lid == 0u) {
        partial_pap[wid.x] = t.x;
    }
}

// Whether this iteration moves (not converged, no breakdown), the same in
// every workgroup; and alpha.
fn moving(lid: u32) -> vec2<f32> {
    let old = total(lid, 0u);
    let pap = total(lid, 2u).x;
    let go = old.y > solve.tolerance && pap > 0.0;
    return vec2<f32>(select(0.0, 1.0, go), select(0.0, old.x / pap, go));
}

// x += alpha p, r -= alpha ap.
@compute @workgroup_size(256)
fn update(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let m = moving(lid);
    let c = id.x;
    if (m.x > 0.0 && c < sim.nx * sim.ny && diag(c) > 0.0) {
        x[c] = x[c] + m.y * p[c];
        r[c] = r[c] - m.y * ap[c];
    }
}

// partial_new = (r . z, max |r|) after the update; once converged, the
// old partials carry over unchanged.
@compute @workgroup_size(256)
fn rz(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let go = moving(lid).x > 0.0;
    let c = id.x;
    var s = 0.0;
    var m = 0.0;
    if (go && c < sim.nx * sim.ny && diag(c) > 0.0) {
        s = r[c] * z[c];
        m = abs(r[c]);
    }
    let t = reduce(lid, s, m);
    if (lid == 0u) {
        if (go) {
            partial_new[wid.x] = t;
        } else {
            partial_new[wid.x] = partial_old[wid.x];
        }
        if (wid.x == 0u && go) {
            state.iterations = state.iterations + 1u;
        }
    }
}

// p = z + beta p, beta = new r . z over old; the state for the host.
@compute @workgroup_size(256)
fn direction(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let old = total(lid, 0u);
    let fresh = total(lid, 1u);
    let c = id.x;
    let done = fresh.y <= solve.tolerance;
    if (!done && old.x > 0.0 && c < sim.nx * sim.ny && diag(c) > 0.0) {
        p[c] = z[c] + (fresh.x / old.x) * p[c];
    }
    if (c == 0u) {
        state.converged = u32(done);
        state.rmax = fresh.y;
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
