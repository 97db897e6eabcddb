// The gate of a solve's iteration (pcg.wgsl): its indirect dispatch sizes,
// open while the solve has not converged, closed (zero workgroups) once it
// has. Apart from pcg.wgsl, whose kernels use every storage binding a
// device is asked for. (common.wgsl comes first: `sim` is binding 0.)

struct State {
    iterations: u32,
    converged: u32,
    rmax: f32,
    _pad: u32,
}

@group(0) @binding(1) var<storage, read> state: State;
// The iteration's dispatch sizes (x, y, z each), and what they are while
// the solve moves.
@group(0) @binding(2) var<storage, read_write> gates: array<u32>;
@group(0) @binding(3) var<storage, read> gate_sizes: array<u32>;

@compute @workgroup_size(1)
fn gate() {
    let open = state.converged == 0u;
    for (var i = 0u; i < arrayLength(&gate_sizes); i = i + 1u) {
        gates[i] = select(0u, gate_sizes[i], open);
    }
}
