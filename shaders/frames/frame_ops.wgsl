// Per-frame operations of the GPU system product (cm M + ck K_s) x used by
// the shared GPU PCG: `lift` turns DOF vectors into A-form directions
// (rigid: [dt | dtheta x R_c]), `combine` projects the gathered A-form
// stiffness product back onto the DOFs and adds the mass term. Held frames:
// lift gives 0, combine gives y = x (keeps the operator SPD). rigid = 2:
// dual-quaternion frames, whose point kernels work on the 6 DOFs directly
// (the first 6 of each frame's 12 A-form slots).

struct Params { nf: u32, nd: u32, na: u32, rigid: u32, cm: f32, ck: f32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> frames: array<f32>;
@group(0) @binding(3) var<storage, read> fixed: array<u32>;
@group(0) @binding(4) var<storage, read_write> da: array<f32>;
@group(0) @binding(5) var<storage, read> outa: array<f32>;
@group(0) @binding(6) var<storage, read> mass: array<f32>;
@group(0) @binding(7) var<storage, read_write> y: array<f32>;

fn rcol(f: u32, k: u32) -> vec3<f32> {
    let b = f * 12u + 1u + k;
    return vec3<f32>(frames[b], frames[b + 4u], frames[b + 8u]);
}

@compute @workgroup_size(64)
fn lift(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let hold = fixed[f] != 0u;
    if (prm.rigid == 2u) {
        for (var i = 0u; i < 12u; i++) {
            var v = 0.0;
            if (!hold && i < 6u) { v = x[f * 6u + i]; }
            da[f * 12u + i] = v;
        }
    } else if (prm.rigid == 1u) {
        var v = array<f32, 6>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        if (!hold) {
            for (var i = 0u; i < 6u; i++) { v[i] = x[f * 6u + i]; }
        }
        let th = vec3<f32>(v[3], v[4], v[5]);
        for (var r = 0u; r < 3u; r++) { da[f * 12u + r * 4u] = v[r]; }
        for (var k = 0u; k < 3u; k++) {
            let c = cross(th, rcol(f, k));
            da[f * 12u + 1u + k] = c.x;
            da[f * 12u + 5u + k] = c.y;
            da[f * 12u + 9u + k] = c.z;
        }
    } else {
        for (var i = 0u; i < prm.na; i++) {
            var v = 0.0;
            if (!hold) { v = x[f * prm.nd + i]; }
            da[f * prm.na + i] = v;
        }
    }
}

@compute @workgroup_size(64)
fn combine(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    if (fixed[f] != 0u) {
        for (var i = 0u; i < nd; i++) { y[f * nd + i] = x[f * nd + i]; }
        return;
    }
    // Project the A-form product (K x, negative semi-definite) onto the DOFs.
    var kx = array<f32, 30>();
    if (prm.rigid == 2u) {
        for (var i = 0u; i < 6u; i++) { kx[i] = outa[f * 12u + i]; }
    } else if (prm.rigid == 1u) {
        let a = f * 12u;
        kx[0] = outa[a]; kx[1] = outa[a + 4u]; kx[2] = outa[a + 8u];
        var tau = vec3<f32>(0.0);
        for (var k = 0u; k < 3u; k++) {
            tau += cross(rcol(f, k), vec3<f32>(outa[a + 1u + k], outa[a + 5u + k], outa[a + 9u + k]));
        }
        kx[3] = tau.x; kx[4] = tau.y; kx[5] = tau.z;
    } else {
        for (var i = 0u; i < nd; i++) { kx[i] = outa[f * nd + i]; }
    }
    for (var i = 0u; i < nd; i++) {
        var mx = 0.0;
        for (var j = 0u; j < nd; j++) {
            var xj = x[f * nd + j];
            mx += mass[(f * nd + i) * nd + j] * xj;
        }
        y[f * nd + i] = prm.cm * mx - prm.ck * kx[i];
    }
}
