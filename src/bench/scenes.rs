//! The validation scenes of the bench, built in code as [`Scene`] values (from
//! generated TOML), each with probes, a solver mode and, where one exists, an
//! analytic solution at the probes.

use crate::error::Result;
use crate::scene::{ModelKind, Scene, StrainMeasure};
use std::fmt::Write;

/// One validation scene: the base scene the configurations modify, the finer
/// scene the hexfem reference runs on, and the analytic probe displacements.
#[derive(Clone, Debug)]
pub struct Validation {
    pub name: String,
    /// Base scene at the configurations' voxel size.
    pub scene: Scene,
    /// Same physics at the reference voxel size (finest hexfem, level 0).
    pub reference: Scene,
    /// Analytic displacement at each probe, when the scene has one.
    pub analytic: Option<Vec<[f64; 3]>>,
    /// Which reference the primary error is measured against.
    pub primary: Primary,
    /// Dynamic scenes: the error is taken after this many steps (static: 0, error
    /// after the static solve).
    pub steps: usize,
}

/// Which converged reference `error_l2` / `error_max` use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Primary {
    Analytic,
    FinestHexfem,
}

fn base(
    name: &str,
    size: [f64; 3],
    voxel: f64,
    material: &str,
    solver: &str,
    rest: &str,
) -> String {
    format!(
        "name = \"{name}\"\n[volume]\nshape = \"box\"\nsize = [{}, {}, {}]\nvoxel = {voxel}\n\
         [material]\n{material}\n\
         [model]\nkind = \"hexfem\"\nstrain = \"corotational\"\nlevels = 0\n\
         [surface]\nsmooth_iterations = 0\n\
         [solver]\n{solver}\n{rest}",
        size[0], size[1], size[2]
    )
}

fn probes(points: &[[f64; 3]]) -> String {
    let mut s = String::new();
    for (k, p) in points.iter().enumerate() {
        let _ = write!(
            s,
            "\n[[probe]]\nname = \"p{k}\"\npoint = [{}, {}, {}]\n",
            p[0], p[1], p[2]
        );
    }
    s
}

/// Static solver keys shared by the static scenes: tight residual, a CG budget
/// large enough for the finest reference.
const STATIC_SOLVER: &str =
    "mode = \"static\"\ndt = 0.01\nload_steps = 1\nnewton_iterations = 30\n\
     residual_tolerance = 1e-7\ncg_iterations = 4000\ncg_tolerance = 1e-6\nrayleigh_mass = 1.0";

/// Cantilever 0.8 × 0.1 × 0.1 m, E = 5e7 Pa, ν = 0.3, ρ = 1000, clamped over
/// `x ≤ clamp` (the first voxel layer of the coarse size), under gravity −y.
/// Analytic: Timoshenko beam clamped at `x = clamp`.
pub fn cantilever(voxel: f64, ref_voxel: f64) -> Result<Validation> {
    let (l, b, e, nu, rho, g) = (0.8, 0.1, 5e7, 0.3, 1000.0, 9.81);
    let clamp = voxel.max(ref_voxel);
    let xs = [0.2, 0.4, 0.6, 0.78];
    let pts: Vec<[f64; 3]> = xs.iter().map(|&x| [x, 0.05, 0.05]).collect();
    let text = |h: f64| {
        base(
            "cantilever",
            [l, b, b],
            h,
            &format!("young = {e}\npoisson = {nu}\ndensity = {rho}"),
            &format!("{STATIC_SOLVER}\ngravity = [0.0, -{g}, 0.0]"),
            &format!(
                "[[fixed]]\nbox = [[0.0, 0.0, 0.0], [{clamp}, {b}, {b}]]\n{}",
                probes(&pts)
            ),
        )
    };
    // Timoshenko: bending + shear deflection of a uniformly loaded cantilever of
    // free length L' = l − clamp, shear coefficient κ = 10(1+ν)/(12+11ν) (rectangle).
    let lf = l - clamp;
    let q = rho * g * b * b;
    let ei = e * b.powi(4) / 12.0;
    let kga = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu) * e / (2.0 * (1.0 + nu)) * b * b;
    let analytic = xs
        .iter()
        .map(|&x| {
            let s = x - clamp;
            let w = q / (24.0 * ei) * (s.powi(4) - 4.0 * lf * s.powi(3) + 6.0 * lf * lf * s * s)
                + q / kga * (lf * s - s * s / 2.0);
            [0.0, -w, 0.0]
        })
        .collect();
    Ok(Validation {
        name: "cantilever".into(),
        scene: Scene::from_str(&text(voxel), "<bench cantilever>")?,
        reference: Scene::from_str(&text(ref_voxel), "<bench cantilever ref>")?,
        analytic: Some(analytic),
        primary: Primary::FinestHexfem,
        steps: 0,
    })
}

