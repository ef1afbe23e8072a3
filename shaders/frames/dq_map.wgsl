// Dual-quaternion blending of rigid frames (eq. 5.2-5.3, 5.10, annex): per
// sample, F = dp/dx and dF/dq_jk for the 6 DOFs of every influence, in f32.
//
// The blend b(x, q) = sum_j s_j w_j(x) qhat_j is linear in the frames' unit
// dual quaternions qhat_j = (r_j, 1/2 tau_j r_j) and in x (weights
// w_j + grad w_j . (x - xs)), so its first derivatives are written
// analytically: db/dx_c = sum_j s_j g_jc qhat_j, db/dq_jk = s_j w_j dqhat_jk,
// d2b/dx_c dq_jk = s_j g_jc dqhat_jk. The nonlinear rest (normalise the blend
// and apply it, P(x, b)) is evaluated once per (c, jk) in hyper-dual numbers
// (re, e1, e2, e12) with e1 along x_c and e2 along q_jk: the e1 part is column
// c of F, the e12 part column c of dF/dq_jk, exact to rounding like the CPU's
// nested dual numbers (src/frames/dual_quat.rs). DOF perturbation as on the
// CPU: t + dt, r + 1/2 (dtheta, 0) r.

struct Params { n: u32, k: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
// Per frame: t (xyz, w unused), then the unit quaternion (x, y, z, w).
@group(0) @binding(1) var<storage, read> tq: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> frame_rest: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> sample_x: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> slots: array<u32>;
// Per slot: (w, grad w).
@group(0) @binding(5) var<storage, read> wgrad: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> pstate: array<f32>;
@group(0) @binding(7) var<storage, read_write> dqdf: array<f32>;

const NONE: u32 = 0xffffffffu;
const MAXK: u32 = 8u;

//#include quat

// ---- hyper-dual scalars: vec4 (re, e1, e2, e12) ----
fn hm(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(a.x * b.x, a.x * b.y + a.y * b.x, a.x * b.z + a.z * b.x,
        a.x * b.w + a.y * b.z + a.z * b.y + a.w * b.x);
}

// phi(a) from phi, phi', phi'' at a.x.
fn hf(a: vec4<f32>, f0: f32, f1: f32, f2: f32) -> vec4<f32> {
    return vec4<f32>(f0, f1 * a.y, f1 * a.z, f1 * a.w + f2 * a.y * a.z);
}

fn hinv(a: vec4<f32>) -> vec4<f32> {
    let i = 1.0 / a.x;
    return hf(a, i, -i * i, 2.0 * i * i * i);
}

fn hsqrt(a: vec4<f32>) -> vec4<f32> {
    let s = sqrt(a.x);
    return hf(a, s, 0.5 / s, -0.25 / (s * a.x));
}

// Quaternion of hyper-duals: columns x, y, z, w.
fn hq_mul(a: mat4x4<f32>, b: mat4x4<f32>) -> mat4x4<f32> {
    return mat4x4<f32>(
        hm(a[3], b[0]) + hm(a[0], b[3]) + hm(a[1], b[2]) - hm(a[2], b[1]),
        hm(a[3], b[1]) - hm(a[0], b[2]) + hm(a[1], b[3]) + hm(a[2], b[0]),
        hm(a[3], b[2]) + hm(a[0], b[1]) - hm(a[1], b[0]) + hm(a[2], b[3]),
        hm(a[3], b[3]) - hm(a[0], b[0]) - hm(a[1], b[1]) - hm(a[2], b[2]));
}

fn hq_conj(a: mat4x4<f32>) -> mat4x4<f32> {
    return mat4x4<f32>(-a[0], -a[1], -a[2], a[3]);
}

// P(x, b): normalise the blended dual quaternion (b0, be) and apply it.
fn apply_blend(x: mat3x4<f32>, b0: mat4x4<f32>, be: mat4x4<f32>) -> mat3x4<f32> {
    let n2 = hm(b0[0], b0[0]) + hm(b0[1], b0[1]) + hm(b0[2], b0[2]) + hm(b0[3], b0[3]);
    let inv_n = hinv(hsqrt(n2));
    let d0e = hm(b0[0], be[0]) + hm(b0[1], be[1]) + hm(b0[2], be[2]) + hm(b0[3], be[3]);
    let coef = hm(d0e, hm(inv_n, hm(inv_n, inv_n)));
    var r: mat4x4<f32>;
    var e: mat4x4<f32>;
    for (var k = 0u; k < 4u; k++) {
        r[k] = hm(b0[k], inv_n);
        e[k] = hm(be[k], inv_n) - hm(coef, b0[k]);
    }
    let tq = hq_mul(e, hq_conj(r));
    let xq = mat4x4<f32>(x[0], x[1], x[2], vec4<f32>(0.0));
    let rx = hq_mul(hq_mul(r, xq), hq_conj(r));
    return mat3x4<f32>(rx[0] + 2.0 * tq[0], rx[1] + 2.0 * tq[1], rx[2] + 2.0 * tq[2]);
}

// The frame's unit dual quaternion (real, dual), and its derivative along
// DOF kk (0-2: translation, 3-5: rotation).
struct Dq { r: vec4<f32>, e: vec4<f32> }

fn frame_dq(f: u32) -> Dq {
    let r = tq[2u * f + 1u];
    let tau = tq[2u * f].xyz - qrot(r, frame_rest[f].xyz);
    return Dq(r, 0.5 * qmul(vec4<f32>(tau, 0.0), r));
}

fn frame_dq_delta(f: u32, kk: u32) -> Dq {
    let r = tq[2u * f + 1u];
    var ek = vec3<f32>(0.0);
    ek[kk % 3u] = 1.0;
    if (kk < 3u) {
        return Dq(vec4<f32>(0.0), 0.5 * qmul(vec4<f32>(ek, 0.0), r));
    }
    let rx = qrot(r, frame_rest[f].xyz);
    let tau = tq[2u * f].xyz - rx;
    let dr = 0.5 * qmul(vec4<f32>(ek, 0.0), r);
    let dtau = -cross(ek, rx);
    return Dq(dr, 0.5 * (qmul(vec4<f32>(dtau, 0.0), r) + qmul(vec4<f32>(tau, 0.0), dr)));
}

// Hyper-dual quaternion from value, e1, e2 and e12 parts.
fn hq(v: vec4<f32>, a: vec4<f32>, b: vec4<f32>, ab: vec4<f32>) -> mat4x4<f32> {
    return mat4x4<f32>(
        vec4<f32>(v.x, a.x, b.x, ab.x), vec4<f32>(v.y, a.y, b.y, ab.y),
        vec4<f32>(v.z, a.z, b.z, ab.z), vec4<f32>(v.w, a.w, b.w, ab.w));
}

@compute @workgroup_size(64)
fn dq_map(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
    let xs = sample_x[s].xyz;
    // Blend value and x-derivatives.
    var b0 = vec4<f32>(0.0);
    var be = vec4<f32>(0.0);
    var db0 = array<vec4<f32>, 3>();
    var dbe = array<vec4<f32>, 3>();
    var sgn = array<f32, MAXK>();
    var r_ref = vec4<f32>(0.0);
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (fr == NONE) { continue; }
        let q = frame_dq(fr);
        if (j == 0u) { r_ref = q.r; }
        sgn[j] = select(1.0, -1.0, dot(q.r, r_ref) < 0.0);
        let wg = wgrad[s * prm.k + j];
        b0 += sgn[j] * wg.x * q.r;
        be += sgn[j] * wg.x * q.e;
        for (var c = 0u; c < 3u; c++) {
            db0[c] += sgn[j] * wg[c + 1u] * q.r;
            dbe[c] += sgn[j] * wg[c + 1u] * q.e;
        }
    }
    let z = vec4<f32>(0.0);
    for (var c = 0u; c < 3u; c++) {
        var xc = mat3x4<f32>(vec4<f32>(xs.x, 0.0, 0.0, 0.0), vec4<f32>(xs.y, 0.0, 0.0, 0.0), vec4<f32>(xs.z, 0.0, 0.0, 0.0));
        xc[c].y = 1.0;
        let p = apply_blend(xc, hq(b0, db0[c], z, z), hq(be, dbe[c], z, z));
        for (var r = 0u; r < 3u; r++) { pstate[s * 27u + c * 3u + r] = p[r].y; }
        for (var j = 0u; j < prm.k; j++) {
            let fr = slots[s * prm.k + j];
            let wg = wgrad[s * prm.k + j];
            for (var kk = 0u; kk < 6u; kk++) {
                let o = (s * prm.k + j) * 54u + kk * 9u + c * 3u;
                if (fr == NONE) {
                    for (var r = 0u; r < 3u; r++) { dqdf[o + r] = 0.0; }
                    continue;
                }
                let dq = frame_dq_delta(fr, kk);
                let w = sgn[j] * wg.x;
                let g = sgn[j] * wg[c + 1u];
                let pd = apply_blend(xc, hq(b0, db0[c], w * dq.r, g * dq.r), hq(be, dbe[c], w * dq.e, g * dq.e));
                for (var r = 0u; r < 3u; r++) { dqdf[o + r] = pd[r].w; }
            }
        }
    }
}

