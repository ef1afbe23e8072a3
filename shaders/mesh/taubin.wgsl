// One Taubin umbrella step (host: src/mesh/smooth.rs): x' = x + f (mean(nbrs) - x),
// gather over a CSR adjacency, one thread per vertex. offsets[v] carries the
// "fixed" flag in its top bit.

struct Params {
    n: u32,
    factor: f32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> offsets: array<u32>;
@group(0) @binding(2) var<storage, read> nbrs: array<u32>;
@group(0) @binding(3) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> dst: array<vec4<f32>>;

@compute @workgroup_size(256)
fn step(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = gid.x + gid.y * nwg.x * 256u;
    if (v >= P.n) { return; }
    let o0 = offsets[v];
    let a = o0 & 0x7fffffffu;
    let b = offsets[v + 1u] & 0x7fffffffu;
    let x = src[v].xyz;
    if ((o0 >> 31u) == 1u || a == b) {
        dst[v] = vec4<f32>(x, 0.0);
        return;
    }
    var s = vec3<f32>(0.0);
    for (var k = a; k < b; k++) {
        s += src[nbrs[k]].xyz;
    }
    let inv = 1.0 / f32(b - a);
    dst[v] = vec4<f32>(x + P.factor * (s * inv - x), 0.0);
}
