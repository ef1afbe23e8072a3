// Matrix-free stiffness product per sample (eq. 5.19): dF = sum_j dA_j G_j,
// dP from the strain/stress state of the last force pass, contribution
// -vol * dP G_j^T per slot (gathered per frame by gather.wgsl).

struct Params { n: u32, k: u32, d: u32, strain: u32, iters: u32, geometric: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> da: array<f32>;
@group(0) @binding(2) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> slots: array<u32>;
@group(0) @binding(4) var<storage, read> gmat: array<f32>;
@group(0) @binding(5) var<storage, read> pstate: array<f32>;
@group(0) @binding(6) var<storage, read_write> contrib: array<f32>;

const NONE: u32 = 0xffffffffu;

fn sym(a: mat3x3<f32>) -> mat3x3<f32> {
    return (a + transpose(a)) * 0.5;
}

fn load(s: u32, o: u32) -> mat3x3<f32> {
    let b = s * 27u + o;
    return mat3x3<f32>(
        vec3<f32>(pstate[b], pstate[b + 1u], pstate[b + 2u]),
        vec3<f32>(pstate[b + 3u], pstate[b + 4u], pstate[b + 5u]),
        vec3<f32>(pstate[b + 6u], pstate[b + 7u], pstate[b + 8u]));
}

@compute @workgroup_size(64)
fn kv(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = gid.x + gid.y * nwg.x * 64u;
    if (s >= prm.n) { return; }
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
    let m = mat[s];
    let f = load(s, 0u);
    let r = load(s, 9u);
    let sig = load(s, 18u);
    let id = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    var de: mat3x3<f32>;
    if (prm.strain == 1u) { de = sym(transpose(r) * df); } else { de = sym(transpose(f) * df); }
    let tr = de[0].x + de[1].y + de[2].z;
    let ds = de * (2.0 * m.z) + id * (m.y * tr);
    var dp: mat3x3<f32>;
    if (prm.strain == 1u) {
        dp = r * ds;
    } else {
        dp = f * ds;
        if (prm.geometric == 1u) { dp += df * sig; }
    }
    for (var j = 0u; j < prm.k; j++) {
        let go = (s * prm.k + j) * nd;
        let fr = slots[s * prm.k + j];
        for (var rr = 0u; rr < 3u; rr++) {
            let row = vec3<f32>(dp[0][rr], dp[1][rr], dp[2][rr]);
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
