// Linear blend skinning of mesh vertices (eq. 5.1): p = sum_j w_j A_j y_j*,
// y_j = rest - rest_frame_j, with the A-form of every frame type.

struct Params { n: u32, k: u32, d: u32, pad0: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> frames: array<f32>;
@group(0) @binding(2) var<storage, read> frame_rest: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> rest: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> vslot: array<u32>;
@group(0) @binding(5) var<storage, read> vweight: array<f32>;
@group(0) @binding(6) var<storage, read_write> out: array<vec4<f32>>;

const NONE: u32 = 0xffffffffu;

//#include quat

@compute @workgroup_size(64)
fn skin(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = gid.x + gid.y * nwg.x * 64u;
    if (v >= prm.n) { return; }
    let d = prm.d;
    let x = rest[v].xyz;
    var p = vec3<f32>(0.0);
    for (var j = 0u; j < prm.k; j++) {
        let fr = vslot[v * prm.k + j];
        if (fr == NONE) { continue; }
        let w = vweight[v * prm.k + j];
        let y = x - frame_rest[fr].xyz;
        var b: array<f32, 10>;
        b[0] = 1.0; b[1] = y.x; b[2] = y.y; b[3] = y.z;
        b[4] = y.x * y.x; b[5] = y.y * y.y; b[6] = y.z * y.z;
        b[7] = y.x * y.y; b[8] = y.y * y.z; b[9] = y.z * y.x;
        for (var r = 0u; r < 3u; r++) {
            var acc = 0.0;
            for (var c = 0u; c < d; c++) {
                acc += frames[fr * 3u * d + r * d + c] * b[c];
            }
            p[r] += w * acc;
        }
    }
    out[v] = vec4<f32>(p, 1.0);
}

// Dual-quaternion skinning of rigid frames (eq. 5.2-5.3): blend the frames'
// unit dual quaternions (sign-aligned to the first influence), normalise,
// apply; CPU twin src/frames/dual_quat.rs::position.
// Per frame: t (xyz), then the unit quaternion (x, y, z, w).
@group(0) @binding(7) var<storage, read> tq: array<vec4<f32>>;

@compute @workgroup_size(64)
fn skin_dq(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = gid.x + gid.y * nwg.x * 64u;
    if (v >= prm.n) { return; }
    let x = rest[v].xyz;
    var b0 = vec4<f32>(0.0);
    var be = vec4<f32>(0.0);
    var r_ref = vec4<f32>(0.0);
    for (var j = 0u; j < prm.k; j++) {
        let fr = vslot[v * prm.k + j];
        if (fr == NONE) { continue; }
        let r = tq[2u * fr + 1u];
        if (j == 0u) { r_ref = r; }
        let s = select(1.0, -1.0, dot(r, r_ref) < 0.0) * vweight[v * prm.k + j];
        let tau = tq[2u * fr].xyz - qrot(r, frame_rest[fr].xyz);
        b0 += s * r;
        be += s * 0.5 * qmul(vec4<f32>(tau, 0.0), r);
    }
    let n = length(b0);
    let r = b0 / n;
    let e = be / n - (dot(b0, be) / (n * n * n)) * b0;
    let p = qrot(r, x) + 2.0 * qmul(e, qconj(r)).xyz;
    out[v] = vec4<f32>(p, 1.0);
}
