// One Jacobi pass of the k-nearest eikonal distance |∇d| = c (6-neighbour
// upwind stencil, first or second order = P.order). Each thread owns its voxel:
// for every label seen in its own or its 6 neighbours' lists (from `src`) it
// solves the local upwind quadratic with the neighbours' values of that label and
// keeps the k smallest in `dst`. Slots whose label has bit 31 set are frozen
// sources (exact Euclidean initialisation near the frames).

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, order: u32, _p0: u32, _p1: u32,
    h: f32, _f0: f32, _f1: f32, _f2: f32,
}

const NONE: u32 = 0xffffffffu;
const FROZEN: u32 = 0x80000000u;
const MAXK: u32 = 8u;
const BIG: f32 = 3.0e38;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> counter: array<atomic<u32>>;

var<private> kd: array<f32, 8>;
var<private> kl: array<u32, 8>;
var<workgroup> wg_changed: atomic<u32>;

fn better(d: f32, l: u32, d2: f32, l2: u32) -> bool {
    return d < d2 || (d == d2 && (l & ~FROZEN) < (l2 & ~FROZEN));
}

fn insert(d: f32, l: u32, k: u32) -> bool {
    var pos = k;
    for (var s = 0u; s < k; s++) {
        if (kl[s] != NONE && (kl[s] & ~FROZEN) == l) { pos = s; break; }
    }
    if (pos < k) {
        if ((kl[pos] & FROZEN) != 0u || !better(d, l, kd[pos], kl[pos])) { return false; }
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

// Value of label l at voxel j in src (BIG if absent or empty voxel).
fn value(j: u32, l: u32) -> f32 {
    if (!(comp[j] > 0.0)) { return BIG; }
    for (var s = 0u; s < P.k; s++) {
        let e = src[j * P.k + s];
        if (e.y == NONE) { break; }
        if ((e.y & ~FROZEN) == l) { return bitcast<f32>(e.x); }
    }
    return BIG;
}

fn coord_ok(x: i32, y: i32, z: i32) -> bool {
    return x >= 0 && y >= 0 && z >= 0 && x < i32(P.nx) && y < i32(P.ny) && z < i32(P.nz);
}

fn idx(x: i32, y: i32, z: i32) -> u32 {
    return u32(x) + P.nx * (u32(y) + P.ny * u32(z));
}

// Second order only where the compliance is smooth along the stencil (1%).
fn smooth3(a: f32, b: f32, c: f32) -> bool {
    return max(max(a, b), c) <= 1.01 * min(min(a, b), c);
}

// Upwind update of label l at voxel (x,y,z) with slowness c.
fn solve(x: i32, y: i32, z: i32, c: f32, l: u32) -> f32 {
    var tb: array<f32, 3>;
    var ta: array<f32, 3>;
    var tc: array<f32, 3>;
    let r0 = c * P.h;
    for (var a = 0; a < 3; a++) {
        tb[a] = BIG;
        ta[a] = 1.0;
        tc[a] = c;
        for (var sg = -1; sg <= 1; sg += 2) {
            var o = vec3<i32>(0, 0, 0);
            o[a] = sg;
            let p1 = vec3<i32>(x, y, z) + o;
            if (!coord_ok(p1.x, p1.y, p1.z)) { continue; }
            let a1 = value(idx(p1.x, p1.y, p1.z), l);
            if (a1 >= BIG) { continue; }
            var cb = a1;
            var ca = 1.0;
            if (P.order >= 2u) {
                let p2 = p1 + o;
                if (coord_ok(p2.x, p2.y, p2.z) && smooth3(c, comp[idx(p1.x, p1.y, p1.z)], comp[idx(p2.x, p2.y, p2.z)])) {
                    let a2 = value(idx(p2.x, p2.y, p2.z), l);
                    if (a2 <= a1) {
                        cb = (4.0 * a1 - a2) / 3.0;
                        ca = 1.5;
                    }
                }
            }
            if (cb + r0 / ca < tb[a] + r0 / ta[a]) {
                tb[a] = cb;
                ta[a] = ca;
                tc[a] = comp[idx(p1.x, p1.y, p1.z)];
            }
        }
    }
    // Sort the three terms by b.
    for (var p = 0; p < 2; p++) {
        for (var q = 0; q < 2 - p; q++) {
            if (tb[q] > tb[q + 1]) {
                let t0 = tb[q]; tb[q] = tb[q + 1]; tb[q + 1] = t0;
                let t1 = ta[q]; ta[q] = ta[q + 1]; ta[q + 1] = t1;
                let t2 = tc[q]; tc[q] = tc[q + 1]; tc[q + 1] = t2;
            }
        }
    }
    // Mean slowness of the voxel and its nearest upwind neighbour (trapezoid rule).
    let rhs = 0.5 * (c + tc[0]) * P.h;
    // Solve for t - tb[0] (shifted) to avoid cancellation when t >> rhs.
    let b0 = tb[0];
    if (b0 >= BIG) { return BIG; }
    var t = BIG;
    var sa = 0.0;
    var sb = 0.0;
    var sc = 0.0;
    for (var m = 0; m < 3; m++) {
        if (tb[m] >= BIG) { break; }
        let bm = tb[m] - b0;
        if (bm >= t) { break; }
        let w = ta[m] * ta[m];
        let a2 = sa + w;
        let b2 = sb + w * bm;
        let c2 = sc + w * bm * bm;
        let disc = b2 * b2 - a2 * (c2 - rhs * rhs);
        if (disc < 0.0) { break; }
        t = (b2 + sqrt(disc)) / a2;
        sa = a2;
        sb = b2;
        sc = c2;
    }
    t = b0 + t;
    return t;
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
            // Candidate labels: the 6 neighbours' lists (own labels are in them
            // whenever they can improve).
            for (var nb = 0; nb < 6; nb++) {
                var o = vec3<i32>(0, 0, 0);
                o[nb / 2] = select(-1, 1, (nb % 2) == 1);
                let q = vec3<i32>(x, y, z) + o;
                if (!coord_ok(q.x, q.y, q.z)) { continue; }
                let j = idx(q.x, q.y, q.z);
                if (!(comp[j] > 0.0)) { continue; }
                for (var s = 0u; s < k; s++) {
                    let e = src[j * k + s];
                    if (e.y == NONE) { break; }
                    let l = e.y & ~FROZEN;
                    // Skip labels already tried from an earlier neighbour.
                    var seen = false;
                    for (var pb = 0; pb < nb; pb++) {
                        var o2 = vec3<i32>(0, 0, 0);
                        o2[pb / 2] = select(-1, 1, (pb % 2) == 1);
                        let q2 = vec3<i32>(x, y, z) + o2;
                        if (coord_ok(q2.x, q2.y, q2.z) && value(idx(q2.x, q2.y, q2.z), l) < BIG) {
                            seen = true;
                            break;
                        }
                    }
                    if (seen) { continue; }
                    let t = solve(x, y, z, ci, l);
                    if (t < BIG && insert(t, l, k)) { changed = true; }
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
