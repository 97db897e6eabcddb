// The moving solid's push-out, every substep (sph-core's
// `push_out_of_solid` and `KinematicSolid::push_out`): a particle inside
// goes out along the field's gradient (or ahead of a solid sweeping over
// it), stays in the tank, and loses its velocity into the solid relative
// to the solid's own. The field: the signed distance [m] (negative inside)
// and the solid's velocity at the centres of a cols x rows grid whose cell
// (0, 0) has its lower-left corner at the origin.

struct SolidGrid {
    origin: vec2<f32>,
    cell: f32,
    cols: u32,
    rows: u32,
    // Cells inside the solid (0: no solid).
    inside: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(1) var<uniform> solid: SolidGrid;
@group(0) @binding(2) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> vel: array<vec2<f32>>;
@group(0) @binding(4) var<storage, read_write> field: array<f32>;
@group(0) @binding(5) var<storage, read_write> field_vel: array<vec2<f32>>;
// The frame's counters; [3]: particles pushed out.
@group(0) @binding(6) var<storage, read_write> stats: array<atomic<u32>>;

// Below this speed [m/s] the solid pushes what is inside it out to the
// nearest face; above, out of the face ahead where the nearest one trails
// (sph-core's SWEEP_SPEED), set by the pipeline.
override SWEEP_SPEED: f32;

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    return a + (b - a) * t;
}

// The lower-left cell of a point's bilinear stencil and the fractions;
// ok false more than half a cell outside the grid.
struct Located {
    ok: bool,
    i: u32,
    j: u32,
    t: vec2<f32>,
}

fn locate(p: vec2<f32>) -> Located {
    var out = Located(false, 0u, 0u, vec2<f32>(0.0));
    if (solid.cols == 0u || solid.rows == 0u || !finite2(p)) {
        return out;
    }
    let f = (p - solid.origin) / solid.cell - 0.5;
    let w = f32(solid.cols - 1u);
    let h = f32(solid.rows - 1u);
    if (f.x < -1.0 || f.y < -1.0 || f.x > w + 1.0 || f.y > h + 1.0) {
        return out;
    }
    let x = clamp(f.x, 0.0, w);
    let y = clamp(f.y, 0.0, h);
    let i = min(u32(x), select(solid.cols - 2u, 0u, solid.cols < 2u));
    let j = min(u32(y), select(solid.rows - 2u, 0u, solid.rows < 2u));
    return Located(true, i, j, vec2<f32>(x - f32(i), y - f32(j)));
}

// The four cells of a stencil: (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1),
// clamped to the grid.
fn corners(i: u32, j: u32) -> vec4<u32> {
    let i1 = min(i + 1u, solid.cols - 1u);
    let j1 = min(j + 1u, solid.rows - 1u);
    return vec4<u32>(j * solid.cols + i, j * solid.cols + i1, j1 * solid.cols + i, j1 * solid.cols + i1);
}

fn velocity_at(p: vec2<f32>) -> vec2<f32> {
    let l = locate(p);
    if (!l.ok) {
        return vec2<f32>(0.0);
    }
    let k = corners(l.i, l.j);
    let low = mix(field_vel[k.x], field_vel[k.y], l.t.x);
    let high = mix(field_vel[k.z], field_vel[k.w], l.t.x);
    return mix(low, high, l.t.y);
}

// Outward normal at a cell from central differences; up where flat.
fn cell_normal(i: u32, j: u32) -> vec2<f32> {
    let l = select(i - 1u, 0u, i == 0u);
    let r = min(i + 1u, solid.cols - 1u);
    let b = select(j - 1u, 0u, j == 0u);
    let t = min(j + 1u, solid.rows - 1u);
    let c = solid.cols;
    let n = vec2<f32>(field[j * c + r] - field[j * c + l], field[t * c + i] - field[b * c + i]);
    let len = length(n);
    if (len > 0.0 && finite(len)) {
        return n / len;
    }
    return vec2<f32>(0.0, 1.0);
}

// Signed distance and outward normal at a point; ok false outside the grid.
struct Surface {
    ok: bool,
    phi: f32,
    normal: vec2<f32>,
}

