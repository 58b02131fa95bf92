// handme renderer: the id/depth resolve pass.

// ---- resolve: the multisampled id and depth into single-sample targets ----

// The renderer resolves only 4x targets (one sample writes ids and depth directly).
const SAMPLES: i32 = 4;

struct ResolveU {
    near_far: vec4<f32>,   // x: near (m), y: far (m)
};

@group(0) @binding(0) var id_ms: texture_multisampled_2d<f32>;
@group(0) @binding(1) var depth_ms: texture_depth_multisampled_2d;
@group(0) @binding(2) var<uniform> ru: ResolveU;

@vertex
fn vs_fullscreen(@builtin(vertex_index) k: u32) -> @builtin(position) vec4<f32> {
    let x = f32((k << 1u) & 2u);
    let y = f32(k & 2u);
    return vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
}

struct ROut {
    @location(0) id: u32,
    @location(1) depth_m: f32,
};

// Ids: the id covering most of the samples (ties go to the nearer surface), so a pixel
// belongs to an object when about its centre does. Depth: the mean depth-buffer value of the
// samples with that id (depth-buffer values are affine in screen space, so on a plane the mean
// of the symmetric samples is the value at the pixel centre), then made metric.
@fragment
fn fs_resolve(@builtin(position) p: vec4<f32>) -> ROut {
    let c = vec2<i32>(p.xy);
    var ids: array<u32, SAMPLES>;
    var ds: array<f32, SAMPLES>;
    for (var s = 0; s < SAMPLES; s++) {
        ids[s] = u32(textureLoad(id_ms, c, s).r + 0.5);
        ds[s] = textureLoad(depth_ms, c, s);
    }
    var best = 0;
    var best_n = 0;
    for (var s = 0; s < SAMPLES; s++) {
        var n = 0;
        for (var t = 0; t < SAMPLES; t++) {
            if (ids[t] == ids[s]) {
                n++;
            }
        }
        if (n > best_n || (n == best_n && ds[s] < ds[best])) {
            best = s;
            best_n = n;
        }
    }
    let id = ids[best];
    var d = 0.0;
    for (var s = 0; s < SAMPLES; s++) {
        if (ids[s] == id) {
            d += ds[s];
        }
    }
    d = d / f32(best_n);
    let near = ru.near_far.x;
    let far = ru.near_far.y;
    var o: ROut;
    o.id = id;
    if (id == 0u || d >= 1.0) {
        o.depth_m = 0.0;
    } else {
        o.depth_m = near * far / (far - d * (far - near));
    }
    return o;
}
