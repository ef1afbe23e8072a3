// The viewer's surface (src/view/draw.rs): deformed positions straight from the
// simulation's vertex buffer (stream 0), rest positions (1) and colours (2).
// Colour by displacement is computed here: |p - rest| through the colour map.

struct U {
    mvp: mat4x4<f32>,
    // Towards the light, ambient in w.
    light: vec4<f32>,
    // x: 1 = displacement shading, y: 1 / scale (m).
    mode: vec4<f32>,
    stops: array<vec4<f32>, 5>,
}
@group(0) @binding(0) var<uniform> u: U;

struct V {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) col: vec3<f32>,
}

fn cmap(t: f32) -> vec3<f32> {
    let x = clamp(t, 0.0, 1.0) * 4.0;
    let k = min(u32(floor(x)), 3u);
    return mix(u.stops[k].xyz, u.stops[k + 1u].xyz, x - f32(k));
}

@vertex fn vs(@location(0) p: vec3<f32>, @location(1) rest: vec3<f32>, @location(2) c: vec3<f32>) -> V {
    var col = c;
    if (u.mode.x > 0.5) {
        col = cmap(length(p - rest) * u.mode.y);
    }
    return V(u.mvp * vec4<f32>(p, 1.0), p, col);
}

@fragment fn fs(v: V) -> @location(0) vec4<f32> {
    // Flat normal from screen-space derivatives: no normal buffer to update.
    let n = normalize(cross(dpdx(v.world), dpdy(v.world)));
    let k = u.light.w + (1.0 - u.light.w) * abs(dot(n, u.light.xyz));
    return vec4<f32>(v.col * k, 1.0);
}
