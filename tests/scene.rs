//! Scene files: every key parses, every kind of mistake gives one line naming the
//! key and its line, procedural shapes voxelise to their analytic volume, regions
//! apply in order, and the shipped assets build.

use std::path::PathBuf;
use voxframe::scene::*;
use voxframe::Error;

const FULL: &str = r#"
name = "everything"

[volume]
shape = "cylinder"
center = [0.1, 0.2, 0.3]
radius = 0.05
height = 0.12
axis = "y"
voxel = 0.01
max_voxels = 1000000

[material]
young = 2e5
poisson = 0.35
density = 1100.0

[[material.label]]
value = 2
young = 3e9
poisson = 0.25
density = 1800.0
rigid = true

[[material.label]]
value = 5
young = 7e3

[[material.region]]
box = [[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]]
young = 4e5
label = 2

[[material.region]]
sphere = { center = [0.1, 0.2, 0.3], radius = 0.02 }
empty = true

[[material.region]]
label = 2
poisson = 0.2
density = 1500.0

[model]
kind = "hexfem"
frames = 11
frame_type = "quadratic"
blending = "linear"
integration_points = "voxels"
strain = "corotational"
law = "mooney_rivlin"
levels = 2
budget_ms = 16.5
target_error = 0.01
volume_stiffness = 1e4

[shape]
kind = "harmonic"
subdivisions = 3
max_influences = 6
distance = "fast_marching"
lloyd_iterations = 7
rigid_ratio = 50.0

[[frame]]
point = [0.1, 0.2, 0.3]

[[frame]]
point = [0.1, 0.25, 0.3]

[[pin]]
label = 2
frame = 1

[[pin]]
box = [[0.0, 0.0, 0.0], [0.05, 0.05, 0.05]]
frame = 0

[solver]
mode = "static"
dt = 0.005
steps = 17
gravity = [0.0, 0.0, -9.8]
rayleigh_mass = 0.1
rayleigh_stiffness = 0.02
cg_iterations = 300
cg_tolerance = 1e-8
newton_iterations = 9
load_steps = 4
residual_tolerance = 1e-7
every = 5

[surface]
file = "skin.obj"
smooth_iterations = 3

[[fixed]]
box = [[0.0, 0.0, 0.0], [1.0, 0.15, 1.0]]

[[fixed]]
sphere = { center = [0.1, 0.2, 0.3], radius = 0.01 }

[[fixed]]
label = 5

[[load]]
box = [[0.0, 0.25, 0.0], [1.0, 0.3, 1.0]]
force = [1.0, -2.0, 3.0]

[[probe]]
name = "top"
point = [0.1, 0.26, 0.3]

[[probe]]
point = [0.1, 0.2, 0.3]
"#;

