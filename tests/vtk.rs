//! `--vtk` (issue 18, item 5): the files are read back and compared with what
//! the run computed: the voxel maps, the surfaces of report and OBJ, the hexfem
//! displacement, the time series; von Mises stress against a closed form.

use std::path::{Path, PathBuf};
use voxframe::app::{self, RunOptions};
use voxframe::fem::{HexModel, HexParams};
use voxframe::gpu::Exec;
use voxframe::scene::Scene;
use voxframe::vtk::{self, read_array};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("voxframe-vtk-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const BEAM: &str = "name = \"beam\"\n[volume]\nshape = \"box\"\nsize = [0.05, 0.02, 0.02]\nvoxel = 0.01\n\
[material]\nyoung = 1e6\n[[material.region]]\nbox = [[0.0, 0.0, 0.0], [0.02, 0.02, 0.02]]\nyoung = 3e6\n\
[model]\nkind = \"hexfem\"\n[solver]\nmode = \"dynamic\"\ndt = 0.01\nsteps = 4\nevery = 2\n\
[[fixed]]\nbox = [[0.0, 0.0, 0.0], [0.01, 0.02, 0.02]]\n[[probe]]\nname = \"tip\"\npoint = [0.045, 0.01, 0.01]\n";

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + y.abs()),
            "{what}[{i}]: {x} vs {y}"
        );
    }
}

fn obj_positions(p: &Path) -> Vec<f64> {
    let m = voxframe::mesh::load::parse_obj(&read(p), "x").unwrap();
    m.positions.iter().flatten().map(|&v| v as f64).collect()
}

#[test]
fn run_vtk_files_read_back() {
    let d = tmp("run");
    let scene = Scene::from_str(BEAM, "beam.toml").unwrap();
    let opts = RunOptions {
        vtk: true,
        ..Default::default()
    };
    let report = app::run(&scene, &d, &Exec::Cpu, &opts).unwrap();
    // maps.vti: every map, cell data over the whole grid.
    let g = scene.build_grid().unwrap();
    let vti = read(&d.join("maps.vti"));
    let ext = format!(
        "WholeExtent=\"0 {} 0 {} 0 {}\"",
        g.dims[0], g.dims[1], g.dims[2]
    );
    assert!(vti.contains(&ext), "{ext}");
    let young: Vec<f64> = g.young.iter().map(|&v| v as f64).collect();
    close(&read_array(&vti, "young").unwrap(), &young, 1e-6, "young");
    let label: Vec<f64> = g.label.iter().map(|&v| v as f64).collect();
    assert_eq!(read_array(&vti, "label").unwrap(), label);
    for k in ["density", "poisson", "lambda", "mu", "compliance"] {
        assert_eq!(read_array(&vti, k).unwrap().len(), g.len(), "{k}");
    }
    // The final surface: points are the OBJ's, displacement = final - rest.
    let vtp = read(&d.join("surface_00004.vtp"));
    let fin = obj_positions(&d.join("surface_final.obj"));
    let rest = obj_positions(&d.join("surface_rest.obj"));
    close(&read_array(&vtp, "Points").unwrap(), &fin, 1e-6, "points");
    let disp: Vec<f64> = fin.iter().zip(&rest).map(|(a, b)| a - b).collect();
    let got = read_array(&vtp, "displacement").unwrap();
    close(&got, &disp, 1e-5, "surface displacement");
    assert!(got.iter().any(|v| v.abs() > 1e-6), "nothing moved");
    assert_eq!(read_array(&vtp, "label").unwrap().len(), fin.len() / 3);
    // The hexahedra: the tip node's displacement is the probe's (a node there).
    let vtu = read(&d.join("mesh_00004.vtu"));
    let pts = read_array(&vtu, "Points").unwrap();
    let du = read_array(&vtu, "displacement").unwrap();
    let conn = read_array(&vtu, "connectivity").unwrap();
    assert_eq!(pts.len(), du.len());
    assert!(conn.iter().all(|&i| (i as usize) < pts.len() / 3));
    assert!(read_array(&vtu, "types")
        .unwrap()
        .iter()
        .all(|&t| t == 12.0));
    let vm = read_array(&vtu, "von_mises").unwrap();
    assert_eq!(vm.len(), conn.len() / 8);
    assert!(vm.iter().all(|v| v.is_finite() && *v >= 0.0) && vm.iter().any(|v| *v > 0.0));
    let tip = report.probes[0].displacement;
    let p = scene.probes[0].point;
    let near = (0..pts.len() / 3)
        .filter(|&n| (0..3).all(|a| (pts[3 * n + a] - p[a]).abs() <= 0.0051))
        .collect::<Vec<_>>();
    assert!(!near.is_empty());
    let mean_y = near.iter().map(|&n| du[3 * n + 1]).sum::<f64>() / near.len() as f64;
    assert!(
        (mean_y - tip[1]).abs() <= 0.05 * tip[1].abs(),
        "{mean_y} vs {}",
        tip[1]
    );
    // series.pvd: steps 0, 2 and 4 at k dt, each a surface and a mesh.
    let pvd = read(&d.join("series.pvd"));
    for (t, f) in [
        (0.0, "surface_00000.vtp"),
        (0.02, "mesh_00002.vtu"),
        (0.04, "surface_00004.vtp"),
    ] {
        assert!(pvd.contains(&format!("timestep=\"{t}\"")), "{t}");
        assert!(
            pvd.contains(&format!("file=\"{f}\"")) && d.join(f).is_file(),
            "{f}"
        );
    }
    assert_eq!(pvd.matches("<DataSet").count(), 6);
}

