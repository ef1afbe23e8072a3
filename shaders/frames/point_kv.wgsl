// Matrix-free stiffness product per sample (eq. 5.19), the derivative links
// of the chain in point_force.wgsl: dF (linear: sum_j dA_j G_j; dual
// quaternions: sum_jk dF/dq_jk v_jk) -> d eps = push(dF) -> d sigma (Hooke
// part + invariant part with its curvature term, law.rs::stress_delta) ->
// dP = pull(d sigma) (+ the geometric term: dF sigma for Green-Lagrange; for
// corotational the rotation rate's change of d eps and R [omega]x sigma). The
// strain state is rebuilt from F, R, sigma stored by the force pass.
// With enhanced strain (`eas`), the pass stops at d eps (written to
// `eas_eps`): enhanced.wgsl relaxes it and finishes the sample.

struct Params { n: u32, k: u32, d: u32, strain: u32, iters: u32, geometric: u32, dq: u32, eas: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> da: array<f32>;
@group(0) @binding(2) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> slots: array<u32>;
@group(0) @binding(4) var<storage, read> gmat: array<f32>;
@group(0) @binding(5) var<storage, read> pstate: array<f32>;
@group(0) @binding(6) var<storage, read_write> contrib: array<f32>;
// Enhanced strain: the strain change per sample (column-major 3x3).
@group(0) @binding(7) var<storage, read_write> eas_eps: array<f32>;

const NONE: u32 = 0xffffffffu;

//#include frame_strain

fn load(s: u32, o: u32) -> mat3x3<f32> {
    let b = s * 27u + o;
    return mat3x3<f32>(
        vec3<f32>(pstate[b], pstate[b + 1u], pstate[b + 2u]),
        vec3<f32>(pstate[b + 3u], pstate[b + 4u], pstate[b + 5u]),
        vec3<f32>(pstate[b + 6u], pstate[b + 7u], pstate[b + 8u]));
}

// ---- mapping derivatives ----
fn delta_f_linear(s: u32) -> mat3x3<f32> {
    let d = prm.d;
    let nd = 3u * d;
    var df = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (fr == NONE) { continue; }
        let go = (s * prm.k + j) * nd;
        for (var r = 0u; r < 3u; r++) {
            for (var c = 0u; c < d; c++) {
                let a = da[fr * nd + r * d + c];
                df[0][r] += a * gmat[go + c * 3u];
                df[1][r] += a * gmat[go + c * 3u + 1u];
                df[2][r] += a * gmat[go + c * 3u + 2u];
            }
        }
    }
    return df;
}

fn dq_jacobian(s: u32, j: u32, kk: u32) -> mat3x3<f32> {
    let b = (s * prm.k + j) * 54u + kk * 9u;
    return mat3x3<f32>(
        vec3<f32>(gmat[b], gmat[b + 1u], gmat[b + 2u]),
        vec3<f32>(gmat[b + 3u], gmat[b + 4u], gmat[b + 5u]),
        vec3<f32>(gmat[b + 6u], gmat[b + 7u], gmat[b + 8u]));
}

// DOF directions of DQ models sit in the first 6 of each frame's 12 slots.
fn delta_f_dq(s: u32) -> mat3x3<f32> {
    var df = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (fr == NONE) { continue; }
        for (var kk = 0u; kk < 6u; kk++) {
            df += dq_jacobian(s, j, kk) * da[fr * 12u + kk];
        }
    }
    return df;
}

// ---- strain measure (strain.rs) ----
fn strain_push(st: Strain, df: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) { return sym(transpose(st.r) * df); }
    return sym(transpose(st.f) * df);
}

fn skew(v: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(0.0, v.z, -v.y), vec3<f32>(-v.z, 0.0, v.x), vec3<f32>(v.y, -v.x, 0.0));
}

// Corotational rotation rate for a change dF (strain.rs::rotation_rate):
// omega = 2 (tr U I - U)^-1 axial(skew(R^T dF)).
fn rotation_rate(st: Strain, df: mat3x3<f32>) -> vec3<f32> {
    let u = ident() + st.eps;
    let w = transpose(st.r) * df;
    let sk = (w - transpose(w)) * 0.5;
    let ax = vec3<f32>(sk[1].z, sk[2].x, sk[0].y);
    let a = ident() * tr3(u) - u;
    let det = determinant(a);
    if (abs(det) < 1e-12) { return vec3<f32>(0.0); }
    let ai = transpose(mat3x3<f32>(cross(a[1], a[2]), cross(a[2], a[0]), cross(a[0], a[1]))) * (1.0 / det);
    return ai * ax * 2.0;
}

