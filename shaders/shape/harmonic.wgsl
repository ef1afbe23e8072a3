// Harmonic weights (thesis §4.2.1): Jacobi smoothing of F dense weight fields
// (f-th field of voxel i at i*F + f) to convergence. Each material voxel takes the
// mean of its material 6-neighbours (zero-flux at the material border);
// Dirichlet voxels (frame voxels, pins: dirichlet[i] = frame) hold 1 on their
// frame and 0 elsewhere. counter[0] += 1 per workgroup where some value moved by
// more than the tolerance P.f (bitcast in _f0).
// Entry `select`: keeps the P.k largest weights per voxel, renormalised.

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, frames: u32, _p0: u32, _p1: u32,
    h: f32, tol: f32, _f1: f32, _f2: f32,
    // Z-slab of this dispatch (src/gpu/slab.rs): voxels of planes [z0, z1);
    // the multi-slot per-voxel buffers are bound from voxel `base` on.
    base: u32, z0: u32, z1: u32, _q: u32,
}

const NONE: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> dirichlet: array<u32>;
@group(0) @binding(3) var<storage, read> src: array<f32>;
@group(0) @binding(4) var<storage, read_write> dst: array<f32>;
@group(0) @binding(5) var<storage, read_write> counter: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> outw: array<vec2<u32>>;

var<workgroup> wg_changed: atomic<u32>;

@compute @workgroup_size(256)
fn jacobi(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    let i = P.z0 * P.nx * P.ny + gid.x + gid.y * nwg.x * 256u;
    var changed = false;
    if (i < P.z1 * P.nx * P.ny) {
        let F = P.frames;
        let d = dirichlet[i];
        if (!(comp[i] > 0.0)) {
            for (var f = 0u; f < F; f++) { dst[(i - P.base) * F + f] = 0.0; }
        } else if (d != NONE) {
            for (var f = 0u; f < F; f++) { dst[(i - P.base) * F + f] = select(0.0, 1.0, f == d); }
        } else {
            let c = vec3<i32>(i32(i % P.nx), i32((i / P.nx) % P.ny), i32(i / (P.nx * P.ny)));
            let dims = vec3<i32>(i32(P.nx), i32(P.ny), i32(P.nz));
            var nb: array<u32, 6>;
            var cnt = 0u;
            for (var a = 0; a < 6; a++) {
                var o = vec3<i32>(0, 0, 0);
                o[a / 2] = select(-1, 1, (a % 2) == 1);
                let q = c + o;
                if (q.x < 0 || q.y < 0 || q.z < 0 || q.x >= dims.x || q.y >= dims.y || q.z >= dims.z) {
                    continue;
                }
                let j = u32(q.x) + P.nx * (u32(q.y) + P.ny * u32(q.z));
                if (comp[j] > 0.0) { nb[cnt] = j; cnt++; }
            }
            for (var f = 0u; f < F; f++) {
                let old = src[(i - P.base) * F + f];
                var v = old;
                if (cnt > 0u) {
                    var s = 0.0;
                    for (var t = 0u; t < cnt; t++) { s += src[(nb[t] - P.base) * F + f]; }
                    v = s / f32(cnt);
                }
                dst[(i - P.base) * F + f] = v;
                if (abs(v - old) > P.tol) { changed = true; }
            }
        }
    }
    if (changed) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
    }
}

@compute @workgroup_size(256)
fn select_top(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = P.z0 * P.nx * P.ny + gid.x + gid.y * nwg.x * 256u;
    if (i >= P.z1 * P.nx * P.ny) { return; }
    let F = P.frames;
    let k = P.k;
    var bw: array<f32, 8>;
    var bf: array<u32, 8>;
    for (var s = 0u; s < 8u; s++) { bw[s] = 0.0; bf[s] = NONE; }
    if (comp[i] > 0.0) {
        for (var f = 0u; f < F; f++) {
            let v = src[(i - P.base) * F + f];
            if (!(v > 0.0) || (bf[k - 1u] != NONE && v <= bw[k - 1u])) { continue; }
            var pos = k - 1u;
            bw[pos] = v;
            bf[pos] = f;
            loop {
                if (pos == 0u) { break; }
                let q = pos - 1u;
                if (!(bf[q] == NONE || v > bw[q])) { break; }
                bw[pos] = bw[q]; bf[pos] = bf[q];
                bw[q] = v; bf[q] = f;
                pos = q;
            }
        }
    }
    var sum = 0.0;
    for (var s = 0u; s < k; s++) { sum += bw[s]; }
    for (var s = 0u; s < k; s++) {
        if (bf[s] != NONE && sum > 0.0) {
            outw[(i - P.base) * k + s] = vec2<u32>(bf[s], bitcast<u32>(bw[s] / sum));
        } else {
            outw[(i - P.base) * k + s] = vec2<u32>(NONE, 0u);
        }
    }
}
