// Particles as unshaded hexagons (paper section 3), one instanced draw;
// the tank as a filled rectangle behind them, with an optional outline.

struct View {
    // Tank metres to clip space: clip = tank * scale + offset.
    scale: vec2<f32>,
    offset: vec2<f32>,
    background: vec4<f32>,
    outline: vec4<f32>,
    // Tank size [m] and outline width [m].
    tank: vec2<f32>,
    outline_width: f32,
    _pad: f32,
};

@group(0) @binding(0) var<uniform> view: View;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_hex(
    @location(0) corner: vec2<f32>,
    @location(1) center: vec2<f32>,
    @location(2) radius: f32,
    @location(3) color: vec4<f32>,
) -> VsOut {
    let p = center + corner * radius;
    var out: VsOut;
    out.position = vec4<f32>(p * view.scale + view.offset, 0.0, 1.0);
    out.color = color;
    return out;
}

// Instance 0: the outline (the tank grown by the outline width); instance 1:
// the tank's background.
@vertex
fn vs_rect(@builtin(vertex_index) v: u32, @builtin(instance_index) i: u32) -> VsOut {
    var uv = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    );
    let grow = select(0.0, view.outline_width, i == 0u);
    let p = uv[v] * (view.tank + 2.0 * grow) - vec2<f32>(grow, grow);
    var out: VsOut;
    out.position = vec4<f32>(p * view.scale + view.offset, 0.0, 1.0);
    out.color = select(view.background, view.outline, i == 0u);
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return in.color;
}
