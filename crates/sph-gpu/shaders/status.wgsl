// What the CPU needs to know of particles that stay on the device after a
// frame: their largest speed, which the next frame's substeps are planned
// by (sph-core's `max_speed`), and how many are not finite, which only the
// CPU's guard parks.

@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec2<f32>>;
// [4]: the largest speed (f32 bits: a speed is never negative, so the bits
// order as the speeds do); [5]: particles not finite.
@group(0) @binding(3) var<storage, read_write> stats: array<atomic<u32>>;

var<workgroup> fastest: atomic<u32>;
var<workgroup> broken: atomic<u32>;

@compute @workgroup_size(256)
fn status(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(local_invocation_index) lane: u32,
) {
    if (lane == 0u) {
        atomicStore(&fastest, 0u);
        atomicStore(&broken, 0u);
    }
    workgroupBarrier();
    let k = id.x;
    if (k < sim.n) {
        let q = vel[k];
        if (finite2(pos[k]) && finite2(q)) {
            atomicMax(&fastest, bitcast<u32>(sqrt(q.x * q.x + q.y * q.y)));
        } else {
            atomicAdd(&broken, 1u);
        }
    }
    workgroupBarrier();
    if (lane == 0u) {
        atomicMax(&stats[4], atomicLoad(&fastest));
        atomicAdd(&stats[5], atomicLoad(&broken));
    }
}
