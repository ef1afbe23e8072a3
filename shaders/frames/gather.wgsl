// Gather per frame: one thread per (frame, A-form component) sums the
// contributions of the slots that name the frame (CSR lists built at init),
// so no float atomics are needed.

struct Params { nf: u32, nd: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read> offsets: array<u32>;
@group(0) @binding(2) var<storage, read> list: array<u32>;
@group(0) @binding(3) var<storage, read> contrib: array<f32>;
@group(0) @binding(4) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = gid.x + gid.y * nwg.x * 64u;
    if (t >= prm.nf * prm.nd) { return; }
    let f = t / prm.nd;
    let c = t % prm.nd;
    var acc = 0.0;
    for (var i = offsets[f]; i < offsets[f + 1u]; i++) {
        acc += contrib[list[i] * prm.nd + c];
    }
    out[t] = acc;
}
