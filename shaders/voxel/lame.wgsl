// Per-voxel Lamé parameters and compliance c = E_ref / E.
// E_ref (smallest Young's modulus of the map) stays on the GPU: it is element 0
// of `eref`, written by the min-positive reduction. Empty voxels get zeros.

struct Params {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> density: array<f32>;
@group(0) @binding(2) var<storage, read> young: array<f32>;
@group(0) @binding(3) var<storage, read> poisson: array<f32>;
@group(0) @binding(4) var<storage, read> eref: array<f32>;
// (lambda, mu, compliance, 0) per voxel.
@group(0) @binding(5) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(256)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = gid.x + gid.y * nwg.x * 256u;
    if (i >= P.n) { return; }
    if (!(density[i] > 0.0)) {
        out[i] = vec4<f32>(0.0);
        return;
    }
    let e = young[i];
    let nu = poisson[i];
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = e / (2.0 * (1.0 + nu));
    out[i] = vec4<f32>(lambda, mu, eref[0] / e, 0.0);
}
