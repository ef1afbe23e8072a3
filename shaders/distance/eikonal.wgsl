// Per-label eikonal distance |∇d| = c on fixed label supports (6-neighbour
// upwind stencil, first or second order = P.order); the rule and why it is
// well-defined are in src/distance/fmm.rs. State per slot: (bitcast value,
// label), label NONE = no slot, bit 31 of the label = frozen source; a value
// >= BIG is unknown.
// Entry `main`: one Jacobi pass T = U(T) (replace): every non-frozen slot of
//   voxel i recomputes its label's value from its 6 (order 2: 12) axis
//   neighbours' values of the same label in `src`, writes `dst`. `counter[0]`
//   gets +1 per workgroup where a value changed. Only voxels near a change of
//   the previous pass recompute (`flag_prev`).
// Entry `support`: initial state from a support field (`src`, labels only) and
//   a source state (`seeds`, same slot count): slot label kept, value = the
//   source's (frozen) when the source state holds that label, else unknown.
// Entry `truncate`: slots sorted by (value, label), unknown dropped, the first
//   P.a of the P.k slots written to `dst` (P.a slots per voxel).

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, order: u32, a: u32, _p1: u32,
    h: f32, _f0: f32, _f1: f32, _f2: f32,
    // Z-slab of this dispatch (src/gpu/slab.rs): voxels of planes [z0, z1);
    // src, dst and seeds are bound from voxel `base` on (2 halo planes: the
    // second-order stencil). comp and the flags are whole.
    base: u32, z0: u32, z1: u32, _q: u32,
}

const NONE: u32 = 0xffffffffu;
const FROZEN: u32 = 0x80000000u;
const MAXK: u32 = 8u;
const BIG: f32 = 3.0e38;
const SETTLED: f32 = 1e-6;
const RAMP: f32 = 0.25;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> counter: array<atomic<u32>>;
// Voxels changed in the previous pass / in this one (host clears `flag_cur`).
@group(0) @binding(5) var<storage, read> flag_prev: array<u32>;
@group(0) @binding(6) var<storage, read_write> flag_cur: array<u32>;
@group(0) @binding(7) var<storage, read> seeds: array<vec2<u32>>;

var<workgroup> wg_changed: atomic<u32>;
var<private> kd: array<f32, 8>;
var<private> kl: array<u32, 8>;

fn lab(l: u32) -> u32 {
    if (l == NONE) { return NONE; }
    return l & ~FROZEN;
}

// Value of label l at voxel j in src (BIG if absent or empty voxel).
fn value(j: u32, l: u32) -> f32 {
    if (!(comp[j] > 0.0)) { return BIG; }
    for (var s = 0u; s < P.k; s++) {
        let e = src[(j - P.base) * P.k + s];
        if (lab(e.y) == l) { return bitcast<f32>(e.x); }
    }
    return BIG;
}

fn coord_ok(p: vec3<i32>) -> bool {
    return p.x >= 0 && p.y >= 0 && p.z >= 0 && p.x < i32(P.nx) && p.y < i32(P.ny) && p.z < i32(P.nz);
}

fn idx(p: vec3<i32>) -> u32 {
    return u32(p.x) + P.nx * (u32(p.y) + P.ny * u32(p.z));
}

// Second order only where the compliance is smooth along the stencil (1%).
fn smooth3(a: f32, b: f32, c: f32) -> bool {
    return max(max(a, b), c) <= 1.01 * min(min(a, b), c);
}

