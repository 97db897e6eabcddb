// The transfer back: each particle's new velocity (the grid's change added
// to its own, blended with the grid's velocity by the FLIP ratio), its move
// with the drift displacement, the walls and the speed limit; and the
// density and pressure of its cell, for the dumps.

@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> u_faces: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> v_faces: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> cell_data: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> phi: array<f32>;
// (density [kg/m²], pressure [Pa m]) of each particle's cell.
@group(0) @binding(7) var<storage, read_write> dens: array<vec2<f32>>;
// The surface above each cell [m] (grid.wgsl's `surface`).
@group(0) @binding(8) var<storage, read_write> top: array<f32>;

// Depth damping's factor at `depth` [m] under the surface over a substep
// (sph-core's `Damper`): 1 above the start, ramping to full at the ramp's
// end, where the speed halves every half-life.
fn damping(depth: f32) -> f32 {
    let ramp = clamp((depth - sim.damp_start) * sim.damp_inv_ramp, 0.0, 1.0);
    return select(exp2(sim.damp_rate * ramp), 1.0, ramp <= 0.0);
}

// Integer part clamped to 0..=top and the fraction in 0..=1, along a face
// grid's normal.
fn split(f: f32, top: u32) -> vec2<f32> {
    let i = min(max(floor(f), 0.0), f32(top));
    return vec2<f32>(i, clamp(f - i, 0.0, 1.0));
}

// Two indices and the second's weight across a face grid of n centres:
// beyond the outer centres a coordinate takes that face alone.
fn across(f: f32, n: u32) -> vec3<f32> {
    let i = floor(f);
    if (i < 0.0) {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    if (i >= f32(n - 1u)) {
        return vec3<f32>(f32(n - 1u), f32(n - 1u), 0.0);
    }
    return vec3<f32>(i, i + 1.0, f - i);
}

fn sample_u(g: vec2<f32>) -> vec4<f32> {
    let w = sim.nx + 1u;
    let s = split(g.x, w - 2u);
    let rows = across(g.y - 0.5, sim.ny);
    let c0 = u32(s.x);
    let r0 = u32(rows.x) * w;
    let r1 = u32(rows.y) * w;
    let low = mix(u_faces[r0 + c0], u_faces[r0 + c0 + 1u], s.y);
    let high = mix(u_faces[r1 + c0], u_faces[r1 + c0 + 1u], s.y);
    return mix(low, high, rows.z);
}

fn sample_v(g: vec2<f32>) -> vec4<f32> {
    let w = sim.nx;
    let s = split(g.y, sim.ny - 1u);
    let cols = across(g.x - 0.5, w);
    let r0 = u32(s.x) * w;
    let r1 = r0 + w;
    let c0 = u32(cols.x);
    let c1 = u32(cols.y);
    let low = mix(v_faces[r0 + c0], v_faces[r0 + c1], cols.z);
    let high = mix(v_faces[r1 + c0], v_faces[r1 + c1], cols.z);
    return mix(low, high, s.y);
}

// The walls and the speed limit (sph-core's `Guard`): a particle outside
// the tank goes back onto the wall, loses its normal velocity and keeps
// `friction` of the tangential.
fn guard(p: ptr<function, vec2<f32>>, q: ptr<function, vec2<f32>>) {
    let speed2 = dot(*q, *q);
    if (speed2 > sim.max_speed * sim.max_speed) {
        *q = *q * (sim.max_speed / sqrt(speed2));
    }
    if ((*p).x < 0.0 || (*p).x > sim.width) {
        (*p).x = clamp((*p).x, 0.0, sim.width);
        (*q).x = 0.0;
        (*q).y = (*q).y * sim.friction;
    }
    if ((*p).y < 0.0 || (*p).y > sim.height) {
        (*p).y = clamp((*p).y, 0.0, sim.height);
        (*q).y = 0.0;
        (*q).x = (*q).x * sim.friction;
    }
}

@compute @workgroup_size(256)
fn g2p(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= sim.n) {
        return;
    }
    var p = pos[k];
    var q = vel[k];
    if (!(finite2(p) && finite2(q))) {
        // Left for the guard at the end of the frame, which parks it.
        return;
    }
    let c = cell_of(p);
    dens[k] = vec2<f32>(
        sim.rest_density * cell_data[c].w / sim.rest_fill,
        phi[c] * sim.rest_density / sim.dt,
    );
    let g = p * sim.inv_dx;
    let u = sample_u(g);
    let v = sample_v(g);
    let pic = vec2<f32>(u.x, v.x);
    let flip = q + vec2<f32>(u.x - u.y, v.x - v.y);
    q = sim.flip_ratio * flip + (1.0 - sim.flip_ratio) * pic;
    if (sim.damping != 0u) {
        q = q * damping(top[c] - p.y - sim.dx);
    }
    p = p + q * sim.dt + vec2<f32>(u.w, v.w);
    guard(&p, &q);
    pos[k] = p;
    vel[k] = q;
}

// The walls and the speed limit again, after separation's push (the last
// substep's), as the CPU FLIP's walls pass ends every substep; and at the
// frame's end after the jelly's and the solid's moves, as the CPU's guard
// does to the particles that come back.
@compute @workgroup_size(256)
fn walls(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= sim.n) {
        return;
    }
    var p = pos[k];
    var q = vel[k];
    if (finite2(p) && finite2(q)) {
        guard(&p, &q);
        pos[k] = p;
        vel[k] = q;
    }
}