#[test]
fn every_example_key_parses() {
    let s = Scene::from_str(FULL, "full.toml").unwrap();
    assert_eq!(s.name, "everything");
    let v = &s.volume;
    assert_eq!(v.shape, VolumeShape::Cylinder);
    assert_eq!(v.center(), [0.1, 0.2, 0.3]);
    assert_eq!((v.radius(), v.height(), v.axis()), (0.05, 0.12, Axis::Y));
    assert_eq!((v.voxel(), v.max_voxels), (0.01, 1_000_000));
    let m = &s.material;
    assert_eq!((m.young, m.poisson, m.density), (2e5, 0.35, 1100.0));
    assert_eq!(m.label.len(), 2);
    assert_eq!(m.of_label(2).young, 3e9);
    assert_eq!(m.of_label(5).young, 7e3);
    assert_eq!(m.of_label(5).poisson, 0.35, "gaps come from [material]");
    assert_eq!(m.of_label(9), m.default_material());
    assert_eq!(m.rigid_labels(), vec![2]);
    assert_eq!(m.region.len(), 3);
    assert_eq!(m.region[0].assign_label, Some(2));
    assert_eq!(m.region[0].young, Some(4e5));
    assert!(matches!(m.region[0].region, Region::Box { .. }));
    assert!(m.region[1].empty);
    assert!(matches!(m.region[1].region, Region::Sphere { radius, .. } if radius == 0.02));
    assert_eq!(m.region[2].region, Region::Label(2));
    assert_eq!(m.region[2].assign_label, None);
    assert_eq!(
        (m.region[2].poisson, m.region[2].density),
        (Some(0.2), Some(1500.0))
    );
    let md = &s.model;
    assert_eq!(md.kind, ModelKind::Hexfem);
    assert_eq!(md.frames, 11);
    assert_eq!(md.frame_type, FrameType::Quadratic);
    assert_eq!(md.blending, Blending::Linear);
    assert_eq!(md.integration_points, IntegrationPoints::Voxels);
    assert_eq!(md.strain, Some(StrainMeasure::Corotational));
    assert_eq!(md.law, MaterialLaw::MooneyRivlin);
    assert_eq!(md.levels, 2);
    assert_eq!(
        (md.budget_ms, md.target_error, md.volume_stiffness),
        (Some(16.5), Some(0.01), Some(1e4))
    );
    let sh = &s.shape;
    assert_eq!(sh.kind, ShapeKind::Harmonic);
    assert_eq!(
        (sh.subdivisions, sh.max_influences, sh.lloyd_iterations),
        (3, 6, 7)
    );
    assert_eq!(sh.distance, DistanceMethod::FastMarching);
    assert_eq!(sh.rigid_ratio, 50.0);
    assert_eq!(s.frames.len(), 2);
    assert_eq!(s.frames[1].point, [0.1, 0.25, 0.3]);
    assert_eq!(
        s.pins[0],
        Pin {
            region: Region::Label(2),
            frame: 1
        }
    );
    assert_eq!(s.pins[1].frame, 0);
    let so = &s.solver;
    assert_eq!(so.mode, SolverMode::Static);
    assert_eq!((so.dt, so.steps, so.gravity), (0.005, 17, [0.0, 0.0, -9.8]));
    assert_eq!((so.rayleigh_mass, so.rayleigh_stiffness), (0.1, 0.02));
    assert_eq!((so.cg_iterations, so.cg_tolerance), (300, 1e-8));
    assert_eq!(
        (
            so.newton_iterations,
            so.load_steps,
            so.residual_tolerance,
            so.every
        ),
        (9, 4, 1e-7, 5)
    );
    assert_eq!(s.surface.file, Some(PathBuf::from("skin.obj")));
    assert_eq!(s.surface.smooth_iterations, 3);
    assert_eq!(s.fixed.len(), 3);
    assert_eq!(
        s.fixed[0],
        Region::Box {
            min: [0.0; 3],
            max: [1.0, 0.15, 1.0]
        }
    );
    assert_eq!(s.fixed[2], Region::Label(5));
    assert_eq!(s.loads[0].force, [1.0, -2.0, 3.0]);
    assert_eq!(s.probes[0].name, "top");
    assert_eq!(s.probes[1].name, "probe1", "unnamed probes are numbered");

    // Defaults: only [volume] given.
    let d = Scene::from_str("[volume]\n", "d.toml").unwrap();
    assert_eq!(d.name, "d");
    assert_eq!(d.volume.shape, VolumeShape::Box);
    assert_eq!(d.model, ModelSpec::default());
    assert_eq!(d.solver, SolverSpec::default());
    assert_eq!(d.model.integration_points, IntegrationPoints::Voxels);
    // The measured frame defaults (docs/bench/frames_accuracy.md).
    assert_eq!(d.model.strain_or_default(), StrainMeasure::Corotational);
    assert!(d.model.enhanced_or_default(), "both backends have EAS");
    assert_eq!(d.shape.kind, ShapeKind::Border);
    assert_eq!(d.shape.placement, Placement::Medial);
    assert_eq!(d.solver.gravity, [0.0, -9.81, 0.0]);
    let s2 = Scene::from_str("[volume]\n[model]\nintegration_points = 33\nblending = \"dual_quaternion\"\nframe_type = \"rigid\"\nlaw = \"neo_hookean\"\n", "x").unwrap();
    assert_eq!(s2.model.integration_points, IntegrationPoints::Count(33));
    assert_eq!(s2.model.law, MaterialLaw::NeoHookean);
}