#[test]
fn prepare_vtk_has_shape_fields() {
    let d = tmp("prepare");
    let text = BEAM.replace(
        "kind = \"hexfem\"",
        "kind = \"frames\"\nframes = 3\nframe_type = \"rigid\"",
    );
    let scene = Scene::from_str(&text, "beam.toml").unwrap();
    app::prepare_with(&scene, &d, &Exec::Cpu, true).unwrap();
    let vti = read(&d.join("maps.vti"));
    let g = scene.build_grid().unwrap();
    for k in [
        "young",
        "label",
        "distance",
        "cells",
        "weight_0",
        "weight_gradient_norm",
    ] {
        assert_eq!(read_array(&vti, k).map(|v| v.len()), Some(g.len()), "{k}");
    }
    // One weight per frame, each the one prepare wrote as MetaImage.
    let frames = (0..)
        .take_while(|k| d.join(format!("weight_{k}.mhd")).is_file())
        .count();
    assert!(frames >= 2);
    assert_eq!(vti.matches("Name=\"weight_").count(), frames + 1);
    let w = voxframe::voxel::mhd_read::read(&d.join("weight_1.mhd")).unwrap();
    let w: Vec<f64> = w.data.iter().map(|&v| v as f64).collect();
    close(&read_array(&vti, "weight_1").unwrap(), &w, 1e-6, "weight_1");
    assert!(read(&d.join("series.pvd")).contains("surface_00000.vtp"));
}

/// Uniaxial strain u_x = ε x: σxx = (λ+2μ)ε, σyy = σzz = λε, so von Mises = 2με.
#[test]
fn von_mises_of_uniaxial_strain() {
    let scene = Scene::from_str(
        "[volume]\nshape = \"box\"\nsize = [0.03, 0.02, 0.02]\nvoxel = 0.01\n[material]\nyoung = 2e6\npoisson = 0.25\n",
        "u.toml",
    )
    .unwrap();
    let g = scene.build_grid().unwrap();
    let mut m = HexModel::build(&Exec::Cpu, &g, &HexParams::default()).unwrap();
    let eps = 1e-4;
    for n in 0..m.rest.len() {
        m.u[3 * n] = eps * m.rest[n][0];
    }
    let mu = 2e6 / (2.0 * 1.25);
    for e in 0..m.element_count() {
        let vm = vtk::hex::von_mises(&m, e);
        assert!(
            (vm - 2.0 * mu * eps).abs() < 1e-6 * mu * eps,
            "element {e}: {vm}"
        );
    }
}

/// The flag on the command line: `run --vtk` and `prepare --vtk`.
#[test]
fn cli_vtk_flag() {
    let d = tmp("cli");
    std::fs::write(d.join("b.toml"), BEAM).unwrap();
    for (cmd, want) in [("run", "mesh_00004.vtu"), ("prepare", "surface_00000.vtp")] {
        let out = d.join(cmd);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_voxframe"))
            .args([
                cmd,
                d.join("b.toml").to_str().unwrap(),
                "--backend",
                "cpu",
                "--vtk",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in ["maps.vti", "series.pvd", want] {
            assert!(out.join(f).is_file(), "{cmd}: {f}");
        }
    }
}