// Solves sum w²(T − b)² = rhs² over the sorted terms (shifted by b0);
// returns T − b0. Discriminant by Lagrange's identity (no cancellation when
// the weights differ by 1e6, see fmm.rs).
fn solve_sorted(tb: array<f32, 3>, tw: array<f32, 3>, rhs: f32) -> f32 {
    let b0 = tb[0];
    var t = BIG;
    var sa = 0.0;
    var sb = 0.0;
    var ss = 0.0;
    for (var q = 0; q < 3; q++) {
        if (tb[q] >= BIG) { break; }
        let bm = tb[q] - b0;
        if (bm >= t) { break; }
        let w = tw[q] * tw[q];
        var pair = 0.0;
        for (var r = 0; r < q; r++) {
            let d = bm - (tb[r] - b0);
            pair += tw[r] * tw[r] * d * d;
        }
        let a2 = sa + w;
        let b2 = sb + w * bm;
        let s2 = ss + w * pair;
        let disc = a2 * rhs * rhs - s2;
        if (disc < 0.0) { break; }
        t = (b2 + sqrt(disc)) / a2;
        sa = a2;
        sb = b2;
        ss = s2;
    }
    return t;
}

var<private> cb: array<f32, 6>;
var<private> cw: array<f32, 6>;
var<private> cn: array<u32, 3>;

// Adds candidate (b, w) to axis a unless dominated (fmm::add_candidate).
fn add_candidate(a: u32, b: f32, w: f32) {
    let s = 2u * a;
    if (cn[a] == 1u) {
        if (cb[s] <= b && cw[s] >= w) { return; }
        if (b <= cb[s] && w >= cw[s]) { cb[s] = b; cw[s] = w; return; }
    }
    cb[s + cn[a]] = b;
    cw[s + cn[a]] = w;
    cn[a] += 1u;
}

// Upwind update of label l at voxel p with compliance c (fmm::update in f32).
fn solve(p: vec3<i32>, c: f32, l: u32) -> f32 {
    for (var a = 0u; a < 3u; a++) {
        cn[a] = 0u;
        cb[2u * a] = BIG;
        cw[2u * a] = 0.0;
        for (var sg = -1; sg <= 1; sg += 2) {
            var o = vec3<i32>(0, 0, 0);
            o[a] = sg;
            let p1 = p + o;
            if (!coord_ok(p1)) { continue; }
            let j = idx(p1);
            let a1 = value(j, l);
            if (a1 >= BIG) { continue; }
            var b = a1;
            var al = 1.0;
            let cbar = 0.5 * (c + comp[j]);
            if (P.order >= 2u) {
                let p2 = p1 + o;
                if (coord_ok(p2) && smooth3(c, comp[j], comp[idx(p2)])) {
                    let a2 = value(idx(p2), l);
                    if (a2 < BIG) {
                        // Second order ramped in over a1 - a2 in [0, RAMP c̄ h] (fmm::RAMP).
                        let th = clamp((a1 - a2) / (RAMP * cbar * P.h), 0.0, 1.0);
                        if (th > 0.0) {
                            al = 1.0 + 0.5 * th;
                            b = ((1.0 + th) * a1 - 0.5 * th * a2) / al;
                        }
                    }
                }
            }
            add_candidate(a, b, al / cbar);
        }
    }
    var best = BIG;
    for (var i0 = 0u; i0 < max(cn[0], 1u); i0++) {
        for (var i1 = 0u; i1 < max(cn[1], 1u); i1++) {
            for (var i2 = 0u; i2 < max(cn[2], 1u); i2++) {
                var tb = array<f32, 3>(cb[i0], cb[2u + i1], cb[4u + i2]);
                var tw = array<f32, 3>(cw[i0], cw[2u + i1], cw[4u + i2]);
                // Sort the three terms by b (stable).
                for (var q = 0; q < 2; q++) {
                    for (var r = 0; r < 2 - q; r++) {
                        if (tb[r] > tb[r + 1]) {
                            let t0 = tb[r]; tb[r] = tb[r + 1]; tb[r + 1] = t0;
                            let t1 = tw[r]; tw[r] = tw[r + 1]; tw[r + 1] = t1;
                        }
                    }
                }
                if (tb[0] < BIG) {
                    best = min(best, tb[0] + solve_sorted(tb, tw, P.h));
                }
            }
        }
    }
    return best;
}

fn item(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return P.z0 * P.nx * P.ny + gid.x + gid.y * nwg.x * 256u;
}

