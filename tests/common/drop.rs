//! The collision tests' drop scene (`tests/collide_response.rs`, CPU, and
//! `tests/collide_gpu_response.rs`, GPU against CPU).

/// One 4 × 12 × 4 column of 1 cm voxels cut in two by a 5 cm gap: a 4 cm
/// lower box held at its base and a 3 cm upper box above it, under gravity.
pub fn drop_scene(model: &str, collision: &str, steps: usize) -> String {
    drop_scene_with(model, collision, steps, "")
}

/// [`drop_scene`] with extra `[solver]` lines.
pub fn drop_scene_with(model: &str, collision: &str, steps: usize, solver: &str) -> String {
    format!(
        r#"
name = "drop"
[volume]
shape = "box"
size = [0.04, 0.12, 0.04]
voxel = 0.01
[material]
young = 2e5
poisson = 0.3
density = 1000.0
[[material.region]]
box = [[-1.0, 0.04, -1.0], [1.0, 0.09, 1.0]]
empty = true
[surface]
smooth_iterations = 0
[model]
{model}
[solver]
mode = "dynamic"
dt = 0.005
steps = {steps}
gravity = [0.0, -9.81, 0.0]
rayleigh_mass = 2.0
rayleigh_stiffness = 0.0
{solver}
[collision]
{collision}
[[fixed]]
box = [[-1.0, -1.0, -1.0], [1.0, 0.005, 1.0]]
[[probe]]
name = "upper"
point = [0.02, 0.09, 0.02]
[[probe]]
name = "lower"
point = [0.02, 0.04, 0.02]
"#
    )
}