/// Parses `text` expecting an error; returns (line, key, msg) and checks one line.
fn fail(text: &str) -> (usize, String, String) {
    match Scene::from_str(text, "t.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let shown = e.to_string();
            assert!(!shown.contains('\n'), "error is not one line: {shown:?}");
            match e {
                Error::Scene {
                    file,
                    line,
                    key,
                    msg,
                } => {
                    assert_eq!(file, "t.toml");
                    assert!(
                        shown.starts_with(&format!("t.toml:{line}: {key}: ")),
                        "{shown}"
                    );
                    (line, key, msg)
                }
                other => panic!("not a scene error: {other}"),
            }
        }
    }
}

#[test]
fn unknown_key_names_key_and_line() {
    let (line, key, msg) = fail("[volume]\nshape = \"box\"\n\n[material]\nyoung = 1e5\nyung = 3\n");
    assert_eq!((line, key.as_str()), (6, "material.yung"));
    assert!(msg.contains("unknown field `yung`"), "{msg}");
    let (line, key, _) = fail(
        "[volume]\n[solver]\ndt = 0.1\n[[fixed]]\nbox = [[0,0,0],[1,1,1]]\n[[fixed]]\nbx = 1\n",
    );
    assert_eq!((line, key.as_str()), (7, "fixed[1].bx"));
    let (line, key, _) = fail("[volume]\n[[volume.mesh]]\npath = \"a.obj\"\ncolour = 3\n");
    assert_eq!((line, key.as_str()), (4, "volume.mesh[0].colour"));
    let (line, key, _) = fail("[volume]\n[solvr]\n");
    assert_eq!((line, key.as_str()), (2, "solvr"));
}

#[test]
fn wrong_type_names_key_and_line() {
    let (line, key, msg) = fail("[volume]\nvoxel = 0.01\n\n[solver]\nsteps = \"many\"\n");
    assert_eq!((line, key.as_str()), (5, "solver.steps"));
    assert!(msg.contains("invalid type"), "{msg}");
    let (line, key, _) = fail("[volume]\nsize = [0.1, 0.2]\n");
    assert_eq!((line, key.as_str()), (2, "volume.size"));
    let (line, key, msg) = fail("[volume]\n[model]\nlaw = \"rubber\"\n");
    assert_eq!((line, key.as_str()), (3, "model.law"));
    assert!(msg.contains("neo_hookean"), "lists the variants: {msg}");
    let (_, key, _) = fail("[volume]\n[model]\nintegration_points = \"many\"\n");
    assert_eq!(key, "model.integration_points");
    let (line, key, _) = fail("[volume]\nshape = \"box\"\n[[fixed]]\nbox = [[0, 0, 0], [1, 1, 1]]\n[[fixed]]\nbox = [[0, 0, 0], [1, \"a\", 1]]\n");
    assert_eq!(line, 6);
    assert!(key.starts_with("fixed[1].box"), "{key}");
}

