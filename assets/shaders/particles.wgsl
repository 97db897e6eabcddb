// Particles as unshaded hexagons (paper section 3), one instanced draw;
// the tank as a filled rectangle behind them, with an optional outline.
// The liquid style: each particle splatted as a smooth bump into a field
// at half resolution, then the field drawn as water with a soft edge.
// The picture style: the liquid, then textured triangles from an atlas.

struct View {
    // Tank metres to clip space: clip = tank * scale + offset.
    scale: vec2<f32>,
    offset: vec2<f32>,
    background: vec4<f32>,
    outline: vec4<f32>,
    // Tank size [m] and outline width [m].
    tank: vec2<f32>,
    outline_width: f32,
    // 1: draw only the instances of weight 0 as hexagons (the liquid style
    // draws the rest as water).
    solids_only: f32,
    // Splat radius in instance radii, the soft edge's start and end (field
    // weight), the surface highlight (0..1).
    liquid: vec4<f32>,
    // Target width, height; field width, height [px].
    screen: vec4<f32>,
};

@group(0) @binding(0) var<uniform> view: View;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

// A vertex no triangle covers: the instance is left out.
const NOWHERE: vec4<f32> = vec4<f32>(2.0, 2.0, 2.0, 1.0);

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
    if view.solids_only > 0.5 && color.a > 0.0 {
        out.position = NOWHERE;
    }
    out.color = vec4<f32>(color.rgb, 1.0);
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

struct SplatOut {
    @builtin(position) position: vec4<f32>,
    // Premultiplied by the bump's height at its centre.
    @location(0) color: vec4<f32>,
    // Position in the bump, -1..1 across.
    @location(1) local: vec2<f32>,
    @location(2) saturation: f32,
};

// Smallest bump radius [field px]: a smaller one could fall between pixel
// centres and leave holes.
const MIN_SPLAT_PX: f32 = 1.5;

@vertex
fn vs_splat(
    @builtin(vertex_index) v: u32,
    @location(1) center: vec2<f32>,
    @location(2) radius: f32,
    @location(3) color: vec4<f32>,
) -> SplatOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let corner = corners[v];
    let r = radius * view.liquid.x;
    // Field pixels per metre: clip spans 2 over the field's width.
    let px = 0.5 * view.scale.x * view.screen.z;
    let drawn = max(r, MIN_SPLAT_PX / px);
    var out: SplatOut;
    out.position = vec4<f32>((center + corner * drawn) * view.scale + view.offset, 0.0, 1.0);
    if color.a == 0.0 {
        out.position = NOWHERE;
    }
    // A bump drawn wider than asked is lower by the same area.
    let height = (r * r) / (drawn * drawn);
    out.color = vec4<f32>(color.rgb * height, height);
    out.local = corner;
    out.saturation = (max(color.r, max(color.g, color.b)) - min(color.r, min(color.g, color.b))) * height;
    return out;
}

struct FieldOut {
    @location(0) color: vec4<f32>,
    @location(1) saturation: vec4<f32>,
};

@fragment
fn fs_splat(in: SplatOut) -> FieldOut {
    let q = dot(in.local, in.local);
    if q >= 1.0 {
        discard;
    }
    let w = (1.0 - q) * (1.0 - q);
    var out: FieldOut;
    out.color = in.color * w;
    out.saturation = vec4<f32>(in.saturation * w, 0.0, 0.0, 0.0);
    return out;
}

@group(1) @binding(0) var field_color: texture_2d<f32>;
@group(1) @binding(1) var field_saturation: texture_2d<f32>;
@group(1) @binding(2) var field_sampler: sampler;

// One triangle over the whole target.
@vertex
fn vs_screen(@builtin(vertex_index) v: u32) -> @builtin(position) vec4<f32> {
    let p = vec2<f32>(f32((v << 1u) & 2u), f32(v & 2u));
    return vec4<f32>(p * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_liquid(@builtin(position) position: vec4<f32>) -> @location(0) vec4<f32> {
    let uv = position.xy / view.screen.xy;
    let f = textureSample(field_color, field_sampler, uv);
    let s = textureSample(field_saturation, field_sampler, uv).r;
    let w = f.a;
    let cover = smoothstep(view.liquid.y, view.liquid.z, w);
    if cover <= 0.0 {
        discard;
    }
    // The weighted mean colour, its saturation (max - min) set back to the
    // weighted mean of the particles' own around the same mean level.
    var c = f.rgb / w;
    let want = s / w;
    let hi = max(c.r, max(c.g, c.b));
    let lo = min(c.r, min(c.g, c.b));
    if hi - lo > 1e-3 {
        let mid = 0.5 * (hi + lo);
        c = clamp(mid + (c - mid) * (want / (hi - lo)), vec3<f32>(0.0), vec3<f32>(1.0));
    }
    // A lighter rim where the field falls towards the edge: the surface.
    let rim = 1.0 - smoothstep(view.liquid.z, 3.0 * view.liquid.z, w);
    c = mix(c, vec3<f32>(1.0), view.liquid.w * rim);
    return vec4<f32>(c, cover);
}

@group(1) @binding(0) var atlas: texture_2d<f32>;
@group(1) @binding(1) var atlas_sampler: sampler;

struct PictureOut {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_picture(@location(0) pos: vec2<f32>, @location(1) uv: vec2<f32>) -> PictureOut {
    var out: PictureOut;
    out.position = vec4<f32>(pos * view.scale + view.offset, 0.0, 1.0);
    out.uv = uv;
    return out;
}

// Outside the visitor (alpha below one half) the liquid beneath shows.
// The atlas is premultiplied: dividing by alpha undoes the filter's mix
// with the black outside.
@fragment
fn fs_picture(in: PictureOut) -> @location(0) vec4<f32> {
    let c = textureSample(atlas, atlas_sampler, in.uv);
    if c.a < 0.5 {
        discard;
    }
    return vec4<f32>(c.rgb / c.a, 1.0);
}
