// Deformed surface of a hexfem model: each vertex follows the trilinear
// field of the element it was attached to, x = X + sum_c w_c u(node_c)
// (CPU twin: HexSim::deform in src/app/hexfem.rs). Writes a vec4 per vertex
// into a buffer that is also a vertex buffer, so a render pass draws it.

struct Params { n: u32, pad0: u32, pad1: u32, pad2: u32 }

// Per vertex: rest xyz (w unused), then 8 weights as two vec4.
struct Attach { rest: vec4<f32>, w0: vec4<f32>, w1: vec4<f32> }

@group(0) @binding(0) var<uniform> prm: Params;
// The model's state, [u | v | v_start], 3 f32 per node each.
@group(0) @binding(1) var<storage, read> state: array<f32>;
@group(0) @binding(2) var<storage, read> att: array<Attach>;
// 8 node indices per vertex; NONE: not attached, keeps its rest position.
@group(0) @binding(3) var<storage, read> nodes: array<u32>;
@group(0) @binding(4) var<storage, read_write> out: array<vec4<f32>>;

const NONE: u32 = 0xffffffffu;

fn node_u(n: u32) -> vec3<f32> {
    return vec3<f32>(state[3u * n], state[3u * n + 1u], state[3u * n + 2u]);
}

@compute @workgroup_size(64)
fn embed(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = gid.x + gid.y * nwg.x * 64u;
    if (v >= prm.n) { return; }
    let a = att[v];
    var x = a.rest.xyz;
    if (nodes[8u * v] != NONE) {
        var d = vec3<f32>(0.0);
        for (var c = 0u; c < 4u; c++) {
            d += a.w0[c] * node_u(nodes[8u * v + c]);
            d += a.w1[c] * node_u(nodes[8u * v + 4u + c]);
        }
        x += d;
    }
    out[v] = vec4<f32>(x, 1.0);
}