#[test]
fn bad_values_are_refused_at_parse_time() {
    let (line, key, msg) =
        fail("[volume]\nshape = \"box\"\n\n[material]\npoisson = 0.3\nyoung = 0\n");
    assert_eq!((line, key.as_str()), (6, "material.young"));
    assert!(
        msg.contains("Young's modulus") && msg.contains("> 0"),
        "{msg}"
    );
    let (line, key, msg) = fail("[volume]\n[material]\npoisson = 0.5\n");
    assert_eq!((line, key.as_str()), (3, "material.poisson"));
    assert!(msg.contains("(-1, 0.5)"), "{msg}");
    let (_, key, _) = fail("[volume]\n[material]\nyoung = nan\n");
    assert_eq!(key, "material.young");
    let (_, key, _) = fail("[volume]\n[material]\npoisson = -1.0\n");
    assert_eq!(key, "material.poisson");
    let (line, key, _) = fail(
        "[volume]\n[[material.label]]\nvalue = 1\n[[material.label]]\nvalue = 2\ndensity = -3\n",
    );
    assert_eq!((line, key.as_str()), (6, "material.label[1].density"));
    let (line, key, _) = fail("[volume]\nvoxel = 0.0\n");
    assert_eq!((line, key.as_str()), (2, "volume.voxel"));
    let (_, key, _) = fail("[volume]\nvoxel = -0.01\n");
    assert_eq!(key, "volume.voxel");
    let (_, key, _) = fail("[volume]\nsize = [0.1, 0.0, 0.1]\n");
    assert_eq!(key, "volume.size");
    let (_, key, _) = fail("[volume]\nshape = \"sphere\"\nradius = -1\n");
    assert_eq!(key, "volume.radius");
    let (line, key, _) = fail("[volume]\n[solver]\nmode = \"dynamic\"\nsteps = 0\n");
    assert_eq!((line, key.as_str()), (4, "solver.steps"));
    let (_, key, _) = fail("[volume]\n[solver]\ndt = 0\n");
    assert_eq!(key, "solver.dt");
    let (_, key, _) = fail("[volume]\n[solver]\ncg_tolerance = -1e-6\n");
    assert_eq!(key, "solver.cg_tolerance");
    let (_, key, _) = fail("[volume]\n[solver]\nrayleigh_mass = -0.1\n");
    assert_eq!(key, "solver.rayleigh_mass");
    let (_, key, _) = fail("[volume]\n[model]\nframes = 0\n");
    assert_eq!(key, "model.frames");
    let (_, key, _) = fail("[volume]\n[model]\nintegration_points = 0\n");
    assert_eq!(key, "model.integration_points");
    let (_, key, _) = fail("[volume]\n[model]\nbudget_ms = -3.0\n");
    assert_eq!(key, "model.budget_ms");
    // An inverted box, in the second [[fixed]]: the key path and its own line.
    let (line, key, msg) = fail("[volume]\n[[fixed]]\nbox = [[0, 0, 0], [1, 1, 1]]\n\n[[fixed]]\nbox = [[0, 0, 0], [1, -1, 1]]\n");
    assert_eq!((line, key.as_str()), (6, "fixed[1].box"));
    assert!(msg.contains("min < max"), "{msg}");
    let (line, key, _) = fail(
        "[volume]\n[[load]]\nforce = [0, 0, 1]\nsphere = { center = [0, 0, 0], radius = 0 }\n",
    );
    assert_eq!((line, key.as_str()), (4, "load[0].sphere.radius"));
    let (_, key, _) = fail("[volume]\n[[fixed]]\nlabel = 0\n");
    assert_eq!(key, "fixed[0].label");
}

