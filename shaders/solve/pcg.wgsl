// Preconditioned conjugate gradient, GPU side. Every scalar (rho, alpha, beta,
// residuals, iteration count, converged flag) lives in the storage buffer S, so
// an iteration is a fixed sequence of dispatches with no readback.
//
// Per iteration: [operator q = A p] -> pq_partial -> finalize_alpha -> update
// (x += a p, r -= a q, z = M^-1 r, partials of r.z and r.r) -> finalize_beta ->
// update_p (p = z + b p). Dot products are two-stage workgroup reductions: one
// partial per workgroup (one thread per preconditioner block), then one
// workgroup folds the partials. Once converged, alpha = beta = 0 and the
// iteration counter stops, so surplus iterations are harmless.

struct Params {
    n: u32,        // unknowns
    nb: u32,       // blocks (n / bs)
    bs: u32,       // block size
    ngroups: u32,  // partials written by each partial pass
    tol2: f32,     // relative tolerance squared
    max_it: f32,   // iteration cap (counter stops there)
    _p0: u32,
    _p1: u32,
}

// Scalar slots in S.
const RHO: u32 = 0u;
const ALPHA: u32 = 1u;
const BETA: u32 = 2u;
const RR: u32 = 3u;
const BB: u32 = 4u;
const ITER: u32 = 5u;
const CONV: u32 = 6u;
const PQ: u32 = 7u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> S: array<f32>;
@group(0) @binding(2) var<storage, read_write> part: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;
@group(0) @binding(4) var<storage, read_write> r: array<f32>;
@group(0) @binding(5) var<storage, read_write> z: array<f32>;
@group(0) @binding(6) var<storage, read_write> p: array<f32>;
@group(0) @binding(7) var<storage, read_write> q: array<f32>;
@group(0) @binding(8) var<storage, read> minv: array<f32>;
@group(0) @binding(9) var<storage, read> bvec: array<f32>;

const WG: u32 = 256u;
var<workgroup> sh: array<vec4<f32>, 256>;

fn group_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

// Tree-reduces sh[] and lets thread 0 write the group's partial.
fn reduce_store(li: u32, g: u32) {
    workgroupBarrier();
    var s = WG / 2u;
    loop {
        if (s == 0u) { break; }
        if (li < s) { sh[li] = sh[li] + sh[li + s]; }
        workgroupBarrier();
        s = s / 2u;
    }
    if (li == 0u) { part[g] = sh[0]; }
}

// z_blk = Minv_blk r_blk for block k (r already final for this block).
fn precondition(k: u32) -> vec2<f32> {
    let bs = P.bs;
    var rz = 0.0;
    var rr = 0.0;
    for (var i = 0u; i < bs; i = i + 1u) {
        var s = 0.0;
        for (var j = 0u; j < bs; j = j + 1u) {
            s = s + minv[(k * bs + i) * bs + j] * r[k * bs + j];
        }
        z[k * bs + i] = s;
        let ri = r[k * bs + i];
        rz = rz + ri * s;
        rr = rr + ri * ri;
    }
    return vec2<f32>(rz, rr);
}

// r = b - q (q = A x0), z = M^-1 r; partials (r.z, r.r, b.b).
@compute @workgroup_size(256)
fn init(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = group_index(wid, nwg);
    if (g >= P.ngroups) { return; }
    let k = g * WG + li;
    var acc = vec4<f32>(0.0);
    if (k < P.nb) {
        var bb = 0.0;
        for (var i = 0u; i < P.bs; i = i + 1u) {
            let e = k * P.bs + i;
            let bi = bvec[e];
            r[e] = bi - q[e];
            bb = bb + bi * bi;
        }
        let d = precondition(k);
        acc = vec4<f32>(d.x, d.y, bb, 0.0);
    }
    sh[li] = acc;
    reduce_store(li, g);
}

