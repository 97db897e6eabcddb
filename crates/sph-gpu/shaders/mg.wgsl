// The preconditioner of the pressure solve: a multigrid V-cycle over the
// cells, coarsened 2 x 2 at a time with the Galerkin operator of piecewise
// constant prolongation (an aggregate's coupling to its neighbour is the
// sum of its cells' couplings across the border), damped Jacobi sweeps down
// and up (sph-core's OMEGA and SWEEPS: `down` is the first from zero,
// `relax` and `up` each further one; the last sweep up is taken by the
// finer level's `prolong`, or by `store`), and damped Jacobi on the
// coarsest level (COARSEST_SWEEPS, at most 256 cells, one workgroup). The
// sweeps are the same on the way down and up, so the cycle is symmetric,
// as conjugate gradients needs. Every level lives in the same buffers, at
// its offset.

struct Level {
    nx: u32,
    ny: u32,
    off: u32,
    // The next coarser level (the coarsest: itself).
    cnx: u32,
    cny: u32,
    coff: u32,
    omega: f32,
    _pad: u32,
}

@group(0) @binding(1) var<uniform> level: Level;
// Each level's diagonal and coupling to its right and upper neighbour.
@group(0) @binding(2) var<storage, read_write> diag: array<f32>;
@group(0) @binding(3) var<storage, read_write> kx: array<f32>;
@group(0) @binding(4) var<storage, read_write> ky: array<f32>;
// Each level's right-hand side, correction and residual.
@group(0) @binding(5) var<storage, read_write> rhs: array<f32>;
@group(0) @binding(6) var<storage, read_write> z: array<f32>;
@group(0) @binding(7) var<storage, read_write> res: array<f32>;
@group(0) @binding(8) var<storage, read_write> u_faces: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> v_faces: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> cell_data: array<vec4<f32>>;
// Conjugate gradients' residual in, preconditioned residual out.
@group(0) @binding(11) var<storage, read_write> cg_r: array<f32>;
@group(0) @binding(12) var<storage, read_write> cg_z: array<f32>;

// Jacobi sweeps on the coarsest level (sph-core's COARSEST_SWEEPS).
override COARSEST_SWEEPS: u32;

var<workgroup> coarse_z: array<f32, 256>;
var<workgroup> coarse_t: array<f32, 256>;

// Level 0 from the pressure matrix: couplings only between fluid cells.
@compute @workgroup_size(256)
fn setup_fine(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= sim.nx * sim.ny) {
        return;
    }
    let i = c % sim.nx;
    let j = c / sim.nx;
    let d = cell_data[c].x;
    diag[c] = d;
    var right = 0.0;
    if (i + 1u < sim.nx && d > 0.0 && cell_data[c + 1u].x > 0.0) {
        right = u_faces[u_face(i + 1u, j)].z;
    }
    var up = 0.0;
    if (j + 1u < sim.ny && d > 0.0 && cell_data[c + sim.nx].x > 0.0) {
        up = v_faces[v_face(i, j + 1u)].z;
    }
    kx[c] = right;
    ky[c] = up;
}

// The next coarser level's operator from this one's.
@compute @workgroup_size(256)
fn setup_coarse(@builtin(global_invocation_id) id: vec3<u32>) {
    let cc = id.x;
    if (cc >= level.cnx * level.cny) {
        return;
    }
    let ci = cc % level.cnx;
    let cj = cc / level.cnx;
    var d = 0.0;
    var right = 0.0;
    var up = 0.0;
    for (var b = 0u; b < 2u; b++) {
        for (var a = 0u; a < 2u; a++) {
            let i = 2u * ci + a;
            let j = 2u * cj + b;
            if (i < level.nx && j < level.ny) {
                let f = level.off + j * level.nx + i;
                d = d + diag[f];
                if (a == 0u) {
                    d = d - 2.0 * kx[f];
                } else {
                    right = right + kx[f];
                }
                if (b == 0u) {
                    d = d - 2.0 * ky[f];
                } else {
                    up = up + ky[f];
                }
            }
        }
    }
    // An aggregate of one column or row couples nothing inside: its cells'
    // couplings across (a == 0 at the last column) went out of the sum above
    // and belong to the neighbour.
    if (2u * ci + 1u >= level.nx) {
        for (var b = 0u; b < 2u; b++) {
            let j = 2u * cj + b;
            if (j < level.ny) {
                let f = level.off + j * level.nx + 2u * ci;
                d = d + 2.0 * kx[f];
                right = right + kx[f];
            }
        }
    }
    if (2u * cj + 1u >= level.ny) {
        for (var a = 0u; a < 2u; a++) {
            let i = 2u * ci + a;
            if (i < level.nx) {
                let f = level.off + 2u * cj * level.nx + i;
                d = d + 2.0 * ky[f];
                up = up + ky[f];
            }
        }
    }
    diag[level.coff + cc] = select(0.0, d, d > 1e-12);
    kx[level.coff + cc] = right;
    ky[level.coff + cc] = up;
}

@compute @workgroup_size(256)
fn load(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c < sim.nx * sim.ny) {
        rhs[c] = cg_r[c];
    }
}

// One damped Jacobi sweep from zero at cell c of this level.
fn smoothed(c: u32) -> f32 {
    let d = diag[level.off + c];
    return select(0.0, level.omega * rhs[level.off + c] / d, d > 0.0);
}