fn surface(p: vec2<f32>) -> Surface {
    let l = locate(p);
    if (!l.ok) {
        return Surface(false, 0.0, vec2<f32>(0.0));
    }
    let k = corners(l.i, l.j);
    let a = field[k.x];
    let b = field[k.y];
    let c = field[k.z];
    let d = field[k.w];
    let tx = l.t.x;
    let ty = l.t.y;
    let phi = lerp(lerp(a, b, tx), lerp(c, d, tx), ty);
    // Unit length but on the medial axis, where the nearest cell's own
    // slope says which side is out.
    let grad = vec2<f32>(lerp(b - a, d - c, ty), lerp(c - a, d - b, tx));
    var normal: vec2<f32>;
    if (length(grad) > 0.5 * solid.cell) {
        normal = normalize(grad);
    } else {
        let ni = min(l.i + u32(tx > 0.5), solid.cols - 1u);
        let nj = min(l.j + u32(ty > 0.5), solid.rows - 1u);
        normal = cell_normal(ni, nj);
    }
    return Surface(true, phi, normal);
}

// Where a point lies inside the solid: depth, outward normal, velocity.
struct Contact {
    ok: bool,
    depth: f32,
    normal: vec2<f32>,
    velocity: vec2<f32>,
}

fn contact(p: vec2<f32>) -> Contact {
    let none = Contact(false, 0.0, vec2<f32>(0.0), vec2<f32>(0.0));
    if (solid.inside == 0u) {
        return none;
    }
    let s = surface(p);
    if (!s.ok || s.phi >= 0.0) {
        return none;
    }
    return Contact(true, -s.phi, s.normal, velocity_at(p));
}

// A point inside, moved out, and the last contact.
struct Pushed {
    ok: bool,
    x: vec2<f32>,
    c: Contact,
}

// From p inside along dir to the surface (sphere tracing, steps of at
// least half a cell); ok false where the grid's edge comes first.
fn out_along(p: vec2<f32>, dir: vec2<f32>) -> Pushed {
    var x = p;
    for (var k = 0; k < 256; k++) {
        let s = surface(x);
        if (!s.ok) {
            break;
        }
        if (s.phi >= 0.0) {
            return Pushed(true, x, Contact(true, 0.0, s.normal, velocity_at(x)));
        }
        x = x + dir * max(-s.phi, 0.5 * solid.cell);
    }
    return Pushed(false, p, Contact(false, 0.0, vec2<f32>(0.0), vec2<f32>(0.0)));
}

fn push_out(p: vec2<f32>) -> Pushed {
    var c = contact(p);
    if (!c.ok) {
        return Pushed(false, p, c);
    }
    let speed = length(c.velocity);
    if (speed > SWEEP_SPEED && dot(c.velocity, c.normal) < -0.3 * speed) {
        let ahead = out_along(p, c.velocity / speed);
        if (ahead.ok) {
            return ahead;
        }
    }
    var x = p;
    for (var k = 0; k < 4; k++) {
        x = x + c.normal * c.depth;
        let next = contact(x);
        if (next.ok && next.depth > 1e-4 * solid.cell) {
            c = next;
        } else {
            break;
        }
    }
    return Pushed(true, x, c);
}

// A particle at x moving at v pushed out where it is inside the solid
// (sph-core's `push_one_out`): put back on the surface and into the tank,
// its velocity into the surface, relative to the solid's, taken away;
// whether it was inside.
fn push_one_out(x: ptr<function, vec2<f32>>, v: ptr<function, vec2<f32>>) -> bool {
    let r = push_out(*x);
    if (!r.ok) {
        return false;
    }
    *x = clamp(r.x, vec2<f32>(0.0), vec2<f32>(sim.width, sim.height));
    let into = dot(*v - r.c.velocity, r.c.normal);
    if (into < 0.0) {
        *v = *v - into * r.c.normal;
    }
    return true;
}

@compute @workgroup_size(256)
fn push(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= sim.n) {
        return;
    }
    var x = pos[k];
    var v = vel[k];
    if (finite2(v) && push_one_out(&x, &v)) {
        pos[k] = x;
        vel[k] = v;
        atomicAdd(&stats[3], 1u);
    }
}
