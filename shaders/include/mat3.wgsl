// 3×3 helpers shared by the frame and hexfem kernels (standalone).

fn ident() -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
}

fn sym(a: mat3x3<f32>) -> mat3x3<f32> {
    return (a + transpose(a)) * 0.5;
}

fn tr3(a: mat3x3<f32>) -> f32 {
    return a[0].x + a[1].y + a[2].z;
}

fn ddot(a: mat3x3<f32>, b: mat3x3<f32>) -> f32 {
    return dot(a[0], b[0]) + dot(a[1], b[1]) + dot(a[2], b[2]);
}