#[test]
fn cross_key_mistakes_name_the_key() {
    let (line, key, _) = fail("[volume]\n[[fixed]]\nbox = [[0, 0, 0], [1, 1, 1]]\nsphere = { center = [0, 0, 0], radius = 1 }\n");
    assert_eq!((line, key.as_str()), (2, "fixed[0]"));
    let (_, key, msg) = fail("[volume]\n[[load]]\nforce = [0, 0, 1]\n");
    assert_eq!(key, "load[0]");
    assert!(msg.contains("box, sphere or label"), "{msg}");
    let (line, key, msg) = fail("[volume]\n[[load]]\nbox = [[0, 0, 0], [1, 1, 1]]\n");
    assert_eq!((line, key.as_str()), (2, "load[0].force"));
    assert!(msg.contains("missing field"), "{msg}");
    let (line, key, msg) = fail("name = \"x\"\n[volume]\nshape = \"box\"\nradius = 0.1\n");
    assert_eq!((line, key.as_str()), (4, "volume.radius"));
    assert!(msg.contains("not used by shape = \"box\""), "{msg}");
    let (_, key, msg) = fail("[volume]\nshape = \"file\"\nfile = \"a.mhd\"\nvoxel = 0.01\n");
    assert_eq!(key, "volume.voxel");
    assert!(msg.contains("ElementSpacing"), "{msg}");
    let (line, key, _) = fail("[volume]\nshape = \"file\"\n");
    assert_eq!((line, key.as_str()), (1, "volume.file"));
    let (_, key, _) = fail("[volume]\nshape = \"meshes\"\n");
    assert_eq!(key, "volume.mesh");
    let (line, key, msg) =
        fail("[volume]\n[[frame]]\npoint = [0, 0, 0]\n[[pin]]\nlabel = 1\nframe = 1\n");
    assert_eq!((line, key.as_str()), (6, "pin[0].frame"));
    assert!(msg.contains("frame 1 does not exist"), "{msg}");
    let (line, key, _) =
        fail("[volume]\n[[material.label]]\nvalue = 3\n[[material.label]]\nvalue = 3\n");
    assert_eq!((line, key.as_str()), (5, "material.label[1].value"));
    let (_, key, _) = fail("[volume]\n[model]\nblending = \"dual_quaternion\"\n");
    assert_eq!(key, "model.blending");
    let (_, key, _) = fail("[volume]\n[[material.region]]\nbox = [[0, 0, 0], [1, 1, 1]]\n");
    assert_eq!(key, "material.region[0]");
    let (_, key, _) = fail("[volume]\n[[material.region]]\nlabel = 1\nempty = true\nyoung = 3.0\n");
    assert_eq!(key, "material.region[0]");
    let (_, key, _) = fail("[volume]\n[[probe]]\nname = \"a\"\npoint = [0, 0, 0]\n[[probe]]\nname = \"a\"\npoint = [1, 0, 0]\n");
    assert_eq!(key, "probe[1].name");
    let (line, key, msg) = fail("name = \"no volume\"\n");
    assert_eq!(key, "volume");
    assert!(msg.contains("missing field `volume`"), "{msg}");
    assert_eq!(line, 1);
    let (line, _, _) = fail("[volume]\nshape = \"box\"\nsize = [0.1, 0.1,, 0.1]\n[model]\n");
    assert_eq!(line, 3, "TOML syntax errors point at their line");
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("voxframe-scene-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn missing_files_name_the_key_and_line() {
    let dir = tmpdir("missing");
    let p = dir.join("knee.toml");
    std::fs::write(
        &p,
        "name = \"knee\"\n\n[volume]\nshape = \"file\"\nfile = \"knee.mhd\"\n",
    )
    .unwrap();
    let e = Scene::from_file(&p).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:5: volume.file: no such file", p.display())),
        "{e}"
    );
    assert!(e.contains("knee.mhd"), "{e}");
    // From text, the check happens when building.
    let s = Scene::from_str(
        "[volume]\nshape = \"meshes\"\n[[volume.mesh]]\npath = \"/nonexistent/a.obj\"\n",
        "m.toml",
    )
    .unwrap();
    let e = s.build_grid().unwrap_err().to_string();
    assert!(e.starts_with("m.toml:4: volume.mesh[0].path: "), "{e}");
    assert!(e.contains("/nonexistent/a.obj"), "{e}");
    let p2 = dir.join("s.toml");
    std::fs::write(&p2, "[volume]\n[surface]\nfile = \"skin.obj\"\n").unwrap();
    let e = Scene::from_file(&p2).unwrap_err().to_string();
    assert!(e.contains(":3: surface.file: no such file"), "{e}");
    let e = Scene::from_file(dir.join("absent.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.toml"), "{e}");
}

/// Counts a procedural scene's material voxels; checks the one-voxel empty margin.
fn build(text: &str) -> voxframe::voxel::VoxelGrid {
    let g = Scene::from_str(text, "p.toml")
        .unwrap()
        .build_grid()
        .unwrap();
    let [nx, ny, nz] = g.dims;
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i);
        if x == 0 || y == 0 || z == 0 || x == nx - 1 || y == ny - 1 || z == nz - 1 {
            assert!(
                !g.is_material(i),
                "margin voxel {:?} is material",
                [x, y, z]
            );
        }
    }
    for a in 0..3 {
        // ...and exactly one: the next layer in has material.
        let touches = (0..g.len()).any(|i| g.is_material(i) && g.coords(i)[a] == 1);
        let touches_hi = (0..g.len()).any(|i| g.is_material(i) && g.coords(i)[a] == g.dims[a] - 2);
        assert!(
            touches && touches_hi,
            "axis {a}: margin thicker than one voxel"
        );
    }
    g
}

