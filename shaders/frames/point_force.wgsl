// Per integration sample: F = sum_j A_j G_j -> strain -> Hooke stress -> P,
// contribution -vol * P G_j^T per influence slot (gathered per frame later).
// Strain 0 = Green-Lagrange, 1 = corotational (rotation by the iterative
// method of Mueller et al. 2016, warm-started from the previous rotation).

struct Params { n: u32, k: u32, d: u32, strain: u32, iters: u32, geometric: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> frames: array<f32>;
@group(0) @binding(2) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> slots: array<u32>;
@group(0) @binding(4) var<storage, read> gmat: array<f32>;
@group(0) @binding(5) var<storage, read_write> rot: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> pstate: array<f32>;
@group(0) @binding(7) var<storage, read_write> contrib: array<f32>;
@group(0) @binding(8) var<storage, read_write> energy: array<f32>;

const NONE: u32 = 0xffffffffu;

fn quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z);
}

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
        q = normalize(quat_mul(vec4<f32>(ax * sin(h), cos(h)), q));
    }
    return q;
}

fn sym(a: mat3x3<f32>) -> mat3x3<f32> {
    return (a + transpose(a)) * 0.5;
}

fn hooke(e: mat3x3<f32>, lambda: f32, mu: f32) -> mat3x3<f32> {
    let tr = e[0].x + e[1].y + e[2].z;
    let id = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    return e * (2.0 * mu) + id * (lambda * tr);
}

fn ddot(a: mat3x3<f32>, b: mat3x3<f32>) -> f32 {
    return dot(a[0], b[0]) + dot(a[1], b[1]) + dot(a[2], b[2]);
}

@compute @workgroup_size(64)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
    let d = prm.d;
    let nd = 3u * d;
    var f = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var j = 0u; j < prm.k; j++) {
        let fr = slots[s * prm.k + j];
        if (fr == NONE) { continue; }
        let go = (s * prm.k + j) * nd;
        for (var r = 0u; r < 3u; r++) {
            for (var c = 0u; c < d; c++) {
                let a = frames[fr * nd + r * d + c];
                f[0][r] += a * gmat[go + c * 3u];
                f[1][r] += a * gmat[go + c * 3u + 1u];
                f[2][r] += a * gmat[go + c * 3u + 2u];
            }
        }
    }
    let m = mat[s];
    let id = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    var r = id;
    var e: mat3x3<f32>;
    if (prm.strain == 1u) {
        let q = extract_rotation(f, rot[s], prm.iters);
        rot[s] = q;
        r = quat_mat(q);
        e = sym(transpose(r) * f) - id;
    } else {
        e = (transpose(f) * f - id) * 0.5;
    }
    let sig = hooke(e, m.y, m.z);
    var p: mat3x3<f32>;
    if (prm.strain == 1u) { p = r * sig; } else { p = f * sig; }
    let tr = e[0].x + e[1].y + e[2].z;
    energy[s] = m.x * (m.z * ddot(e, e) + 0.5 * m.y * tr * tr);
    for (var c = 0u; c < 3u; c++) {
        for (var k = 0u; k < 3u; k++) {
            pstate[s * 27u + c * 3u + k] = f[c][k];
            pstate[s * 27u + 9u + c * 3u + k] = r[c][k];
            pstate[s * 27u + 18u + c * 3u + k] = sig[c][k];
        }
    }
    for (var j = 0u; j < prm.k; j++) {
        let go = (s * prm.k + j) * nd;
        let fr = slots[s * prm.k + j];
        for (var rr = 0u; rr < 3u; rr++) {
            let row = vec3<f32>(p[0][rr], p[1][rr], p[2][rr]);
            for (var c = 0u; c < d; c++) {
                var v = 0.0;
                if (fr != NONE) {
                    v = -m.x * dot(row, vec3<f32>(gmat[go + c * 3u], gmat[go + c * 3u + 1u], gmat[go + c * 3u + 2u]));
                }
                contrib[go + rr * d + c] = v;
            }
        }
    }
}
