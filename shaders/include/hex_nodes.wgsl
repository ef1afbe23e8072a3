// Node access of the hexfem kernels (corot.wgsl, stvk.wgsl). Needs the
// includer's uniform `P` (fields `nn`, `elem_off`), `topo` (node lists of the
// elements from `P.elem_off`) and `state` ([u | v | v at the step's start]).

fn item(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * 256u;
}

fn enode(e: u32, k: u32) -> u32 {
    return topo[P.elem_off + e * 8u + k];
}

fn u_of(n: u32) -> vec3<f32> {
    return vec3<f32>(state[3u * n], state[3u * n + 1u], state[3u * n + 2u]);
}

fn v_of(n: u32) -> vec3<f32> {
    let o = 3u * P.nn + 3u * n;
    return vec3<f32>(state[o], state[o + 1u], state[o + 2u]);
}

// Velocity at the start of the step (state segment 3), for Newton iterations.
fn v0_of(n: u32) -> vec3<f32> {
    let o = 6u * P.nn + 3u * n;
    return vec3<f32>(state[o], state[o + 1u], state[o + 2u]);
}