#[test]
fn box_voxels_match_volume_and_margin() {
    let g = build("[volume]\nshape = \"box\"\nsize = [0.13, 0.07, 0.05]\nvoxel = 0.01\n");
    assert_eq!(g.dims, [15, 9, 7]);
    assert_eq!(
        g.material_count(),
        13 * 7 * 5,
        "a box whose sides are whole voxels is exact"
    );
    assert!((g.origin[0] + 0.01).abs() < 1e-12 && (g.origin[1] + 0.01).abs() < 1e-12);
    // Min corner at the origin: the first material voxel's centre is (h/2, h/2, h/2).
    let first = (0..g.len()).find(|&i| g.is_material(i)).unwrap();
    let c = g.centre(first);
    assert!(c.iter().all(|&x| (x - 0.005).abs() < 1e-12), "{c:?}");
    assert_eq!(g.label[first], 1);
    assert_eq!(g.young[first], 1e6);
    // Sides that are not whole voxels: rounded up, centred.
    let g = build("[volume]\nsize = [0.125, 0.07, 0.05]\nvoxel = 0.01\n");
    assert_eq!(g.dims, [15, 9, 7]);
    assert_eq!(
        g.material_count(),
        13 * 7 * 5,
        "12.5 voxels of side, centred: 13 centres inside"
    );
}

#[test]
fn sphere_voxels_match_volume() {
    // r = 9.3 voxels: 4/3 pi r^3 = 3369 voxels; the centre-in test's error is a
    // surface effect of order (area * h) with cancelling signs: stated tolerance 2 %.
    let g = build(
        "[volume]\nshape = \"sphere\"\ncenter = [0.3, -0.2, 0.1]\nradius = 0.093\nvoxel = 0.01\n",
    );
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 9.3f64.powi(3);
    let n = g.material_count() as f64;
    let rel = (n - exact).abs() / exact;
    println!("sphere: {n} voxels vs {exact:.1} analytic, rel err {rel:.4}");
    assert!(rel < 0.02, "rel err {rel}");
    assert_eq!(g.dims, [21, 21, 21]);
    // Symmetric about the centre.
    let i = g.voxel_at([0.3, -0.2, 0.1]).unwrap();
    assert!(g.is_material(i));
}

#[test]
fn cylinder_voxels_match_volume() {
    for (axis, a) in [("x", 0), ("y", 1), ("z", 2)] {
        let g = build(&format!(
            "[volume]\nshape = \"cylinder\"\ncenter = [0, 0, 0]\nradius = 0.071\nheight = 0.13\naxis = \"{axis}\"\nvoxel = 0.01\n"
        ));
        let exact = std::f64::consts::PI * 7.1f64.powi(2) * 13.0;
        let n = g.material_count() as f64;
        let rel = (n - exact).abs() / exact;
        println!("cylinder {axis}: {n} voxels vs {exact:.1}, rel err {rel:.4}");
        assert!(rel < 0.02, "axis {axis}: rel err {rel}");
        assert_eq!(g.dims[a], 15, "13 voxels along the axis + margin");
        assert_eq!(g.dims[(a + 1) % 3], 17);
    }
}

#[test]
fn max_voxels_is_refused_before_allocating() {
    let e = Scene::from_str(
        "[volume]\nsize = [100.0, 100.0, 100.0]\nvoxel = 0.001\n",
        "big.toml",
    )
    .unwrap()
    .build_grid()
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("big.toml:3: volume.voxel:") && e.contains("max_voxels"),
        "{e}"
    );
    let e = Scene::from_str(
        "[volume]\nsize = [0.1, 0.1, 0.1]\nvoxel = 0.01\nmax_voxels = 1000\n",
        "b.toml",
    )
    .unwrap()
    .build_grid()
    .unwrap_err()
    .to_string();
    assert!(e.contains("12x12x12"), "{e}");
}