// Partials of p.q.
@compute @workgroup_size(256)
fn pq_partial(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>,
              @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = group_index(wid, nwg);
    if (g >= P.ngroups) { return; }
    let k = g * WG + li;
    var acc = vec4<f32>(0.0);
    if (k < P.nb) {
        var s = 0.0;
        for (var i = 0u; i < P.bs; i = i + 1u) {
            let e = k * P.bs + i;
            s = s + p[e] * q[e];
        }
        acc = vec4<f32>(s, 0.0, 0.0, 0.0);
    }
    sh[li] = acc;
    reduce_store(li, g);
}

// x += alpha p, r -= alpha q, z = M^-1 r; partials (r.z, r.r).
@compute @workgroup_size(256)
fn update(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>,
          @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = group_index(wid, nwg);
    if (g >= P.ngroups) { return; }
    let k = g * WG + li;
    let alpha = S[ALPHA];
    var acc = vec4<f32>(0.0);
    if (k < P.nb) {
        for (var i = 0u; i < P.bs; i = i + 1u) {
            let e = k * P.bs + i;
            x[e] = x[e] + alpha * p[e];
            r[e] = r[e] - alpha * q[e];
        }
        let d = precondition(k);
        acc = vec4<f32>(d.x, d.y, 0.0, 0.0);
    }
    sh[li] = acc;
    reduce_store(li, g);
}

// Folds the partials in one workgroup; the result is in sh[0] for all threads.
fn fold(li: u32) -> vec4<f32> {
    var acc = vec4<f32>(0.0);
    var i = li;
    loop {
        if (i >= P.ngroups) { break; }
        acc = acc + part[i];
        i = i + WG;
    }
    sh[li] = acc;
    workgroupBarrier();
    var s = WG / 2u;
    loop {
        if (s == 0u) { break; }
        if (li < s) { sh[li] = sh[li] + sh[li + s]; }
        workgroupBarrier();
        s = s / 2u;
    }
    return sh[0];
}

fn not_converged(rr: f32) -> bool {
    // NaN compares false: a NaN residual is never "converged".
    return !(rr <= P.tol2 * S[BB]);
}

@compute @workgroup_size(256)
fn finalize_init(@builtin(local_invocation_index) li: u32) {
    let t = fold(li);
    if (li == 0u) {
        S[RHO] = t.x;
        S[RR] = t.y;
        S[BB] = t.z;
        S[ALPHA] = 0.0;
        S[BETA] = 0.0;
        S[ITER] = 0.0;
        S[PQ] = 0.0;
        if (not_converged(t.y)) { S[CONV] = 0.0; } else { S[CONV] = 1.0; }
    }
}

@compute @workgroup_size(256)
fn finalize_alpha(@builtin(local_invocation_index) li: u32) {
    let t = fold(li);
    if (li == 0u) {
        S[PQ] = t.x;
        var a = 0.0;
        if (S[CONV] == 0.0 && S[ITER] < P.max_it) {
            if (t.x > 0.0) {
                a = S[RHO] / t.x;
            } else {
                // Breakdown (operator not SPD along p): freeze, reported unconverged.
                S[CONV] = -1.0;
            }
        }
        S[ALPHA] = a;
    }
}

@compute @workgroup_size(256)
fn finalize_beta(@builtin(local_invocation_index) li: u32) {
    let t = fold(li);
    if (li == 0u) {
        var b = 0.0;
        if (S[ALPHA] != 0.0) {
            if (S[RHO] != 0.0) { b = t.x / S[RHO]; }
            S[RHO] = t.x;
            S[RR] = t.y;
            S[ITER] = S[ITER] + 1.0;
            if (!not_converged(t.y)) { S[CONV] = 1.0; }
        }
        S[BETA] = b;
    }
}

// p = z + beta p (one thread per unknown).
@compute @workgroup_size(256)
fn update_p(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let e = gid.x + gid.y * nwg.x * WG;
    if (e >= P.n) { return; }
    if (S[ALPHA] != 0.0 || S[ITER] == 0.0) {
        p[e] = z[e] + S[BETA] * p[e];
    }
}