/// Young's modulus slabs along x: one `[[material.region]]` per voxel column,
/// each of the harmonic mean of `young` over the column, `h / ∫ dx/E`. The
/// series compliance along x, what a plate in traction measures, is then the
/// same at every voxel size: a column that straddles a material border is
/// neither all one nor all the other, so the scene and its finer reference
/// describe one plate (sampled at the column centres, the rigid middle third
/// of the 0.2 m plate was 6 cm long at 1 cm voxels and 7 cm at 5 mm ones, and
/// that alone put level-0 hexfem 9.9 % off its reference).
fn slabs(l: f64, size: [f64; 3], voxel: f64, young: impl Fn(f64) -> f64) -> String {
    let n = (l / voxel).round() as usize;
    let mut s = String::new();
    for i in 0..n {
        let (x0, x1) = (i as f64 * voxel, (i + 1) as f64 * voxel);
        let _ = write!(
            s,
            "\n[[material.region]]\nbox = [[{x0}, 0.0, 0.0], [{x1}, {}, {}]]\nyoung = {:.6e}\n",
            size[1],
            size[2],
            (x1 - x0) / integrate_compliance(&young, x0, x1)
        );
    }
    s
}

/// Heterogeneous plate in traction (after thesis fig. 6.2): 0.2 × 0.1 × 0.02 m,
/// E falling linearly from 1e6 to 1e5 Pa along x, ν = 0.3, clamped at x = 0,
/// 2 N traction on the far end, no gravity. With `rigid_middle` the middle third
/// is near-rigid (E = 1e9). The 1-D estimate `u(x) = σ ∫ dx/E` is reported as
/// the analytic column (it ignores the clamp's lateral constraint).
pub fn plate(voxel: f64, ref_voxel: f64, rigid_middle: bool) -> Result<Validation> {
    let pts: Vec<[f64; 3]> = [0.05, 0.1, 0.15, 0.185]
        .iter()
        .flat_map(|&x| [[x, 0.05, 0.01], [x, 0.02, 0.01]])
        .collect();
    plate_sized([0.2, 0.1, 0.02], &pts, voxel, ref_voxel, rigid_middle)
}

/// [`plate`] of another size, probed at `pts` (the same moduli along the
/// length, clamp and 2 N traction).
pub fn plate_sized(
    size: [f64; 3],
    pts: &[[f64; 3]],
    voxel: f64,
    ref_voxel: f64,
    rigid_middle: bool,
) -> Result<Validation> {
    let l = size[0];
    let force = 2.0;
    let young = move |x: f64| {
        if rigid_middle && x > l / 3.0 && x < 2.0 * l / 3.0 {
            1e9
        } else {
            1e6 - 9e5 * x / l
        }
    };
    let clamp = voxel.max(ref_voxel);
    let name = if rigid_middle {
        "plate_rigid_middle"
    } else {
        "plate"
    };
    let text = |h: f64| {
        let load_x = l - h.max(voxel);
        base(
            name,
            size,
            h,
            &format!(
                "young = 1e6\npoisson = 0.3\ndensity = 1000.0\n{}",
                slabs(l, size, h, young)
            ),
            &format!("{STATIC_SOLVER}\ngravity = [0.0, 0.0, 0.0]"),
            &format!(
                "[[fixed]]\nbox = [[0.0, 0.0, 0.0], [{clamp}, {}, {}]]\n\
                 [[load]]\nbox = [[{load_x}, 0.0, 0.0], [{l}, {}, {}]]\nforce = [{force}, 0.0, 0.0]\n{}",
                size[1],
                size[2],
                size[1],
                size[2],
                probes(pts)
            ),
        )
    };
    let sigma = force / (size[1] * size[2]);
    let analytic = pts
        .iter()
        .map(|p| [sigma * integrate_compliance(&young, clamp, p[0]), 0.0, 0.0])
        .collect();
    Ok(Validation {
        name: name.into(),
        scene: Scene::from_str(&text(voxel), "<bench plate>")?,
        reference: Scene::from_str(&text(ref_voxel), "<bench plate ref>")?,
        analytic: Some(analytic),
        primary: Primary::FinestHexfem,
        steps: 0,
    })
}

