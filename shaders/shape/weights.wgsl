// Voronoi kernel evaluation, normalisation (with pins) and weight gradients.
// Entry `kernel`: per slot of f0, bracket the voxel between isosurfaces of its
//   label after P.order (= subdivisions) levels and interpolate the kernel value.
// Entry `normalize`: weights = kernel / sum over the voxel's slots; pinned voxels
//   (pins[i] != NONE) get weight 1 on their pin frame.
// Entry `gradient`: central differences of each slot's frame weight (one-sided
//   at material borders).

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, order: u32, a: u32, b: u32,
    h: f32, _f0: f32, _f1: f32, _f2: f32,
    // Z-slab of this dispatch (src/gpu/slab.rs): voxels of planes [z0, z1);
    // the multi-slot per-voxel buffers are bound from voxel `base` on.
    base: u32, z0: u32, z1: u32, _q: u32,
}

const NONE: u32 = 0xffffffffu;
const FROZEN: u32 = 0x80000000u;
const BIG: f32 = 3.0e38;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> f0: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> lv1: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read> lv2: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read> lv3: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read> lv4: array<vec2<u32>>;
@group(0) @binding(6) var<storage, read_write> kern: array<f32>;
@group(0) @binding(7) var<storage, read> pins: array<u32>;
// (frame, bitcast weight) per slot.
@group(0) @binding(8) var<storage, read_write> weights: array<vec2<u32>>;
@group(0) @binding(9) var<storage, read_write> grad: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> comp: array<f32>;

fn lab(e: vec2<u32>) -> u32 {
    if (e.y == NONE) { return NONE; }
    return e.y & ~FROZEN;
}

fn level_of(lv: u32, i: u32, f: u32) -> f32 {
    for (var s = 0u; s < P.k; s++) {
        var e: vec2<u32>;
        switch lv {
            case 1u: { e = lv1[(i - P.base) * P.k + s]; }
            case 2u: { e = lv2[(i - P.base) * P.k + s]; }
            case 3u: { e = lv3[(i - P.base) * P.k + s]; }
            default: { e = lv4[(i - P.base) * P.k + s]; }
        }
        if (e.y == NONE) { break; }
        if (lab(e) == f) { return bitcast<f32>(e.x); }
    }
    return BIG;
}

fn interpolate(lo: f32, dlo: f32, hi: f32, dhi: f32) -> f32 {
    let flo = dlo < BIG;
    let fhi = dhi < BIG;
    if (!flo && fhi) { return hi; }
    if (!fhi) { return lo; }
    let s = dlo + dhi;
    if (s > 0.0) { return (hi * dlo + lo * dhi) / s; }
    return 0.5 * (lo + hi);
}

fn item(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return P.z0 * P.nx * P.ny + gid.x + gid.y * nwg.x * 256u;
}

@compute @workgroup_size(256)
fn kernel(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = item(gid, nwg);
    if (i >= P.z1 * P.nx * P.ny) { return; }
    let k = P.k;
    for (var s = 0u; s < k; s++) {
        let e = f0[(i - P.base) * k + s];
        let f = lab(e);
        if (f == NONE) { kern[(i - P.base) * k + s] = 0.0; continue; }
        let df = bitcast<f32>(e.x);
        var dg = BIG;
        for (var t = 0u; t < k; t++) {
            let g = f0[(i - P.base) * k + t];
            if (g.y == NONE) { break; }
            if (lab(g) != f) { dg = bitcast<f32>(g.x); break; }
        }
        var lo = 0.0;
        var hi = 1.0;
        var dlo = dg;
        var dhi = df;
        var above = 1.0;
        var dab = df;
        for (var lv = 1u; lv <= P.order; lv++) {
            let mid = 0.5 * (lo + hi);
            let dm = level_of(lv, i, f);
            if (dhi < dlo) { lo = mid; dlo = dm; } else { above = hi; dab = dhi; hi = mid; dhi = dm; }
        }
        var v = 0.0;
        if (P.order > 0u && lo == 0.0) {
            // Below the lowest positive isosurface: extrapolate from the two lowest.
            let gap = dab - dhi;
            if (dhi >= BIG) {
                v = 0.0;
            } else if (!(gap > 0.0) || dab >= BIG) {
                v = select(0.0, hi, dhi == 0.0);
            } else {
                v = hi - (above - hi) * dhi / gap;
            }
        } else {
            v = interpolate(lo, dlo, hi, dhi);
        }
        kern[(i - P.base) * k + s] = clamp(v, 0.0, 1.0);
    }
}

@compute @workgroup_size(256)
fn normalize(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = item(gid, nwg);
    if (i >= P.z1 * P.nx * P.ny) { return; }
    let k = P.k;
    for (var s = 0u; s < k; s++) { weights[(i - P.base) * k + s] = vec2<u32>(NONE, 0u); }
    if (pins[i] != NONE) {
        weights[(i - P.base) * k] = vec2<u32>(pins[i], bitcast<u32>(1.0));
        return;
    }
    var sum = 0.0;
    for (var s = 0u; s < k; s++) { sum += kern[(i - P.base) * k + s]; }
    if (!(sum > 0.0)) { return; }
    var t = 0u;
    for (var s = 0u; s < k; s++) {
        let v = kern[(i - P.base) * k + s];
        let f = lab(f0[(i - P.base) * k + s]);
        if (f != NONE && v > 0.0) {
            weights[(i - P.base) * k + t] = vec2<u32>(f, bitcast<u32>(v / sum));
            t++;
        }
    }
}

fn weight_of(j: u32, f: u32) -> f32 {
    for (var s = 0u; s < P.k; s++) {
        let e = weights[(j - P.base) * P.k + s];
        if (e.x == f) { return bitcast<f32>(e.y); }
    }
    return 0.0;
}

@compute @workgroup_size(256)
fn gradient(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = item(gid, nwg);
    if (i >= P.z1 * P.nx * P.ny) { return; }
    let k = P.k;
    let c = vec3<i32>(i32(i % P.nx), i32((i / P.nx) % P.ny), i32(i / (P.nx * P.ny)));
    let dims = vec3<i32>(i32(P.nx), i32(P.ny), i32(P.nz));
    for (var s = 0u; s < k; s++) {
        let e = weights[(i - P.base) * k + s];
        var g = vec4<f32>(0.0);
        if (e.x != NONE && comp[i] > 0.0) {
            let wi = bitcast<f32>(e.y);
            for (var a = 0; a < 3; a++) {
                var o = vec3<i32>(0, 0, 0);
                o[a] = 1;
                let p = c + o;
                let m = c - o;
                var hp = false;
                var hm = false;
                var wp = 0.0;
                var wm = 0.0;
                if (p[a] < dims[a]) {
                    let j = u32(p.x) + P.nx * (u32(p.y) + P.ny * u32(p.z));
                    if (comp[j] > 0.0) { hp = true; wp = weight_of(j, e.x); }
                }
                if (m[a] >= 0) {
                    let j = u32(m.x) + P.nx * (u32(m.y) + P.ny * u32(m.z));
                    if (comp[j] > 0.0) { hm = true; wm = weight_of(j, e.x); }
                }
                var d = 0.0;
                if (hp && hm) { d = (wp - wm) / (2.0 * P.h); }
                else if (hp) { d = (wp - wi) / P.h; }
                else if (hm) { d = (wi - wm) / P.h; }
                g[a] = d;
            }
        }
        grad[(i - P.base) * k + s] = g;
    }
}