// ---- point loads (eq. 5.21): J^T f at rest points, per influence slot ----
// Same blend with constant weights (no gradient); the e2 part of P along
// q_jk is the Jacobian column dp/dq_jk. Output per slot: 12 values, the
// DOF-form generalised force in the first 6 (gathered per frame).
@group(0) @binding(8) var<storage, read> load_x: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> load_f: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> load_contrib: array<f32>;

@compute @workgroup_size(64)
fn dq_loads(@builtin(global_invocation_id) gid: vec3<u32>) {
    let l = gid.x;
    if (l >= prm.n) { return; }
    let x = load_x[l].xyz;
    let force = load_f[l].xyz;
    var b0 = vec4<f32>(0.0);
    var be = vec4<f32>(0.0);
    var sgn = array<f32, MAXK>();
    var r_ref = vec4<f32>(0.0);
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[l * prm.k + j];
        if (fr == NONE) { continue; }
        let q = frame_dq(fr);
        if (j == 0u) { r_ref = q.r; }
        sgn[j] = select(1.0, -1.0, dot(q.r, r_ref) < 0.0);
        let w = wgrad[l * prm.k + j].x;
        b0 += sgn[j] * w * q.r;
        be += sgn[j] * w * q.e;
    }
    let z = vec4<f32>(0.0);
    let xh = mat3x4<f32>(vec4<f32>(x.x, 0.0, 0.0, 0.0), vec4<f32>(x.y, 0.0, 0.0, 0.0), vec4<f32>(x.z, 0.0, 0.0, 0.0));
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[l * prm.k + j];
        let w = sgn[j] * wgrad[l * prm.k + j].x;
        for (var kk = 0u; kk < 12u; kk++) {
            var v = 0.0;
            if (fr != NONE && kk < 6u) {
                let dq = frame_dq_delta(fr, kk);
                let p = apply_blend(xh, hq(b0, z, w * dq.r, z), hq(be, z, w * dq.e, z));
                v = dot(force, vec3<f32>(p[0].z, p[1].z, p[2].z));
            }
            load_contrib[(l * prm.k + j) * 12u + kk] = v;
        }
    }
}
