// Per integration sample, the chain of src/material as WGSL functions:
// mapping (F = sum_j A_j G_j, or F from dq_map.wgsl) -> strain measure
// (Green-Lagrange or corotational, rotation by the iterative method of
// Mueller et al. 2016, warm-started) -> law (Hooke part + invariant part:
// neo-Hookean / Mooney-Rivlin / volume term, eq. 5.20) -> first Piola P.
// Per influence slot: linear blending writes the A-form -vol P G_j^T;
// dual quaternions write the DOF form -vol P : dF/dq_jk (6 values, rest 0).
// The laws are coefficient-driven (host sets lambda, mu = 0 for non-Hooke
// laws and c10, c01, kappa = 0 where a term is absent), as in law.rs.
// With enhanced strain (`eas`), the pass stops at eps (written to `eas_eps`,
// with F and R to pstate): enhanced.wgsl relaxes it and finishes the sample.

struct Params { n: u32, k: u32, d: u32, strain: u32, iters: u32, geometric: u32, dq: u32, eas: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> frames: array<f32>;
// Two vec4 per sample: (vol, lambda, mu, 0), (c10, c01, kappa, 0).
@group(0) @binding(2) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> slots: array<u32>;
// Linear: G (d x 3) per slot, 3d floats. DQ: dF/dq (6 x 3x3) per slot, 54 floats.
@group(0) @binding(4) var<storage, read> gmat: array<f32>;
@group(0) @binding(5) var<storage, read_write> rot: array<vec4<f32>>;
// Per sample: F, R, sigma (column-major 3x3 each).
@group(0) @binding(6) var<storage, read_write> pstate: array<f32>;
@group(0) @binding(7) var<storage, read_write> contrib: array<f32>;
@group(0) @binding(8) var<storage, read_write> energy: array<f32>;
// Enhanced strain: the compatible strain per sample (column-major 3x3).
@group(0) @binding(9) var<storage, read_write> eas_eps: array<f32>;
// Linear blending: the rest A-form (as uploaded) and each sample's
// F_bar - I, F_bar = sum_j A_bar_j G_j (column-major, summed in f64 on the
// host).
@group(0) @binding(10) var<storage, read> frest: array<f32>;
@group(0) @binding(11) var<storage, read> fbar: array<f32>;

const NONE: u32 = 0xffffffffu;

//#include frame_strain
//#include quat

fn quat_mat(q: vec4<f32>) -> mat3x3<f32> {
    let x = q.x; let y = q.y; let z = q.z; let w = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)));
}

fn extract_rotation(f: mat3x3<f32>, q0: vec4<f32>, iters: u32) -> vec4<f32> {
    var q = q0;
    for (var i = 0u; i < iters; i++) {
        let r = quat_mat(q);
        let num = cross(r[0], f[0]) + cross(r[1], f[1]) + cross(r[2], f[2]);
        let den = abs(dot(r[0], f[0]) + dot(r[1], f[1]) + dot(r[2], f[2])) + 1e-9;
        let om = num / den;
        let w = length(om);
        if (w < 1e-9) { break; }
        let ax = om / w;
        let h = 0.5 * w;
        q = normalize(qmul(vec4<f32>(ax * sin(h), cos(h)), q));
    }
    return q;
}

// ---- mapping: linear blend skinning, F = sum_j A_j G_j ----
// Returns H = F - I summed as (F_bar - I) + sum_j (A_j - A_bar_j) G_j: the
// frame origins times the weight gradients cancel to ~1 from terms ~10,
// which f32 rounded to |dF| ~ 1e-6 (a 1e14 Pa part then reads 1e-3 J off);
// the displacement's terms are ~10x smaller, and the strains below take H.
fn mapping_linear(s: u32) -> mat3x3<f32> {
    let d = prm.d;
    let nd = 3u * d;
    let b = s * 9u;
    var f = mat3x3<f32>(
        vec3<f32>(fbar[b], fbar[b + 1u], fbar[b + 2u]),
        vec3<f32>(fbar[b + 3u], fbar[b + 4u], fbar[b + 5u]),
        vec3<f32>(fbar[b + 6u], fbar[b + 7u], fbar[b + 8u]));
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (fr == NONE) { continue; }
        let go = (s * prm.k + j) * nd;
        for (var r = 0u; r < 3u; r++) {
            for (var c = 0u; c < d; c++) {
                let a = frames[fr * nd + r * d + c] - frest[fr * nd + r * d + c];
                f[0][r] += a * gmat[go + c * 3u];
                f[1][r] += a * gmat[go + c * 3u + 1u];
                f[2][r] += a * gmat[go + c * 3u + 2u];
            }
        }
    }
    return f;
}

fn load_pstate(s: u32, o: u32) -> mat3x3<f32> {
    let b = s * 27u + o;
    return mat3x3<f32>(
        vec3<f32>(pstate[b], pstate[b + 1u], pstate[b + 2u]),
        vec3<f32>(pstate[b + 3u], pstate[b + 4u], pstate[b + 5u]),
        vec3<f32>(pstate[b + 6u], pstate[b + 7u], pstate[b + 8u]));
}

