// The particles a coupling (the springs) moves, gathered into a compact
// list for the CPU and written back from it.

@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> index: array<u32>;
// (position, velocity) of each coupled particle.
@group(0) @binding(4) var<storage, read_write> state: array<vec4<f32>>;

// Their positions at the start of a substep, before the transfer.
@compute @workgroup_size(256)
fn gather_positions(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k < sim.coupled) {
        state[k] = vec4<f32>(pos[index[k]], 0.0, 0.0);
    }
}

// Their velocities after the transfer, beside those positions.
@compute @workgroup_size(256)
fn gather_velocities(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k < sim.coupled) {
        state[k] = vec4<f32>(state[k].xy, vel[index[k]]);
    }
}

@compute @workgroup_size(256)
fn scatter(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k < sim.coupled) {
        let i = index[k];
        pos[i] = state[k].xy;
        vel[i] = state[k].zw;
    }
}
