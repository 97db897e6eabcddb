// The moving solid on the MAC grid, from its field once a frame, after
// `solid.wgsl` (its field and sampling): the cells whose centre lies
// inside it, and the faces next to them closed with its velocity
// (coefficient 0; `grid.wgsl`'s `pockets` gives the faces of water the
// solid shuts off from the air the weak tie, as the CPU FLIP does), the
// others open (coefficient -1).

@group(0) @binding(7) var<storage, read_write> solid_cells: array<u32>;
@group(0) @binding(8) var<storage, read_write> solid_u: array<vec2<f32>>;
@group(0) @binding(9) var<storage, read_write> solid_v: array<vec2<f32>>;

// Whether a point lies inside the solid (the field negative there).
fn inside_at(p: vec2<f32>) -> bool {
    let s = surface(p);
    return s.ok && s.phi < 0.0;
}

// One thread a cell of the MAC grid: inside where its centre is.
@compute @workgroup_size(256)
fn cells(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= sim.nx * sim.ny) {
        return;
    }
    let centre = (vec2<f32>(f32(c % sim.nx), f32(c / sim.nx)) + 0.5) * sim.dx;
    solid_cells[c] = u32(inside_at(centre));
}

fn inside_cell(i: u32, j: u32) -> bool {
    return solid_cells[j * sim.nx + i] != 0u;
}

// One thread a face, the u faces ((nx + 1) x ny) then the v faces
// (nx x (ny + 1)), after `cells`: closed where a cell beside it is inside
// (the tank's walls are not the solid's).
@compute @workgroup_size(256)
fn faces(@builtin(global_invocation_id) id: vec3<u32>) {
    let nx = sim.nx;
    let ny = sim.ny;
    let nu = (nx + 1u) * ny;
    let t = id.x;
    if (t < nu) {
        let i = t % (nx + 1u);
        let j = t / (nx + 1u);
        var face = vec2<f32>(-1.0, 0.0);
        if (i >= 1u && i < nx && (inside_cell(i - 1u, j) || inside_cell(i, j))) {
            face = vec2<f32>(0.0, velocity_at(vec2<f32>(f32(i), f32(j) + 0.5) * sim.dx).x);
        }
        solid_u[t] = face;
        return;
    }
    let k = t - nu;
    if (k >= nx * (ny + 1u)) {
        return;
    }
    let i = k % nx;
    let j = k / nx;
    var face = vec2<f32>(-1.0, 0.0);
    if (j >= 1u && ((j < ny && inside_cell(i, j)) || inside_cell(i, j - 1u))) {
        face = vec2<f32>(0.0, velocity_at(vec2<f32>(f32(i) + 0.5, f32(j)) * sim.dx).y);
    }
    solid_v[k] = face;
}
