// Unit quaternions (x, y, z, w): product, conjugate, rotation of a vector
// (standalone; CPU twin src/frames/dual_quat.rs).

fn qmul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z);
}

fn qconj(a: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(-a.xyz, a.w);
}

fn qrot(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    return qmul(qmul(q, vec4<f32>(v, 0.0)), qconj(q)).xyz;
}
