// Separation: particles nearer than their spacing are each pushed apart by
// half of `flip.separation` of the overlap. The particles are listed by
// cell (a count, a prefix sum, a scatter); the order inside a cell follows
// the threads, so each particle sums its pushes in fixed point, which makes
// the order irrelevant. Coincident particles part along x by index.

@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> starts: array<u32>;
@group(0) @binding(4) var<storage, read_write> cursor: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> list: array<u32>;
@group(0) @binding(6) var<storage, read_write> block_sums: array<u32>;
@group(0) @binding(7) var<storage, read_write> shift: array<vec2<f32>>;

var<workgroup> scan: array<u32, 256>;

// Pushes in units of 2^-20 particle spacings.
const PUSH_SCALE: f32 = 1048576.0;

@compute @workgroup_size(256)
fn count(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k < sim.n && finite2(pos[k])) {
        atomicAdd(&counts[cell_of(pos[k])], 1u);
    }
}

// The workgroup's inclusive prefix sum of each thread's `own`, into scan.
fn scan_workgroup(lid: u32, own: u32) {
    scan[lid] = own;
    workgroupBarrier();
    for (var step = 1u; step < WG; step = step * 2u) {
        var add = 0u;
        if (lid >= step) {
            add = scan[lid - step];
        }
        workgroupBarrier();
        scan[lid] = scan[lid] + add;
        workgroupBarrier();
    }
}

// Exclusive prefix sums of the counts inside each block of 256 cells, and
// each block's total.
@compute @workgroup_size(256)
fn scan_blocks(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let c = id.x;
    var own = 0u;
    if (c < sim.nx * sim.ny) {
        own = atomicLoad(&counts[c]);
    }
    scan_workgroup(lid, own);
    if (c < sim.nx * sim.ny) {
        starts[c] = scan[lid] - own;
    }
    if (lid == WG - 1u) {
        block_sums[wid.x] = scan[lid];
    }
}

// The blocks' totals made exclusive prefix sums, 256 at a time with a carry.
@compute @workgroup_size(256)
fn scan_sums(@builtin(local_invocation_index) lid: u32) {
    var carry = 0u;
    for (var base = 0u; base < sim.groups; base = base + WG) {
        var own = 0u;
        if (base + lid < sim.groups) {
            own = block_sums[base + lid];
        }
        scan_workgroup(lid, own);
        if (base + lid < sim.groups) {
            block_sums[base + lid] = carry + scan[lid] - own;
        }
        carry = carry + scan[WG - 1u];
        workgroupBarrier();
    }
}

@compute @workgroup_size(256)
fn scan_add(@builtin(global_invocation_id) id: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let c = id.x;
    if (c < sim.nx * sim.ny) {
        starts[c] = starts[c] + block_sums[wid.x];
    }
}

@compute @workgroup_size(256)
fn scatter(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k < sim.n && finite2(pos[k])) {
        let c = cell_of(pos[k]);
        list[starts[c] + atomicAdd(&cursor[c], 1u)] = k;
    }
}

@compute @workgroup_size(256)
fn push(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= sim.n) {
        return;
    }
    let xi = pos[k];
    shift[k] = vec2<f32>(0.0);
    if (!finite2(xi)) {
        return;
    }
    let r0 = sim.spacing;
    let r0_2 = r0 * r0;
    let scale = PUSH_SCALE / r0;
    let g = xi * sim.inv_dx;
    let ci = i32(clamp(floor(g.x), 0.0, f32(sim.nx - 1u)));
    let cj = i32(clamp(floor(g.y), 0.0, f32(sim.ny - 1u)));
    var acc = vec2<i32>(0);
    for (var dj = -1; dj <= 1; dj++) {
        let j = cj + dj;
        if (j < 0 || j >= i32(sim.ny)) {
            continue;
        }
        for (var di = -1; di <= 1; di++) {
            let i = ci + di;
            if (i < 0 || i >= i32(sim.nx)) {
                continue;
            }
            let c = cell(u32(i), u32(j));
            let first = starts[c];
            let end = first + atomicLoad(&counts[c]);
            for (var s = first; s < end; s++) {
                let o = list[s];
                if (o == k) {
                    continue;
                }
                let d = xi - pos[o];
                let r2 = dot(d, d);
                if (r2 < r0_2) {
                    if (r2 > 1e-12 * r0_2) {
                        let r = sqrt(r2);
                        let f = sim.separation * (r0 - r) / r;
                        acc = acc + vec2<i32>(round(f * d * scale));
                    } else {
                        let along = select(-1.0, 1.0, k < o) * sim.separation * r0;
                        acc.x = acc.x + i32(round(along * scale));
                    }
                }
            }
        }
    }
    shift[k] = vec2<f32>(acc) / scale;
}

@compute @workgroup_size(256)
fn apply_shift(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k < sim.n) {
        let p = pos[k] + shift[k];
        if (finite2(p)) {
            pos[k] = clamp(p, vec2<f32>(0.0), vec2<f32>(sim.width, sim.height));
        }
    }
}
