// Enhanced assumed strain (CPU twin: src/frames/enhanced.rs). With it on, the
// force pass (point_force.wgsl) and the stiffness product (point_kv.wgsl) stop
// at the compatible strain eps (or its change d eps) of each sample, written to
// `eps`; then
// - `condense`, one workgroup per group of samples: r_m = sum_s V_s E_m : C eps_s
//   over the group (a strided loop and a tree reduction in workgroup memory,
//   the group's sample list from `goff`/`glist`), alpha = -K_aa^-1 r;
// - `finish_force` / `finish_kv`, one thread per sample: eps + E(alpha) ->
//   sigma = C(eps + eps~) (Hooke) -> P = R sigma -> per-slot -vol P G_j^T, as
//   the tail of point_force.wgsl / point_kv.wgsl (force: also sigma into
//   pstate and the energy).
// Modes: E_{2a+b}(d_s) = (n_a (x) n_a) t_s[b], t_s[b] = n_b . d_s, with the
// transverse directions n_a, K_aa^-1 and t_s precomputed on the host (f64).
// The option needs linear blending, corotational strain and the Hooke law.

struct Params { n: u32, k: u32, d: u32, ngroups: u32 }

const NONE: u32 = 0xffffffffu;

//#include mat3

@group(0) @binding(0) var<uniform> prm: Params;
// Two vec4 per sample: (vol, lambda, mu, 0), (c10, c01, kappa, 0).
@group(0) @binding(1) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> slots: array<u32>;
// G (d x 3) per slot, 3d floats.
@group(0) @binding(3) var<storage, read> gmat: array<f32>;
// Per sample: F, R, sigma (column-major 3x3 each).
@group(0) @binding(4) var<storage, read_write> pstate: array<f32>;
// Per sample: the compatible strain (or its change), column-major 3x3.
@group(0) @binding(5) var<storage, read> eps: array<f32>;
@group(0) @binding(6) var<storage, read_write> alpha: array<vec4<f32>>;
// Six vec4 per group: n_1, n_2, then the rows of K_aa^-1.
@group(0) @binding(7) var<storage, read> gdata: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> goff: array<u32>;
@group(0) @binding(9) var<storage, read> glist: array<u32>;
// Per sample: its group (NONE: not enhanced) and (t_0, t_1).
@group(0) @binding(10) var<storage, read> sgroup: array<u32>;
@group(0) @binding(11) var<storage, read> tsmp: array<vec2<f32>>;
@group(0) @binding(12) var<storage, read_write> contrib: array<f32>;
@group(0) @binding(13) var<storage, read_write> energy: array<f32>;

var<workgroup> part: array<vec4<f32>, 64>;

fn outer(n: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(n * n.x, n * n.y, n * n.z);
}

fn load_eps(s: u32) -> mat3x3<f32> {
    let b = s * 9u;
    return mat3x3<f32>(
        vec3<f32>(eps[b], eps[b + 1u], eps[b + 2u]),
        vec3<f32>(eps[b + 3u], eps[b + 4u], eps[b + 5u]),
        vec3<f32>(eps[b + 6u], eps[b + 7u], eps[b + 8u]));
}

fn load_rotation(s: u32) -> mat3x3<f32> {
    let b = s * 27u + 9u;
    return mat3x3<f32>(
        vec3<f32>(pstate[b], pstate[b + 1u], pstate[b + 2u]),
        vec3<f32>(pstate[b + 3u], pstate[b + 4u], pstate[b + 5u]),
        vec3<f32>(pstate[b + 6u], pstate[b + 7u], pstate[b + 8u]));
}

// Hooke: C e = 2 mu e + lambda tr(e) I.
fn c_times(e: mat3x3<f32>, m0: vec4<f32>) -> mat3x3<f32> {
    return e * (2.0 * m0.z) + ident() * (m0.y * tr3(e));
}

@compute @workgroup_size(64)
fn condense(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) li: u32) {
    let g = wid.x + wid.y * nwg.x;
    // Uniform per workgroup: the whole workgroup leaves or none does.
    if (g >= prm.ngroups) { return; }
    let n1 = gdata[6u * g].xyz;
    let n2 = gdata[6u * g + 1u].xyz;
    var r = vec4<f32>(0.0);
    for (var i = goff[g] + li; i < goff[g + 1u]; i += 64u) {
        let s = glist[i];
        let m0 = mat[2u * s];
        let ce = c_times(load_eps(s), m0);
        let t = tsmp[s];
        let a1 = dot(n1, ce * n1);
        let a2 = dot(n2, ce * n2);
        r += m0.x * vec4<f32>(a1 * t.x, a1 * t.y, a2 * t.x, a2 * t.y);
    }
    part[li] = r;
    workgroupBarrier();
    for (var w = 32u; w > 0u; w = w >> 1u) {
        if (li < w) { part[li] += part[li + w]; }
        workgroupBarrier();
    }
    if (li == 0u) {
        let rr = part[0];
        alpha[g] = -vec4<f32>(
            dot(gdata[6u * g + 2u], rr),
            dot(gdata[6u * g + 3u], rr),
            dot(gdata[6u * g + 4u], rr),
            dot(gdata[6u * g + 5u], rr));
    }
}

// eps~ = sum_m alpha_m E_m(d_s) of the sample's group.
fn enhancement(s: u32) -> mat3x3<f32> {
    let g = sgroup[s];
    if (g == NONE) { return mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0)); }
    let al = alpha[g];
    let t = tsmp[s];
    return outer(gdata[6u * g].xyz) * (al.x * t.x + al.y * t.y)
        + outer(gdata[6u * g + 1u].xyz) * (al.z * t.x + al.w * t.y);
}

// Per-slot A-form -vol P G_j^T (point_force.wgsl's linear-blending tail).
fn scatter(s: u32, vol: f32, p: mat3x3<f32>) {
    let d = prm.d;
    let nd = 3u * d;
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        let go = (s * prm.k + j) * nd;
        for (var rr = 0u; rr < 3u; rr++) {
            let row = vec3<f32>(p[0][rr], p[1][rr], p[2][rr]);
            for (var c = 0u; c < d; c++) {
                var v = 0.0;
                if (fr != NONE) {
                    v = -vol * dot(row, vec3<f32>(gmat[go + c * 3u], gmat[go + c * 3u + 1u], gmat[go + c * 3u + 2u]));
                }
                contrib[go + rr * d + c] = v;
            }
        }
    }
}

@compute @workgroup_size(64)
fn finish_force(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
    let m0 = mat[2u * s];
    let full = load_eps(s) + enhancement(s);
    let sig = c_times(full, m0);
    energy[s] = m0.x * 0.5 * ddot(sig, full);
    for (var c = 0u; c < 3u; c++) {
        for (var k = 0u; k < 3u; k++) {
            pstate[s * 27u + 18u + c * 3u + k] = sig[c][k];
        }
    }
    scatter(s, m0.x, load_rotation(s) * sig);
}

@compute @workgroup_size(64)
fn finish_kv(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
    let m0 = mat[2u * s];
    let ds = c_times(load_eps(s) + enhancement(s), m0);
    scatter(s, m0.x, load_rotation(s) * ds);
}