// Exact d eps including the change of rotation (geometric term on).
fn strain_push_exact(st: Strain, df: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) {
        let u = ident() + st.eps;
        return sym(transpose(st.r) * df) - sym(skew(rotation_rate(st, df)) * u);
    }
    return strain_push(st, df);
}

// Change of direction d(d eps/dF)^T sigma: dF sigma (Green-Lagrange),
// R [omega]x sigma (corotational).
fn strain_geometric(st: Strain, df: mat3x3<f32>, sig: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) { return st.r * skew(rotation_rate(st, df)) * sig; }
    return df * sig;
}

fn cauchy_green_delta(st: Strain, de: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) {
        let u = ident() + st.eps;
        return de * u + u * de;
    }
    return de * 2.0;
}

fn from_cauchy_green_curvature(st: Strain, x: mat3x3<f32>, de: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) { return x * de + de * x; }
    return mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
}

// ---- laws (law.rs; invariants in include/frame_strain.wgsl) ----
fn dpsi_dc_delta(v: Inv, c10: f32, c01: f32, k: f32, dc: mat3x3<f32>) -> mat3x3<f32> {
    let id = ident();
    let g = ddot(v.ci, dc);
    let dci = (v.ci * dc * v.ci) * -1.0;
    let di1 = tr3(dc);
    let di2 = v.i1 * di1 - ddot(v.c, dc);
    let dj = 0.5 * v.j * g;
    let a = v.a;
    let b = v.b;
    let cc = v.ci * (0.5 * v.j);
    let dda = a * (-g / 3.0) + (v.ci * (-di1 / 3.0) + dci * (-v.i1 / 3.0)) * v.s23;
    let ddb = b * (-2.0 * g / 3.0)
        + (id * di1 - dc - v.ci * (2.0 / 3.0 * di2) - dci * (2.0 / 3.0 * v.i2)) * (v.s23 * v.s23);
    let dcc = v.ci * (0.5 * dj) + dci * (0.5 * v.j);
    return dda * c10 + ddb * c01 + dcc * (k * (v.j - 1.0)) + cc * (k * dj);
}

fn law_stress_delta(st: Strain, m0: vec4<f32>, m1: vec4<f32>, de: mat3x3<f32>) -> mat3x3<f32> {
    var s = de * (2.0 * m0.z) + ident() * (m0.y * tr3(de));
    if (m1.x != 0.0 || m1.y != 0.0 || m1.z != 0.0) {
        let v = invariants(st);
        let dc = cauchy_green_delta(st, de);
        let x = sym(dpsi_dc(v, m1.x, m1.y, m1.z));
        let dx = sym(dpsi_dc_delta(v, m1.x, m1.y, m1.z, dc));
        s += from_cauchy_green(st, dx) + from_cauchy_green_curvature(st, x, de);
    }
    return s;
}

@compute @workgroup_size(64)
fn kv(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
    var df: mat3x3<f32>;
    if (prm.dq == 1u) { df = delta_f_dq(s); } else { df = delta_f_linear(s); }
    let m0 = mat[2u * s];
    let m1 = mat[2u * s + 1u];
    let st = strain_eval(load(s, 0u), load(s, 9u));
    let sig = load(s, 18u);
    var de: mat3x3<f32>;
    if (prm.geometric == 1u) { de = strain_push_exact(st, df); } else { de = strain_push(st, df); }
    if (prm.eas == 1u) {
        for (var c = 0u; c < 3u; c++) {
            for (var k = 0u; k < 3u; k++) {
                eas_eps[s * 9u + c * 3u + k] = de[c][k];
            }
        }
        return;
    }
    let ds = law_stress_delta(st, m0, m1, de);
    var dp = strain_pull(st, ds);
    if (prm.geometric == 1u) { dp += strain_geometric(st, df, sig); }
    let d = prm.d;
    let nd = 3u * d;
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (prm.dq == 1u) {
            let co = (s * prm.k + j) * nd;
            for (var kk = 0u; kk < nd; kk++) {
                var v = 0.0;
                if (fr != NONE && kk < 6u) { v = -m0.x * ddot(dp, dq_jacobian(s, j, kk)); }
                contrib[co + kk] = v;
            }
            continue;
        }
        let go = (s * prm.k + j) * nd;
        for (var rr = 0u; rr < 3u; rr++) {
            let row = vec3<f32>(dp[0][rr], dp[1][rr], dp[2][rr]);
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
