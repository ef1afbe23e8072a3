// Offscreen mesh render (host: src/render/mesh.rs): orthographic MVP, per-vertex
// colour, two-sided Lambert with a headlight plus ambient.

struct Uniforms {
    mvp: mat4x4<f32>,
    light: vec4<f32>, // direction towards the light (world), ambient in w
}

@group(0) @binding(0) var<uniform> U: Uniforms;

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) nrm: vec3<f32>,
    @location(1) col: vec3<f32>,
}

@vertex
fn vs(@location(0) pos: vec3<f32>, @location(1) nrm: vec3<f32>, @location(2) col: vec3<f32>) -> VOut {
    var o: VOut;
    o.clip = U.mvp * vec4<f32>(pos, 1.0);
    o.nrm = nrm;
    o.col = col;
    return o;
}

@fragment
fn fs(v: VOut) -> @location(0) vec4<f32> {
    let l = length(v.nrm);
    var d = 1.0;
    if (l > 0.0) {
        d = abs(dot(v.nrm / l, U.light.xyz));
    }
    let k = U.light.w + (1.0 - U.light.w) * d;
    return vec4<f32>(v.col * k, 1.0);
}
