//! Checks that span several keys (value checks of single keys happen while
//! parsing, in [`super::de`]). Returns the dotted key to blame and a message.

use super::*;

type Fail = (String, String);

fn fail<T>(key: impl Into<String>, msg: impl Into<String>) -> Result<T, Fail> {
    Err((key.into(), msg.into()))
}

pub(super) fn check(s: &Scene) -> Result<(), Fail> {
    volume(&s.volume)?;
    for (i, o) in s.obstacles.iter().enumerate() {
        o.check()
            .map_err(|(k, m)| (format!("obstacle[{i}].{k}"), m))?;
    }
    for (i, t) in s.tools.iter().enumerate() {
        t.check().map_err(|(k, m)| (format!("tool[{i}].{k}"), m))?;
    }
    if s.collision.self_collision {
        return fail("collision.self", "self-collision is not built yet");
    }
    let mut seen: Vec<(u32, usize)> = Vec::new();
    for (i, l) in s.material.label.iter().enumerate() {
        if let Some((_, j)) = seen.iter().find(|(v, _)| *v == l.value) {
            return fail(
                format!("material.label[{i}].value"),
                format!(
                    "label {} is already defined by material.label[{j}]",
                    l.value
                ),
            );
        }
        seen.push((l.value, i));
    }
    let m = &s.model;
    if m.blending == Blending::DualQuaternion && m.frame_type != FrameType::Rigid {
        return fail(
            "model.blending",
            "dual_quaternion blending needs frame_type = \"rigid\"",
        );
    }
    if (m.frames as usize) < s.frames.len() {
        return fail(
            "model.frames",
            format!(
                "{} frames in total is fewer than the {} [[frame]] given",
                m.frames,
                s.frames.len()
            ),
        );
    }
    if m.levels > 12 {
        return fail(
            "model.levels",
            format!("at most 12 coarsenings, got {}", m.levels),
        );
    }
    if s.shape.max_influences > 16 {
        return fail(
            "shape.max_influences",
            format!("must lie in 1..=16, got {}", s.shape.max_influences),
        );
    }
    if s.shape.rigid_ratio <= 1.0 {
        return fail(
            "shape.rigid_ratio",
            format!("must be > 1, got {}", s.shape.rigid_ratio),
        );
    }
    for (i, p) in s.pins.iter().enumerate() {
        if p.frame >= s.frames.len() {
            return fail(
                format!("pin[{i}].frame"),
                format!(
                    "frame {} does not exist: the scene defines {} [[frame]]",
                    p.frame,
                    s.frames.len()
                ),
            );
        }
    }
    for (i, p) in s.probes.iter().enumerate() {
        if let Some(j) = s.probes[..i].iter().position(|q| q.name == p.name) {
            return fail(
                format!("probe[{i}].name"),
                format!("probe name \"{}\" is already used by probe[{j}]", p.name),
            );
        }
    }
    Ok(())
}

fn volume(v: &VolumeSpec) -> Result<(), Fail> {
    use VolumeShape::*;
    let given: [(&str, bool); 8] = [
        ("size", v.size.is_some()),
        ("center", v.center.is_some()),
        ("radius", v.radius.is_some()),
        ("height", v.height.is_some()),
        ("axis", v.axis.is_some()),
        ("file", v.file.is_some()),
        ("voxel", v.voxel.is_some()),
        ("mesh", !v.mesh.is_empty()),
    ];
    let uses: &[&str] = match v.shape {
        Box => &["size", "voxel"],
        Sphere => &["center", "radius", "voxel"],
        Cylinder => &["center", "radius", "height", "axis", "voxel"],
        File => &["file"],
        Meshes => &["mesh", "voxel"],
    };
    for (key, present) in given {
        if present && !uses.contains(&key) {
            let why = if v.shape == File && key == "voxel" {
                " (the spacing comes from the image's ElementSpacing)".to_string()
            } else {
                format!(" (it uses {})", uses.join(", "))
            };
            return fail(
                format!("volume.{key}"),
                format!("not used by shape = \"{}\"{why}", v.shape.name()),
            );
        }
    }
    match v.shape {
        File if v.file.is_none() => {
            fail("volume.file", "shape = \"file\" needs file = \"....mhd\"")
        }
        Meshes if v.mesh.is_empty() => fail(
            "volume.mesh",
            "shape = \"meshes\" needs at least one [[volume.mesh]] path = \"...\"",
        ),
        _ => Ok(()),
    }
}
