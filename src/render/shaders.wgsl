// handme renderer shaders: main (colour + id), id-only and shadow depth. With one sample the
// main and id-only passes write the final ids and metric depth themselves (the `_direct`
// entry points); with four, `resolve.wgsl` resolves them afterwards.

struct FrameU {
    clip_from_world: mat4x4<f32>,
    light_clip_from_world: mat4x4<f32>,
    camera_pos: vec4<f32>,     // xyz: camera position in the world
    to_light: vec4<f32>,       // xyz: unit direction towards the key light
    key_colour: vec4<f32>,     // rgb: key light (linear, times intensity)
    sky: vec4<f32>,            // rgb: ambient from +z
    ground: vec4<f32>,         // rgb: ambient from -z
    shadow_rect: vec4<f32>,    // xy: atlas uv offset of this view's shadow tile, zw: size
    material: vec4<f32>,       // x: specular strength, y: shininess
    shadow: vec4<f32>,         // x: atlas texel size (uv), y: normal offset (m), z: 1 = on
    camera_axis: vec4<f32>,    // xyz: unit optical axis (the camera's +z) in the world
};

struct DrawU {
    world_from_mesh: mat4x4<f32>,
    base_colour: vec4<f32>,
    ids: vec4<u32>,            // x: instance id
};

// False for meshes without a texture: their pipeline skips the albedo sample (set per
// pipeline, so the branch is compiled away rather than masked on a CPU adapter).
override TEXTURED: bool = true;

@group(0) @binding(0) var<uniform> fu: FrameU;
@group(1) @binding(0) var<uniform> du: DrawU;
@group(2) @binding(0) var albedo_tex: texture_2d<f32>;
@group(2) @binding(1) var albedo_samp: sampler;
@group(3) @binding(0) var shadow_map: texture_depth_2d;
@group(3) @binding(1) var shadow_samp: sampler_comparison;

struct VIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    // Shadow-map clip position of the normal-offset point (see `shadow_factor`).
    @location(3) light: vec4<f32>,
};

@vertex
fn vs_main(v: VIn) -> VOut {
    let w = du.world_from_mesh * vec4<f32>(v.pos, 1.0);
    var o: VOut;
    o.clip = fu.clip_from_world * w;
    o.world = w.xyz;
    o.normal = (du.world_from_mesh * vec4<f32>(v.normal, 0.0)).xyz;
    o.uv = v.uv;
    let n = normalize(o.normal);
    o.light = fu.light_clip_from_world * vec4<f32>(w.xyz + n * fu.shadow.y, 1.0);
    return o;
}

@vertex
fn vs_shadow(v: VIn) -> @builtin(position) vec4<f32> {
    let w = du.world_from_mesh * vec4<f32>(v.pos, 1.0);
    return fu.light_clip_from_world * w;
}

// `light`: the shadow-map clip position of the point offset along its vertex normal, from the
// vertex shader (the light's projection is orthographic, so interpolating it is exact).
fn shadow_factor(light: vec4<f32>) -> f32 {
    if (fu.shadow.z < 0.5) {
        return 1.0;
    }
    let ndc = light.xyz / light.w;
    let uv = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    if (any(uv < vec2<f32>(0.0)) || any(uv > vec2<f32>(1.0)) || ndc.z > 1.0) {
        return 1.0;
    }
    // One bilinear comparison tap (2x2-texel PCF). Four taps at half-texel offsets (a 3x3
    // footprint) cost about a sixth of the frame on a CPU adapter and changed the golden
    // image by a mean 0.005 levels, so the single tap stays.
    let texel = fu.shadow.x;
    let lo = fu.shadow_rect.xy + vec2<f32>(texel);
    let hi = fu.shadow_rect.xy + fu.shadow_rect.zw - vec2<f32>(texel);
    let centre = fu.shadow_rect.xy + uv * fu.shadow_rect.zw;
    return textureSampleCompareLevel(shadow_map, shadow_samp, clamp(centre, lo, hi), ndc.z);
}

struct FOut {
    @location(0) colour: vec4<f32>,
    @location(1) id: f32,
};

fn shade(i: VOut) -> vec4<f32> {
    var tex = vec4<f32>(1.0);
    if (TEXTURED) {
        tex = textureSample(albedo_tex, albedo_samp, i.uv);
    }
    var n = normalize(i.normal);
    let v = normalize(fu.camera_pos.xyz - i.world);
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    let albedo = du.base_colour.rgb * tex.rgb;
    let l = fu.to_light.xyz;
    let ndl = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    var spec = 0.0;
    if (ndl > 0.0) {
        spec = pow(max(dot(n, h), 0.0), fu.material.y) * fu.material.x;
    }
    let s = shadow_factor(i.light);
    let hemi = mix(fu.ground.rgb, fu.sky.rgb, 0.5 + 0.5 * n.z);
    let key = fu.key_colour.rgb * s;
    let c = albedo * (hemi + key * ndl) + key * spec;
    return vec4<f32>(c, 1.0);
}

// Multisampled: the id as a float sample (exact below 2^24), resolved later.
@fragment
fn fs_main(i: VOut) -> FOut {
    var o: FOut;
    o.colour = shade(i);
    o.id = f32(du.ids.x);
    return o;
}

struct FOutDirect {
    @location(0) colour: vec4<f32>,
    @location(1) id: u32,
    @location(2) depth_m: f32,
};

// One sample: the final id and the camera z in metres (0 stays where nothing is drawn).
@fragment
fn fs_main_direct(i: VOut) -> FOutDirect {
    var o: FOutDirect;
    o.colour = shade(i);
    o.id = du.ids.x;
    o.depth_m = dot(i.world - fu.camera_pos.xyz, fu.camera_axis.xyz);
    return o;
}

@fragment
fn fs_id(i: VOut) -> @location(0) f32 {
    return f32(du.ids.x);
}

@fragment
fn fs_id_direct(i: VOut) -> @location(0) u32 {
    return du.ids.x;
}