// One past the slab's last voxel.
fn last() -> u32 {
    return P.z1 * P.nx * P.ny;
}

@compute @workgroup_size(256)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    let i = item(gid, nwg);
    var changed = false;
    // Active voxels: U(T) at i reads T on the axis neighbours up to `order`
    // away; if none of them nor i changed in the previous pass, U gives what
    // it gave then, which both ping-pong buffers hold: skip.
    var act = false;
    var p = vec3<i32>(0, 0, 0);
    if (i < last()) {
        p = vec3<i32>(i32(i % P.nx), i32((i / P.nx) % P.ny), i32(i / (P.nx * P.ny)));
        act = flag_prev[i] != 0u;
        let reach = i32(max(P.order, 1u));
        for (var a = 0u; a < 3u; a++) {
            for (var r = -reach; r <= reach; r++) {
                var o = vec3<i32>(0, 0, 0);
                o[a] = r;
                let q = p + o;
                if (r != 0 && coord_ok(q) && flag_prev[idx(q)] != 0u) { act = true; }
            }
        }
    }
    if (act) {
        let k = P.k;
        let ci = comp[i];
        for (var s = 0u; s < k; s++) {
            var e = src[(i - P.base) * k + s];
            if (e.y != NONE && (e.y & FROZEN) == 0u && ci > 0.0) {
                let t = min(solve(p, ci, e.y), BIG);
                let old = bitcast<f32>(e.x);
                // Decreases always, increases only beyond rounding (SETTLED in
                // eikonal.rs: rounding-level increases sustain limit cycles in f32).
                if (t < old || t - old > SETTLED * old) {
                    changed = true;
                    e.x = bitcast<u32>(t);
                }
            }
            dst[(i - P.base) * k + s] = e;
        }
        if (changed) { flag_cur[i] = 1u; }
    }
    if (changed) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
    }
}

@compute @workgroup_size(256)
fn support(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = item(gid, nwg);
    if (i >= last()) { return; }
    let k = P.k;
    for (var s = 0u; s < k; s++) {
        let l = lab(src[(i - P.base) * k + s].y);
        var e = vec2<u32>(bitcast<u32>(BIG), l);
        if (l != NONE) {
            for (var t = 0u; t < k; t++) {
                let q = seeds[(i - P.base) * k + t];
                if (lab(q.y) == l) {
                    e = vec2<u32>(q.x, l | FROZEN);
                    break;
                }
            }
        }
        dst[(i - P.base) * k + s] = e;
    }
}

fn better(d: f32, l: u32, d2: f32, l2: u32) -> bool {
    return d < d2 || (d == d2 && l < l2);
}

@compute @workgroup_size(256)
fn truncate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = item(gid, nwg);
    if (i >= last()) { return; }
    let k = P.k;
    var m = 0u;
    for (var s = 0u; s < MAXK; s++) {
        if (s >= k) { break; }
        let e = src[(i - P.base) * k + s];
        let d = bitcast<f32>(e.x);
        let l = lab(e.y);
        if (l == NONE || !(d < BIG)) { continue; }
        // Insertion sort into kd/kl[0..m].
        var pos = m;
        kd[pos] = d;
        kl[pos] = l;
        loop {
            if (pos == 0u) { break; }
            let q = pos - 1u;
            if (!better(d, l, kd[q], kl[q])) { break; }
            kd[pos] = kd[q];
            kl[pos] = kl[q];
            kd[q] = d;
            kl[q] = l;
            pos = q;
        }
        m++;
    }
    for (var s = 0u; s < MAXK; s++) {
        if (s >= P.a) { break; }
        if (s < m) {
            dst[(i - P.base) * P.a + s] = vec2<u32>(bitcast<u32>(kd[s]), kl[s]);
        } else {
            dst[(i - P.base) * P.a + s] = vec2<u32>(bitcast<u32>(3.4028235e38), NONE);
        }
    }
}