#[test]
fn regions_override_in_order_and_carve() {
    let text = r#"
[volume]
size = [0.1, 0.05, 0.03]
voxel = 0.01
[material]
young = 1e5
[[material.label]]
value = 4
young = 9e6
density = 3000.0
# Right half stiffer, then its top quarter overridden again; a label region
# sets the density of what carries label 4; a sphere is carved out.
[[material.region]]
box = [[0.05, 0.0, 0.0], [0.1, 0.05, 0.03]]
young = 2e5
[[material.region]]
box = [[0.075, 0.0, 0.0], [0.1, 0.05, 0.03]]
young = 3e5
poisson = 0.1
[[material.region]]
box = [[0.0, 0.0, 0.0], [0.02, 0.05, 0.03]]
label = 4
[[material.region]]
label = 4
poisson = 0.45
[[material.region]]
sphere = { center = [0.05, 0.025, 0.015], radius = 0.016 }
empty = true
"#;
    let g = Scene::from_str(text, "r.toml")
        .unwrap()
        .build_grid()
        .unwrap();
    let at = |x: f64| g.voxel_at([x, 0.005, 0.005]).unwrap();
    let e = |x: f64| g.young[at(x)];
    assert_eq!(e(0.035), 1e5);
    assert_eq!(e(0.065), 2e5);
    assert_eq!(e(0.085), 3e5, "later region wins");
    assert_eq!(g.poisson[at(0.085)], 0.1);
    assert_eq!(g.poisson[at(0.065)], 0.3, "untouched properties stay");
    // Label 4 got its table material, then the label region's override.
    let i = at(0.015);
    assert_eq!(
        (g.label[i], g.young[i], g.density[i], g.poisson[i]),
        (4, 9e6, 3000.0, 0.45)
    );
    assert_eq!(g.label[at(0.035)], 1);
    assert_eq!(
        g.poisson[at(0.035)],
        0.3,
        "label region only touches label 4"
    );
    // Carved sphere: centre voxel column at y,z centre is empty near x = 0.05.
    let c = g.voxel_at([0.045, 0.025, 0.015]).unwrap();
    assert!(!g.is_material(c));
    assert_eq!(g.label[c], 0);
    let carved = (0..g.len()).filter(|&i| {
        let p = g.centre(i);
        let d2: f64 = [0.05, 0.025, 0.015]
            .iter()
            .zip(p)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        d2 <= 0.016f64.powi(2)
    });
    assert_eq!(
        carved.clone().count(),
        20,
        "2x3x3 centres within 0.016 m, plus 2 on the x axis"
    );
    assert!(carved.into_iter().all(|i| !g.is_material(i)));
    assert_eq!(g.material_count(), 10 * 5 * 3 - 20);
}

#[test]
fn rigid_labels_become_near_rigid() {
    let text = "[volume]\nsize = [0.05, 0.02, 0.02]\nvoxel = 0.01\n[material]\nyoung = 1e4\n\
                [[material.label]]\nvalue = 2\nyoung = 2e4\nrigid = true\n\
                [[material.region]]\nbox = [[0, 0, 0], [0.02, 0.02, 0.02]]\nlabel = 2\n";
    let g = Scene::from_str(text, "r.toml")
        .unwrap()
        .build_grid()
        .unwrap();
    let i = g.voxel_at([0.005, 0.005, 0.005]).unwrap();
    assert_eq!(g.label[i], 2);
    assert_eq!(
        g.young[i],
        10.0 * 100.0 * 1e4,
        "raised to 10 x rigid_ratio x E_min"
    );
    assert_eq!(g.young[g.voxel_at([0.045, 0.005, 0.005]).unwrap()], 1e4);
}