// (A v)_c on this level for v given per cell by `value`.
fn neighbours_sum(c: u32, zl: f32, zr: f32, zd: f32, zu: f32) -> f32 {
    let i = c % level.nx;
    let j = c / level.nx;
    var s = 0.0;
    if (i > 0u) { s = s + kx[level.off + c - 1u] * zl; }
    if (i + 1u < level.nx) { s = s + kx[level.off + c] * zr; }
    if (j > 0u) { s = s + ky[level.off + c - level.nx] * zd; }
    if (j + 1u < level.ny) { s = s + ky[level.off + c] * zu; }
    return s;
}

// Down: z = the smoothed rhs, res = rhs - A z.
@compute @workgroup_size(256)
fn down(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= level.nx * level.ny) {
        return;
    }
    let i = c % level.nx;
    let j = c / level.nx;
    let zc = smoothed(c);
    var zl = 0.0;
    var zr = 0.0;
    var zd = 0.0;
    var zu = 0.0;
    if (i > 0u) { zl = smoothed(c - 1u); }
    if (i + 1u < level.nx) { zr = smoothed(c + 1u); }
    if (j > 0u) { zd = smoothed(c - level.nx); }
    if (j + 1u < level.ny) { zu = smoothed(c + level.nx); }
    let d = diag[level.off + c];
    z[level.off + c] = zc;
    res[level.off + c] = select(0.0, rhs[level.off + c] - (d * zc - neighbours_sum(c, zl, zr, zd, zu)), d > 0.0);
}

// The residual summed onto the next coarser level's rhs.
@compute @workgroup_size(256)
fn coarsen(@builtin(global_invocation_id) id: vec3<u32>) {
    let cc = id.x;
    if (cc >= level.cnx * level.cny) {
        return;
    }
    let ci = cc % level.cnx;
    let cj = cc / level.cnx;
    var s = 0.0;
    for (var b = 0u; b < 2u; b++) {
        for (var a = 0u; a < 2u; a++) {
            let i = 2u * ci + a;
            let j = 2u * cj + b;
            if (i < level.nx && j < level.ny) {
                s = s + res[level.off + j * level.nx + i];
            }
        }
    }
    rhs[level.coff + cc] = s;
}

// The coarsest level: damped Jacobi sweeps from zero in one workgroup;
// its residual left zero (the level above adds no sweep of it).
@compute @workgroup_size(256)
fn coarsest(@builtin(local_invocation_index) lid: u32) {
    let cells = level.nx * level.ny;
    let on = lid < cells;
    var d = 0.0;
    var b = 0.0;
    if (on) {
        d = diag[level.off + lid];
        b = rhs[level.off + lid];
    }
    coarse_z[lid] = 0.0;
    workgroupBarrier();
    for (var sweep = 0u; sweep < COARSEST_SWEEPS; sweep++) {
        var t = 0.0;
        if (on && d > 0.0) {
            let i = lid % level.nx;
            let j = lid / level.nx;
            var zl = 0.0;
            var zr = 0.0;
            var zd = 0.0;
            var zu = 0.0;
            if (i > 0u) { zl = coarse_z[lid - 1u]; }
            if (i + 1u < level.nx) { zr = coarse_z[lid + 1u]; }
            if (j > 0u) { zd = coarse_z[lid - level.nx]; }
            if (j + 1u < level.ny) { zu = coarse_z[lid + level.nx]; }
            let zc = coarse_z[lid];
            t = zc + level.omega * (b - (d * zc - neighbours_sum(lid, zl, zr, zd, zu))) / d;
        }
        coarse_t[lid] = t;
        workgroupBarrier();
        coarse_z[lid] = coarse_t[lid];
        workgroupBarrier();
    }
    if (on) {
        z[level.off + lid] = coarse_z[lid];
        res[level.off + lid] = 0.0;
    }
}

// Up: the coarser level's correction (with its last sweep) added, then the
// residual for this level's sweep.
@compute @workgroup_size(256)
fn prolong(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= level.nx * level.ny) {
        return;
    }
    let d = diag[level.off + c];
    if (d <= 0.0) {
        return;
    }
    let cc = (c / level.nx / 2u) * level.cnx + (c % level.nx) / 2u;
    let dc = diag[level.coff + cc];
    var add = z[level.coff + cc];
    if (dc > 0.0) {
        add = add + level.omega * res[level.coff + cc] / dc;
    }
    z[level.off + c] = z[level.off + c] + add;
}

@compute @workgroup_size(256)
fn up(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= level.nx * level.ny) {
        return;
    }
    let i = c % level.nx;
    let j = c / level.nx;
    let o = level.off;
    let d = diag[o + c];
    var zl = 0.0;
    var zr = 0.0;
    var zd = 0.0;
    var zu = 0.0;
    if (i > 0u) { zl = z[o + c - 1u]; }
    if (i + 1u < level.nx) { zr = z[o + c + 1u]; }
    if (j > 0u) { zd = z[o + c - level.nx]; }
    if (j + 1u < level.ny) { zu = z[o + c + level.nx]; }
    res[o + c] = select(0.0, rhs[o + c] - (d * z[o + c] - neighbours_sum(c, zl, zr, zd, zu)), d > 0.0);
}

// One more damped Jacobi sweep from the residual `up` left: z plus omega
// times the residual over the diagonal.
@compute @workgroup_size(256)
fn relax(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= level.nx * level.ny) {
        return;
    }
    let o = level.off;
    let d = diag[o + c];
    if (d > 0.0) {
        z[o + c] = z[o + c] + level.omega * res[o + c] / d;
    }
}

// Level 0's last sweep, into conjugate gradients' z.
@compute @workgroup_size(256)
fn store(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c < sim.nx * sim.ny) {
        let d = diag[c];
        cg_z[c] = select(0.0, z[c] + level.omega * res[c] / d, d > 0.0);
    }
}
