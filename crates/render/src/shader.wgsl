struct Globals {
    view_proj: mat4x4<f32>,
    light_vp: mat4x4<f32>,
    // direction the key light travels, world frame
    light_dir: vec4<f32>,
    eye: vec4<f32>,
    // x: ground height (m); y: 1 to draw the grid; z: grid line width, pixels
    ground: vec4<f32>,
    // x: how far the ghost is pushed back along the view ray (m); y: glass alpha; zw: the
    // sub-pixel jitter of the frame, NDC
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

struct VIn {
    @location(0) pos: vec3<f32>,
    @location(1) nrm: vec3<f32>,
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) n0: vec4<f32>,
    @location(7) n1: vec4<f32>,
    @location(8) n2: vec4<f32>,
    @location(9) color: vec4<f32>,
};

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) nrm: vec3<f32>,
    @location(2) color: vec4<f32>,
};

// The camera's clip position of a world point, jittered by a fraction of a pixel.
fn clip_of(world: vec4<f32>) -> vec4<f32> {
    let c = g.view_proj * world;
    return vec4<f32>(c.xy + g.params.zw * c.w, c.zw);
}

fn world_of(v: VIn) -> vec4<f32> {
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    return m * vec4<f32>(v.pos, 1.0);
}

@vertex
fn vs_main(v: VIn) -> VOut {
    return main_out(v);
}

fn main_out(v: VIn) -> VOut {
    let world = world_of(v);
    let nm = mat3x3<f32>(v.n0.xyz, v.n1.xyz, v.n2.xyz);
    var o: VOut;
    o.clip = clip_of(world);
    o.world = world.xyz;
    o.nrm = normalize(nm * v.nrm);
    o.color = v.color;
    return o;
}

// The ghost: pushed back along the view ray (its image unchanged), so that near-coplanar
// faces of the twin win the depth test on every sample instead of fighting it.
@vertex
fn vs_ghost(v: VIn) -> VOut {
    let world = world_of(v).xyz;
    let pushed = world + normalize(world - g.eye.xyz) * g.params.x;
    var o: VOut;
    o.clip = clip_of(vec4<f32>(pushed, 1.0));
    o.world = world;
    o.nrm = vec3<f32>(0.0, 0.0, 1.0);
    o.color = v.color;
    return o;
}

// A cut-away link's far walls, pushed 5 mm back along the view ray: a wall flush with another
// part (the cabin's floor on the platform) loses to it instead of fighting it.
@vertex
fn vs_inside(v: VIn) -> VOut {
    var o = main_out(v);
    let pushed = o.world + normalize(o.world - g.eye.xyz) * 0.005;
    o.clip = clip_of(vec4<f32>(pushed, 1.0));
    return o;
}

// One flat colour: a silhouette, no shading, no shadow lookups.
@fragment
fn fs_ghost_front(i: VOut) -> @location(0) vec4<f32> {
    return i.color;
}

@fragment
fn fs_ghost_behind(i: VOut) -> @location(0) vec4<f32> {
    return vec4<f32>(i.color.rgb, i.color.a / 3.0);
}

@vertex
fn vs_shadow(v: VIn) -> @builtin(position) vec4<f32> {
    return g.light_vp * world_of(v);
}

fn lit(world: vec3<f32>, n: vec3<f32>) -> f32 {
    let lp = g.light_vp * vec4<f32>(world + n * 0.01, 1.0);
    let uv = vec2<f32>(lp.x * 0.5 + 0.5, 0.5 - lp.y * 0.5);
    if (uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0 || lp.z > 1.0) {
        return 1.0;
    }
    // one comparison tap: the linear comparison sampler filters 2×2 texels (hardware PCF);
    // a 3×3 loop of taps cost 3× the frame time on lavapipe
    return textureSampleCompareLevel(shadow_map, shadow_sampler, uv, lp.z - 0.0015);
}

// x^48 by squaring: lavapipe evaluates pow() as exp2(48 log2 x), two polynomial expansions a
// pixel
fn pow48(x: f32) -> f32 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let x16 = x8 * x8;
    return x16 * x16 * x16;
}

// Blinn-Phong: ambient, key-light diffuse and specular, the key light shadowed.
fn shade(world: vec3<f32>, n_in: vec3<f32>, base: vec3<f32>) -> vec3<f32> {
    // a unit vector already (normalised on the CPU)
    let l = -g.light_dir.xyz;
    let v = normalize(g.eye.xyz - world);
    var n = n_in;
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    let h = normalize(l + v);
    let diff = max(dot(n, l), 0.0);
    let spec = pow48(max(dot(n, h), 0.0)) * 0.2;
    let s = lit(world, n);
    return base * (0.25 + 0.8 * diff * s) + vec3<f32>(spec * s);
}

@fragment
fn fs_main(i: VOut) -> @location(0) vec4<f32> {
    return vec4<f32>(shade(i.world, normalize(i.nrm), i.color.rgb), i.color.a);
}

// A cut-away link's near walls: glass, shaded but unshadowed.
@fragment
fn fs_glass(i: VOut) -> @location(0) vec4<f32> {
    let n = normalize(i.nrm);
    let l = -g.light_dir.xyz;
    let v = normalize(g.eye.xyz - i.world);
    let h = normalize(l + v);
    let diff = max(dot(n, l), 0.0);
    let spec = pow48(max(dot(n, h), 0.0)) * 0.3;
    return vec4<f32>(i.color.rgb * (0.35 + 0.7 * diff) + vec3<f32>(spec), g.params.y);
}

// A drawn region's box and bands: x, y in normalised device coordinates, and depth (0 for the
// box: nothing passes there; 1, the far plane, for the bands: the scene draws there as on a
// cleared frame).
@vertex
fn vs_mask(@location(0) p: vec3<f32>) -> @builtin(position) vec4<f32> {
    return vec4<f32>(p, 1.0);
}

// The background, linear RGB.
@fragment
fn fs_mask() -> @location(0) vec4<f32> {
    return vec4<f32>(0.55, 0.62, 0.70, 1.0);
}

struct GOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn vs_ground(@builtin(vertex_index) k: u32) -> GOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-30.0, -30.0), vec2<f32>(30.0, -30.0), vec2<f32>(30.0, 30.0),
        vec2<f32>(-30.0, -30.0), vec2<f32>(30.0, 30.0), vec2<f32>(-30.0, 30.0));
    let c = corners[k];
    let world = vec3<f32>(c.x, c.y, g.ground.x + 0.002);
    var o: GOut;
    o.clip = clip_of(vec4<f32>(world, 1.0));
    o.world = world;
    return o;
}

// Ground grid: a line on every metre, anti-aliased by the screen-space derivative.
@fragment
fn fs_ground(i: GOut) -> @location(0) vec4<f32> {
    let c = i.world.xy;
    let w = max(fwidth(c) * g.ground.z, vec2<f32>(1e-4, 1e-4));
    let d = abs(fract(c - 0.5) - 0.5) / w;
    let line = 1.0 - min(min(d.x, d.y), 1.0);
    let base = mix(vec3<f32>(0.32, 0.33, 0.35), vec3<f32>(0.08, 0.08, 0.09), line * g.ground.y);
    return vec4<f32>(shade(i.world, vec3<f32>(0.0, 0.0, 1.0), base), 1.0);
}
