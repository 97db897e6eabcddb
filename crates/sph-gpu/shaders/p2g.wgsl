// The transfer to the grid: each particle adds its weighted velocity,
// weight and density ratio to the faces of its bilinear stencil, its weight
// to the cell centres (the fill), and itself to its cell's count, all in
// fixed point (see common.wgsl), so the sums do not depend on the order.

@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> ratio: array<f32>;
// Three sums a face: velocity times weight, weight, density ratio times weight.
@group(0) @binding(4) var<storage, read_write> u_sums: array<atomic<i32>>;
@group(0) @binding(5) var<storage, read_write> v_sums: array<atomic<i32>>;
@group(0) @binding(6) var<storage, read_write> fill_sums: array<atomic<i32>>;
@group(0) @binding(7) var<storage, read_write> counts: array<atomic<u32>>;

fn add_u(f: u32, w: f32, v: f32, r: f32) {
    if (w > 0.0) {
        atomicAdd(&u_sums[3u * f], fixed(v * w, VEL_SCALE));
        atomicAdd(&u_sums[3u * f + 1u], fixed(w, WEIGHT_SCALE));
        atomicAdd(&u_sums[3u * f + 2u], fixed(r * w, WEIGHT_SCALE));
    }
}

fn add_v(f: u32, w: f32, v: f32, r: f32) {
    if (w > 0.0) {
        atomicAdd(&v_sums[3u * f], fixed(v * w, VEL_SCALE));
        atomicAdd(&v_sums[3u * f + 1u], fixed(w, WEIGHT_SCALE));
        atomicAdd(&v_sums[3u * f + 2u], fixed(r * w, WEIGHT_SCALE));
    }
}

fn add_fill(c: u32, w: f32) {
    if (w > 0.0) {
        atomicAdd(&fill_sums[c], fixed(w, WEIGHT_SCALE));
    }
}

@compute @workgroup_size(256)
fn p2g(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= sim.n) {
        return;
    }
    let p = pos[k];
    let q = vel[k];
    if (!(finite2(p) && finite2(q))) {
        return;
    }
    let vx = clamp(q.x, -sim.max_speed, sim.max_speed);
    let vy = clamp(q.y, -sim.max_speed, sim.max_speed);
    let r = ratio[k];
    let g = p * sim.inv_dx;
    let nx = i32(sim.nx);
    let ny = i32(sim.ny);
    // u faces, at (i, j + 1/2): rows beyond the grid are dropped (the sums
    // are normalised by their weight).
    {
        let fi = clamp(floor(g.x), 0.0, f32(nx - 1));
        let tx = clamp(g.x - fi, 0.0, 1.0);
        let fy = g.y - 0.5;
        let fj = floor(fy);
        let ty = fy - fj;
        let i0 = u32(fi);
        let j0 = i32(fj);
        for (var dj = 0; dj < 2; dj++) {
            let j = j0 + dj;
            if (j >= 0 && j < ny) {
                let wy = select(1.0 - ty, ty, dj == 1);
                add_u(u_face(i0, u32(j)), (1.0 - tx) * wy, vx, r);
                add_u(u_face(i0 + 1u, u32(j)), tx * wy, vx, r);
            }
        }
    }
    // v faces, at (i + 1/2, j), the open top row ny included.
    {
        let fj = clamp(floor(g.y), 0.0, f32(ny - 1));
        let ty = clamp(g.y - fj, 0.0, 1.0);
        let fx = g.x - 0.5;
        let fi = floor(fx);
        let tx = fx - fi;
        let i0 = i32(fi);
        let j0 = u32(fj);
        for (var di = 0; di < 2; di++) {
            let i = i0 + di;
            if (i >= 0 && i < nx) {
                let wx = select(1.0 - tx, tx, di == 1);
                add_v(v_face(u32(i), j0), wx * (1.0 - ty), vy, r);
                add_v(v_face(u32(i), j0 + 1u), wx * ty, vy, r);
            }
        }
    }
    // The fill at the cell centres; the weight a wall's far side would get
    // folds back onto the border cells, so cells at walls count as full.
    {
        let c = clamp(g - vec2<f32>(0.5), vec2<f32>(0.0), vec2<f32>(f32(nx - 1), f32(ny - 1)));
        let f0 = floor(c);
        let t = c - f0;
        let i0 = u32(f0.x);
        let j0 = u32(f0.y);
        let i1 = min(i0 + 1u, sim.nx - 1u);
        let j1 = min(j0 + 1u, sim.ny - 1u);
        add_fill(cell(i0, j0), (1.0 - t.x) * (1.0 - t.y));
        add_fill(cell(i1, j0), t.x * (1.0 - t.y));
        add_fill(cell(i0, j1), (1.0 - t.x) * t.y);
        add_fill(cell(i1, j1), t.x * t.y);
    }
    atomicAdd(&counts[cell_of(p)], 1u);
}