// ---- strain measure (strain.rs) ----
// Strain, strain_eval and the invariants are in include/frame_strain.wgsl.
// From H = F - I (and the rotation's quaternion q): corotational
// eps = sym(R^T H) + (sym(R) - I) with sym(R) - I = 2 (v v^T - |v|^2 I),
// v = q.xyz; Green-Lagrange eps = (H + H^T + H^T H) / 2. Neither subtracts I
// from a sum ~1, so a near-rigid part's strain is not buried in f32 rounding.
fn strain_eval_h(f: mat3x3<f32>, h: mat3x3<f32>, r: mat3x3<f32>, q: vec4<f32>) -> Strain {
    if (prm.strain == 1u) {
        let v = q.xyz;
        let vv = mat3x3<f32>(v * v.x, v * v.y, v * v.z);
        let eps = sym(transpose(r) * h) + (vv - ident() * dot(v, v)) * 2.0;
        return Strain(f, r, eps, determinant(ident() + eps));
    }
    return Strain(f, ident(), (h + transpose(h) + transpose(h) * h) * 0.5, determinant(f));
}

// ---- laws (law.rs; invariants in include/frame_strain.wgsl) ----
fn law_energy(st: Strain, m0: vec4<f32>, m1: vec4<f32>) -> f32 {
    let t = tr3(st.eps);
    var w = m0.z * ddot(st.eps, st.eps) + 0.5 * m0.y * t * t;
    if (m1.x != 0.0 || m1.y != 0.0 || m1.z != 0.0) {
        let v = invariants(st);
        // s23 i1 - 3 and s23^2 i2 - 3 written as sums of small terms.
        let s2 = v.s23 * v.s23;
        w += m1.x * (3.0 * (v.s23 - 1.0) + v.s23 * (v.i1 - 3.0));
        w += m1.y * (3.0 * (s2 - 1.0) + s2 * (v.i2 - 3.0));
        w += 0.5 * m1.z * (v.j - 1.0) * (v.j - 1.0);
    }
    return w;
}

fn law_stress(st: Strain, m0: vec4<f32>, m1: vec4<f32>) -> mat3x3<f32> {
    var s = st.eps * (2.0 * m0.z) + ident() * (m0.y * tr3(st.eps));
    if (m1.x != 0.0 || m1.y != 0.0 || m1.z != 0.0) {
        let v = invariants(st);
        s += from_cauchy_green(st, sym(dpsi_dc(v, m1.x, m1.y, m1.z)));
    }
    return s;
}

@compute @workgroup_size(64)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
    var hm: mat3x3<f32>;
    if (prm.dq == 1u) { hm = load_pstate(s, 0u) - ident(); } else { hm = mapping_linear(s); }
    let f = hm + ident();
    let m0 = mat[2u * s];
    let m1 = mat[2u * s + 1u];
    var r = ident();
    var q = vec4<f32>(0.0, 0.0, 0.0, 1.0);
    if (prm.strain == 1u) {
        q = extract_rotation(f, rot[s], prm.iters);
        rot[s] = q;
        r = quat_mat(q);
    }
    let st = strain_eval_h(f, hm, r, q);
    if (prm.eas == 1u) {
        for (var c = 0u; c < 3u; c++) {
            for (var k = 0u; k < 3u; k++) {
                pstate[s * 27u + c * 3u + k] = f[c][k];
                pstate[s * 27u + 9u + c * 3u + k] = r[c][k];
                eas_eps[s * 9u + c * 3u + k] = st.eps[c][k];
            }
        }
        return;
    }
    let sig = law_stress(st, m0, m1);
    let p = strain_pull(st, sig);
    energy[s] = m0.x * law_energy(st, m0, m1);
    for (var c = 0u; c < 3u; c++) {
        for (var k = 0u; k < 3u; k++) {
            pstate[s * 27u + c * 3u + k] = f[c][k];
            pstate[s * 27u + 9u + c * 3u + k] = r[c][k];
            pstate[s * 27u + 18u + c * 3u + k] = sig[c][k];
        }
    }
    let d = prm.d;
    let nd = 3u * d;
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (prm.dq == 1u) {
            let go = (s * prm.k + j) * 54u;
            let co = (s * prm.k + j) * nd;
            for (var kk = 0u; kk < nd; kk++) {
                var v = 0.0;
                if (fr != NONE && kk < 6u) {
                    let b = go + kk * 9u;
                    let dfk = mat3x3<f32>(
                        vec3<f32>(gmat[b], gmat[b + 1u], gmat[b + 2u]),
                        vec3<f32>(gmat[b + 3u], gmat[b + 4u], gmat[b + 5u]),
                        vec3<f32>(gmat[b + 6u], gmat[b + 7u], gmat[b + 8u]));
                    v = -m0.x * ddot(p, dfk);
                }
                contrib[co + kk] = v;
            }
            continue;
        }
        let go = (s * prm.k + j) * nd;
        for (var rr = 0u; rr < 3u; rr++) {
            let row = vec3<f32>(p[0][rr], p[1][rr], p[2][rr]);
            for (var c = 0u; c < d; c++) {
                var v = 0.0;
                if (fr != NONE) {
                    v = -m0.x * dot(row, vec3<f32>(gmat[go + c * 3u], gmat[go + c * 3u + 1u], gmat[go + c * 3u + 2u]));
                }
                contrib[go + rr * d + c] = v;
            }
        }
    }
}