/// `∫_a^b dx / E(x)` by the midpoint rule on 4000 intervals.
fn integrate_compliance(e: &impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let n = 4000;
    let dx = (b - a) / n as f64;
    (0..n).map(|i| dx / e(a + (i as f64 + 0.5) * dx)).sum()
}

/// Three-material bar 0.3 × 0.03 × 0.03 m, thirds of E = 1e5, 1e6, 2e5 Pa,
/// ν = 0 (so uniaxial stress is the exact 3-D solution), clamped at x = 0, end
/// traction 0.09 N. Analytic: `u(x) = σ ∫ dx / E`.
pub fn three_material_bar(voxel: f64, ref_voxel: f64) -> Result<Validation> {
    let size = [0.3, 0.03, 0.03];
    let l = size[0];
    let force = 0.09;
    let young = move |x: f64| {
        if x < l / 3.0 {
            1e5
        } else if x < 2.0 * l / 3.0 {
            1e6
        } else {
            2e5
        }
    };
    let clamp = voxel.max(ref_voxel);
    let load_x = l - voxel.max(ref_voxel);
    let xs = [0.05, 0.1, 0.15, 0.2, 0.25, 0.28];
    let pts: Vec<[f64; 3]> = xs.iter().map(|&x| [x, 0.015, 0.015]).collect();
    let mat = "young = 1e5\npoisson = 0.0\ndensity = 1000.0\n\
         [[material.region]]\nbox = [[0.1, 0.0, 0.0], [0.2, 0.03, 0.03]]\nyoung = 1e6\n\
         [[material.region]]\nbox = [[0.2, 0.0, 0.0], [0.3, 0.03, 0.03]]\nyoung = 2e5\n";
    let text = |h: f64| {
        base(
            "three_material_bar",
            size,
            h,
            mat,
            &format!("{STATIC_SOLVER}\ngravity = [0.0, 0.0, 0.0]"),
            &format!(
                "[[fixed]]\nbox = [[0.0, 0.0, 0.0], [{clamp}, 0.03, 0.03]]\n\
                 [[load]]\nbox = [[{load_x}, 0.0, 0.0], [{l}, 0.03, 0.03]]\nforce = [{force}, 0.0, 0.0]\n{}",
                probes(&pts)
            ),
        )
    };
    let sigma = force / (size[1] * size[2]);
    let analytic = pts
        .iter()
        .map(|p| [sigma * integrate_compliance(&young, clamp, p[0]), 0.0, 0.0])
        .collect();
    Ok(Validation {
        name: "three_material_bar".into(),
        scene: Scene::from_str(&text(voxel), "<bench bar>")?,
        reference: Scene::from_str(&text(ref_voxel), "<bench bar ref>")?,
        analytic: Some(analytic),
        primary: Primary::Analytic,
        steps: 0,
    })
}

/// The steak (assets/steak.toml), held by the bone under gravity, dynamic: error after
/// `steps` steps against the finest hexfem run for the same steps.
pub fn steak(voxel: f64, ref_voxel: f64, steps: usize) -> Result<Validation> {
    let at = |h: f64| -> Result<Scene> {
        let mut s = Scene::from_str(crate::app::DEMO_SCENE, "<bench steak>")?;
        s.volume.voxel = Some(h);
        s.model.kind = ModelKind::Hexfem;
        s.model.strain = Some(StrainMeasure::Corotational);
        s.model.levels = 0;
        s.surface.smooth_iterations = 0;
        s.solver.cg_iterations = 2000;
        s.solver.steps = steps as u32;
        Ok(s)
    };
    Ok(Validation {
        name: "steak".into(),
        scene: at(voxel)?,
        reference: at(ref_voxel)?,
        analytic: None,
        primary: Primary::FinestHexfem,
        steps,
    })
}

/// The bench's scenes at quick or full sizes.
pub fn all(quick: bool) -> Result<Vec<Validation>> {
    let (c, p, b, s, st) = if quick {
        (
            (0.02, 0.01),
            (0.01, 0.005),
            (0.01, 0.005),
            (0.008, 0.008),
            12,
        )
    } else {
        (
            (0.02, 0.00667),
            (0.01, 0.0025),
            (0.01, 0.0025),
            (0.008, 0.004),
            30,
        )
    };
    Ok(vec![
        cantilever(c.0, c.1)?,
        plate(p.0, p.1, false)?,
        plate(p.0, p.1, true)?,
        three_material_bar(b.0, b.1)?,
        steak(s.0, s.1, st)?,
    ])
}
