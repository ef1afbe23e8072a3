// One Jacobi Bellman-Ford pass of the k-nearest compliance distance on the
// 26-neighbour graph (gather: each thread owns its voxel and reads the 26
// neighbours' lists from `src`, writes its merged list to `dst`).
// State per slot: (bitcast dist, label); label NONE = unused slot.
// `counter[0]` gets +1 per workgroup that changed something (host clears it
// before the pass it wants to check).

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, order: u32, _p0: u32, _p1: u32,
    h: f32, _f0: f32, _f1: f32, _f2: f32,
}

const NONE: u32 = 0xffffffffu;
const MAXK: u32 = 8u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> counter: array<atomic<u32>>;

var<private> kd: array<f32, 8>;
var<private> kl: array<u32, 8>;
var<workgroup> wg_changed: atomic<u32>;

fn better(d: f32, l: u32, d2: f32, l2: u32) -> bool {
    return d < d2 || (d == d2 && l < l2);
}

// Inserts (d, l) keeping the list sorted with distinct labels; true if it changed.
fn insert(d: f32, l: u32, k: u32) -> bool {
    var pos = k;
    for (var s = 0u; s < k; s++) {
        if (kl[s] == l) { pos = s; break; }
    }
    if (pos < k) {
        if (!better(d, l, kd[pos], kl[pos])) { return false; }
    } else {
        if (kl[k - 1u] != NONE && !better(d, l, kd[k - 1u], kl[k - 1u])) { return false; }
        pos = k - 1u;
    }
    kd[pos] = d;
    kl[pos] = l;
    loop {
        if (pos == 0u) { break; }
        let q = pos - 1u;
        if (!(kl[q] == NONE || better(d, l, kd[q], kl[q]))) { break; }
        kd[pos] = kd[q];
        kl[pos] = kl[q];
        kd[q] = d;
        kl[q] = l;
        pos = q;
    }
    return true;
}

@compute @workgroup_size(256)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    let i = gid.x + gid.y * nwg.x * 256u;
    var changed = false;
    if (i < P.n) {
        let k = P.k;
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) {
                let e = src[i * k + s];
                kd[s] = bitcast<f32>(e.x);
                kl[s] = e.y;
            }
        }
        let ci = comp[i];
        if (ci > 0.0) {
            let x = i32(i % P.nx);
            let y = i32((i / P.nx) % P.ny);
            let z = i32(i / (P.nx * P.ny));
            for (var dz = -1; dz <= 1; dz++) {
                for (var dy = -1; dy <= 1; dy++) {
                    for (var dx = -1; dx <= 1; dx++) {
                        let m = abs(dx) + abs(dy) + abs(dz);
                        let xx = x + dx;
                        let yy = y + dy;
                        let zz = z + dz;
                        if (m == 0 || xx < 0 || yy < 0 || zz < 0 || xx >= i32(P.nx)
                            || yy >= i32(P.ny) || zz >= i32(P.nz)) {
                            continue;
                        }
                        let j = u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz));
                        let cj = comp[j];
                        if (!(cj > 0.0)) { continue; }
                        var len = 1.0;
                        if (m == 2) { len = 1.4142135623730951; }
                        if (m == 3) { len = 1.7320508075688772; }
                        let w = P.h * len * (0.5 * (ci + cj));
                        for (var s = 0u; s < k; s++) {
                            let e = src[j * k + s];
                            if (e.y == NONE) { break; }
                            if (insert(bitcast<f32>(e.x) + w, e.y, k)) { changed = true; }
                        }
                    }
                }
            }
        }
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) {
                dst[i * k + s] = vec2<u32>(bitcast<u32>(kd[s]), kl[s]);
            }
        }
    }
    if (changed) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
    }
}
