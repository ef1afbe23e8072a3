// Seeds of the next isosurface level of the Voronoi kernels (thesis fig. 4.7).
// For each slot (label f) of the frame field f0 at voxel i: bracket the voxel
// between two known isosurfaces of f after P.order (= levels done) refinements,
// delta = d_hi - d_lo; if delta changes sign towards a 26-neighbour slot with the
// same label and bracket, the slot seeds the new level with |delta|/2.
// Output: a sorted k-slot state (label NONE = no seed), FROZEN bit if P.a != 0.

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
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> f0: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read> lv1: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read> lv2: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read> lv3: array<vec2<u32>>;
@group(0) @binding(6) var<storage, read_write> out: array<vec2<u32>>;

var<private> kd: array<f32, 8>;
var<private> kl: array<u32, 8>;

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
            default: { e = lv3[(i - P.base) * P.k + s]; }
        }
        if (e.y == NONE) { break; }
        if (lab(e) == f) { return bitcast<f32>(e.x); }
    }
    return BIG;
}

// (delta, bracket id) of slot s at voxel i; delta = BIG if undefined.
fn bracket(i: u32, s: u32) -> vec2<f32> {
    let e = f0[(i - P.base) * P.k + s];
    let f = lab(e);
    let df = bitcast<f32>(e.x);
    var dg = BIG;
    for (var t = 0u; t < P.k; t++) {
        let g = f0[(i - P.base) * P.k + t];
        if (g.y == NONE) { break; }
        if (lab(g) != f) { dg = bitcast<f32>(g.x); break; }
    }
    var dlo = dg;
    var dhi = df;
    var id = 1u;
    for (var lv = 1u; lv <= P.order; lv++) {
        let dm = level_of(lv, i, f);
        if (dhi < dlo) { dlo = dm; id = 2u * id + 1u; } else { dhi = dm; id = 2u * id; }
    }
    if (dlo >= BIG || dhi >= BIG) { return vec2<f32>(BIG, f32(id)); }
    return vec2<f32>(dhi - dlo, f32(id));
}

fn better(d: f32, l: u32, d2: f32, l2: u32) -> bool {
    return d < d2 || (d == d2 && l < l2);
}

fn insert(d: f32, l: u32, k: u32) {
    var pos = k - 1u;
    if (kl[pos] != NONE && !better(d, l, kd[pos], kl[pos])) { return; }
    kd[pos] = d;
    kl[pos] = l;
    loop {
        if (pos == 0u) { break; }
        let q = pos - 1u;
        if (!(kl[q] == NONE || better(d, l, kd[q], kl[q]))) { break; }
        kd[pos] = kd[q]; kl[pos] = kl[q];
        kd[q] = d; kl[q] = l;
        pos = q;
    }
}

@compute @workgroup_size(256)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = P.z0 * P.nx * P.ny + gid.x + gid.y * nwg.x * 256u;
    if (i >= P.z1 * P.nx * P.ny) { return; }
    let k = P.k;
    for (var s = 0u; s < 8u; s++) { kd[s] = BIG; kl[s] = NONE; }
    if (comp[i] > 0.0) {
        let x = i32(i % P.nx);
        let y = i32((i / P.nx) % P.ny);
        let z = i32(i / (P.nx * P.ny));
        for (var s = 0u; s < k; s++) {
            let f = lab(f0[(i - P.base) * k + s]);
            if (f == NONE) { break; }
            let bi = bracket(i, s);
            if (bi.x >= BIG) { continue; }
            var hit = false;
            for (var dz = -1; dz <= 1; dz++) {
                for (var dy = -1; dy <= 1; dy++) {
                    for (var dx = -1; dx <= 1; dx++) {
                        let xx = x + dx; let yy = y + dy; let zz = z + dz;
                        if ((dx == 0 && dy == 0 && dz == 0) || xx < 0 || yy < 0 || zz < 0
                            || xx >= i32(P.nx) || yy >= i32(P.ny) || zz >= i32(P.nz) || hit) {
                            continue;
                        }
                        let j = u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz));
                        if (!(comp[j] > 0.0)) { continue; }
                        for (var t = 0u; t < k; t++) {
                            let g = lab(f0[(j - P.base) * k + t]);
                            if (g == NONE) { break; }
                            if (g != f) { continue; }
                            let bj = bracket(j, t);
                            if (bj.x < BIG && bj.y == bi.y && ((bi.x < 0.0) != (bj.x < 0.0))) {
                                hit = true;
                            }
                        }
                    }
                }
            }
            if (hit) { insert(0.5 * abs(bi.x), f, k); }
        }
    }
    var flag = 0u;
    if (P.a != 0u) { flag = FROZEN; }
    for (var s = 0u; s < 8u; s++) {
        if (s < k) {
            var l = kl[s];
            var d = kd[s];
            if (l != NONE) { l = l | flag; } else { d = 3.4028234e38; }
            out[(i - P.base) * k + s] = vec2<u32>(bitcast<u32>(d), l);
        }
    }
}
