// The jelly's lattice (sph-core's `Lattice`, from the springs), moved on
// the device as the springs' own `advance` moves it on the CPU, which is
// the reference: short steps, each moving every particle at its velocity,
// then the links in turn into their strain limits (a piece's bands side by
// side, one thread each, then its seams; forward and backward by turns),
// then every particle out of the solid and into the tank; then each piece
// matched to its rest shape. After solid.wgsl, whose field and push-out it
// uses. One thread walks a band's (a piece's) links in order, as the CPU.

struct Steps {
    steps: u32,
    // A short step [s].
    h: f32,
    soft: f32,
    compression: f32,
    stretch: f32,
    alpha: f32,
    // The solver's step [s].
    dt: f32,
    members: u32,
    bands: u32,
    pieces: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(7) var<uniform> lattice: Steps;
// (position, velocity) of each coupled particle (coupled.wgsl's).
@group(0) @binding(8) var<storage, read_write> state: array<vec4<f32>>;
// Each member's coupled slot, piece by piece, band by band.
@group(0) @binding(9) var<storage, read_write> members: array<u32>;
// Each member's place in its piece's rest shape, less its centroid [m].
@group(0) @binding(10) var<storage, read_write> shape: array<vec2<f32>>;
// (member, member, rest length's bits, 0).
@group(0) @binding(11) var<storage, read_write> links: array<vec4<u32>>;
// (first member, end, first link, end) of each band.
@group(0) @binding(12) var<storage, read_write> bands: array<vec4<u32>>;
// Two a piece: (first member, end, first band, end), (first seam, end,
// 0, 0).
@group(0) @binding(13) var<storage, read_write> pieces: array<vec4<u32>>;
// Each coupled particle's position at a step's start.
@group(0) @binding(14) var<storage, read_write> start: array<vec2<f32>>;

// Moves a link's two ends along it by `soft` of its stretch each, then
// into its strain limits.
fn project_link(l: vec4<u32>) {
    let a = members[l.x];
    let b = members[l.y];
    let sa = state[a];
    let sb = state[b];
    let d = sb.xy - sa.xy;
    let len = length(d);
    if (len > 0.0) {
        let rest = bitcast<f32>(l.z);
        let lo = rest * (1.0 - lattice.compression);
        let hi = rest * (1.0 + lattice.stretch);
        let goal = clamp(len - 2.0 * lattice.soft * (len - rest), lo, hi);
        let shift = d * (0.5 * (len - goal) / len);
        state[a] = vec4<f32>(sa.xy + shift, sa.zw);
        state[b] = vec4<f32>(sb.xy - shift, sb.zw);
    }
}

// Links first..end in turn, forward or backward.
fn project(first: u32, end: u32, forward: bool) {
    if (forward) {
        for (var i = first; i < end; i++) {
            project_link(links[i]);
        }
    } else {
        for (var i = end; i > first; i--) {
            project_link(links[i - 1u]);
        }
    }
}

// A step's start kept, and each member moved at its velocity.
@compute @workgroup_size(256)
fn lattice_move(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= lattice.members) {
        return;
    }
    let s = members[id.x];
    let st = state[s];
    start[s] = st.xy;
    state[s] = vec4<f32>(st.xy + st.zw * lattice.h, st.zw);
}

@compute @workgroup_size(256)
fn lattice_bands_forward(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x < lattice.bands) {
        project(bands[id.x].z, bands[id.x].w, true);
    }
}

@compute @workgroup_size(256)
fn lattice_bands_backward(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x < lattice.bands) {
        project(bands[id.x].z, bands[id.x].w, false);
    }
}

@compute @workgroup_size(256)
fn lattice_seams_forward(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x < lattice.pieces) {
        let seams = pieces[2u * id.x + 1u];
        project(seams.x, seams.y, true);
    }
}

@compute @workgroup_size(256)
fn lattice_seams_backward(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x < lattice.pieces) {
        let seams = pieces[2u * id.x + 1u];
        project(seams.x, seams.y, false);
    }
}

// The velocity is the step's displacement; then out of the solid (its
// velocity into it taken away) and into the tank.
@compute @workgroup_size(256)
fn lattice_finish(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= lattice.members) {
        return;
    }
    let s = members[id.x];
    var x = state[s].xy;
    var v = (x - start[s]) * (1.0 / lattice.h);
    // (No solid: `push_out` finds nothing inside.)
    push_one_out(&x, &v);
    state[s] = vec4<f32>(clamp(x, vec2<f32>(0.0), vec2<f32>(sim.width, sim.height)), v);
}

// Rigid shape matching, a piece a thread: the rest shape turned to fit the
// members best about their centroid; each member moved `alpha` of the way
// to its place there, the move over the solver's step added to its
// velocity (the sums in member order, as the CPU's).
@compute @workgroup_size(256)
fn lattice_match(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= lattice.pieces || lattice.alpha <= 0.0) {
        return;
    }
    let m = pieces[2u * id.x];
    if (m.y - m.x < 2u) {
        return;
    }
    var sum = vec2<f32>(0.0);
    for (var k = m.x; k < m.y; k++) {
        sum = sum + state[members[k]].xy;
    }
    let c = sum / f32(m.y - m.x);
    var d = 0.0;
    var cross = 0.0;
    for (var k = m.x; k < m.y; k++) {
        let p = state[members[k]].xy - c;
        let q = shape[k];
        d = d + dot(q, p);
        cross = cross + (q.x * p.y - q.y * p.x);
    }
    let len = sqrt(d * d + cross * cross);
    if (len <= 0.0) {
        return;
    }
    let cosine = d / len;
    let sine = cross / len;
    let inv_dt = 1.0 / lattice.dt;
    for (var k = m.x; k < m.y; k++) {
        let s = members[k];
        let q = shape[k];
        let st = state[s];
        let goal = c + vec2<f32>(cosine * q.x - sine * q.y, sine * q.x + cosine * q.y);
        let step = (goal - st.xy) * lattice.alpha;
        state[s] = vec4<f32>(st.xy + step, st.zw + step * inv_dt);
    }
}