#[test]
fn empty_volume_is_an_error() {
    let e = Scene::from_str(
        "[volume]\nsize = [0.03, 0.03, 0.03]\nvoxel = 0.01\n[[material.region]]\nbox = [[-1, -1, -1], [1, 1, 1]]\nempty = true\n",
        "e.toml",
    )
    .unwrap()
    .build_grid()
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("e.toml:1: volume:") && e.contains("no material"),
        "{e}"
    );
}

#[test]
fn every_asset_scene_parses_and_builds() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets");
    let mut seen = Vec::new();
    let mut stack = vec![dir];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "toml") {
                let s = Scene::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
                let g = s.build_grid().unwrap_or_else(|e| panic!("{e}"));
                println!(
                    "{}: {:?} grid, {} material voxels",
                    p.display(),
                    g.dims,
                    g.material_count()
                );
                seen.push((s, g));
            }
        }
    }
    let beam = seen
        .iter()
        .find(|(s, _)| s.name == "beam")
        .expect("assets/beam.toml");
    assert_eq!(beam.1.material_count(), 40 * 5 * 5);
    assert_eq!(beam.0.solver.mode, SolverMode::Static);
    assert_eq!(beam.0.probes[0].name, "tip");
    let steak = seen
        .iter()
        .find(|(s, _)| s.name == "steak")
        .expect("assets/steak.toml");
    assert_eq!(steak.1.dims, [60, 40, 12]);
    let labels: std::collections::BTreeSet<u32> = steak.1.label.iter().copied().collect();
    assert_eq!(labels.into_iter().collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    let bone = steak.1.label.iter().position(|&l| l == 3).unwrap();
    assert_eq!(steak.1.young[bone], 1.5e10);
    let knee = seen
        .iter()
        .find(|(s, _)| s.name == "knee")
        .expect("assets/knee/knee.toml");
    assert_eq!(knee.1.dims, [24, 36, 20], "22 x 34 x 18 image + margin");
    assert_eq!(knee.1.material_count(), 4416 + 1968 + 976 + 288);
    let soft = knee.1.label.iter().position(|&l| l == 4).unwrap();
    assert_eq!(
        knee.1.young[soft], 3e4,
        "unmapped label 4 takes the default material"
    );
}

#[test]
fn region_voxels_and_load_shares() {
    let text = "[volume]\nsize = [0.05, 0.02, 0.02]\nvoxel = 0.01\n\
                [[material.region]]\nbox = [[0.03, 0, 0], [0.05, 0.02, 0.02]]\ndensity = 3000.0\n\
                [[load]]\nbox = [[0.02, 0, 0], [0.05, 0.02, 0.02]]\nforce = [0, -10, 5]\n\
                [[fixed]]\nbox = [[-1, -1, -1], [0.01, 1, 1]]\n\
                [[fixed]]\nbox = [[1, 1, 1], [2, 2, 2]]\n";
    let s = Scene::from_str(text, "l.toml").unwrap();
    let g = s.build_grid().unwrap();
    assert_eq!(s.fixed[0].voxels(&g).len(), 4, "one layer of 2 x 2");
    assert!(s.fixed[1].voxels(&g).is_empty());
    let f = s.loads[0].voxel_forces(&g).unwrap();
    assert_eq!(f.len(), 12);
    let sum = f.iter().fold([0.0; 3], |a, (_, v)| {
        [a[0] + v[0], a[1] + v[1], a[2] + v[2]]
    });
    assert!(
        (sum[1] + 10.0).abs() < 1e-12 && (sum[2] - 5.0).abs() < 1e-12 && sum[0] == 0.0,
        "{sum:?}"
    );
    // Shares follow mass: a 3000 kg/m^3 voxel gets 3x a 1000 kg/m^3 one.
    let light = f.iter().find(|(i, _)| g.density[*i] == 1000.0).unwrap().1[1];
    let heavy = f.iter().find(|(i, _)| g.density[*i] == 3000.0).unwrap().1[1];
    assert!((heavy / light - 3.0).abs() < 1e-12, "{heavy} {light}");
    let empty = Load {
        region: s.fixed[1].clone(),
        force: [1.0, 0.0, 0.0],
    };
    assert!(empty.voxel_forces(&g).unwrap_err().contains("no material"));
}
