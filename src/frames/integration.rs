//! Integration points (thesis §5.3.2): where the elastic energy is sampled.
//!
//! **Regions.** Material voxels are grouped by the set of frames that influence
//! them (weight > 0), one region per set. While fewer regions than requested
//! exist, the region whose weights a linear least-squares fit approximates
//! worst is cut in two by the plane through its centroid normal to its
//! principal axis. The fit treats each voxel as a cube on which the weight is
//! `w_v + ∇w_v·(x − x_v)`, so it uses both the voxel values and gradients and
//! stays well posed for flat regions; its error is the integrated squared
//! residual of weights and gradients over all frames of the region. When there
//! are more frame sets than requested points, every set still gets its point.
//!
//! **Points.** Each point stores its region's volume, centroid and second
//! central moments (polynomial moments of order ≤ 2, including each voxel's own
//! extent `h²/12`) and the fitted `w_i`, `∇w_i` at the centroid. Its material
//! is the volume average of the *compliance*: `E = 1 / ⟨1/E⟩` (thesis §6.1.3:
//! averaging stiffness makes soft parts too stiff); ν and ρ are averaged.
//!
//! **Samples.** The energy over a region is integrated elaston-style with the
//! F field that the fitted linear weights imply (F is affine over the region
//! for rigid/affine frames): six samples at `c ± √(3λ_k) e_k` (`λ_k`, `e_k` the
//! eigen-pairs of the second moment), each of volume `V/6`, reproduce the
//! region's moments up to order 2 exactly, so energies quadratic in position
//! (corotational strain with affine frames: bending and twisting of a region)
//! are integrated exactly; higher degrees (Green-Lagrange, quadratic frames:
//! degree 4-8) only approximately. In [`IntegrationCount::Voxels`] mode every
//! material voxel is one sample (or four, [`voxel_rule`]) with its own weights,
//! gradients and material.
//!
//! Weights are renormalised in f64 (`Σw = 1`, `Σ∇w = 0`), so a uniform affine
//! motion gives the same `F` at every sample to rounding.
//!
//! **Gradients.** By default ([`WeightGradients::FromWeights`]) `∇w` is
//! recomputed from the weight values ([`consistent_influences`]): every frame
//! of the voxel *and of its face neighbours* takes part, and face values are
//! interpolated with the voxels' compliances. The map's own gradients (the
//! shape stage differentiates only the `max_influences` frames a voxel keeps)
//! left frames that enter at the next voxel without gradient: the model's
//! energy was then not that of the field it skins, and the frame model got
//! softer as frames were added (bench, three-material bar: 25% error with 4
//! frames, 230% with 16; now 5% and 10%). [`WeightGradients::Given`] keeps
//! the map's gradients (analytic test weights).

use super::linalg::sym_eigen;
use super::{FrameType, IntegrationCount, WeightGradients};
use crate::error::{Error, Result};
use crate::material::LawParams;
use crate::shape::Weights;
use crate::voxel::VoxelGrid;
use glam::{DMat3, DVec3};
use std::collections::HashMap;

/// One integration point (region) of the points mode.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegrationPoint {
    /// Region volume (m³).
    pub volume: f64,
    /// Centroid (rest).
    pub centroid: DVec3,
    /// Second central moment per unit volume, `⟨(x−c)(x−c)ᵀ⟩`.
    pub second_moment: DMat3,
    /// Fitted influences `(frame, w, ∇w)` at the centroid.
    pub influences: Vec<(u32, f64, DVec3)>,
    /// Compliance-averaged Young's modulus, mean ν and ρ.
    pub young: f64,
    pub poisson: f64,
    pub density: f64,
    /// Voxel count and linear-fit error of the region.
    pub voxels: usize,
    pub fit_error: f64,
}

/// An energy sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub x: DVec3,
    pub volume: f64,
    pub density: f64,
    pub law: LawParams,
    /// `(frame, w, ∇w)` at `x`.
    pub influences: Vec<(u32, f64, DVec3)>,
    /// Owning integration point (or voxel index in voxels mode).
    pub owner: u32,
}

/// All samples of a model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Samples {
    pub samples: Vec<Sample>,
    /// Empty in voxels mode.
    pub points: Vec<IntegrationPoint>,
    /// Largest influence count of a sample.
    pub max_influences: usize,
    /// Mean absolute weight-fit residual over voxels (points mode; thesis §6.1.3
    /// reports ≈ 0.05).
    pub mean_fit_residual: f64,
}

/// Renormalised influences of voxel `i`: `Σw = 1`, `Σ∇w = 0` in f64.
pub fn voxel_influences(weights: &Weights, i: usize) -> Vec<(u32, f64, DVec3)> {
    let mut v: Vec<(u32, f64, DVec3)> = weights
        .of(i)
        .filter(|s| s.1 > 0.0 || s.2 != [0.0; 3])
        .map(|(f, w, g)| {
            (
                f,
                w as f64,
                DVec3::new(g[0] as f64, g[1] as f64, g[2] as f64),
            )
        })
        .collect();
    renormalise(&mut v);
    v
}

/// Influences of material voxel `i` with gradients from `source`.
pub fn influences(
    grid: &VoxelGrid,
    weights: &Weights,
    i: usize,
    source: WeightGradients,
) -> Vec<(u32, f64, DVec3)> {
    match source {
        WeightGradients::FromWeights => consistent_influences(grid, weights, i),
        WeightGradients::Given => voxel_influences(weights, i),
    }
}

/// Influences of material voxel `i` with gradients taken from the weight
/// values themselves: every frame that weighs on the voxel or on one of its
/// six face neighbours (weight 0 where absent), each gradient the difference
/// of the weight's values on the voxel's two faces along each axis, divided
/// by `h` (by `h/2` against the voxel's own value where a neighbour is empty
/// or outside, 0 when both are). A face value interpolates the two voxels'
/// weights with their compliances, `(c_j w_i + c_i w_j)/(c_i + c_j)`, the
/// value a field of continuous stress takes there (exact for weights linear in
/// compliance distance, thesis eq. 4.3); in one material it is the midpoint and
/// the gradient the central difference of [`crate::shape::gradient`].
/// Renormalised like [`voxel_influences`].
///
/// Why not the stored gradients: (1) the weight maps keep only
/// `max_influences` frames per voxel and the shape stage differentiates only
/// those, so a frame entering at the next voxel had no gradient here and
/// `F = Σ A_i G_i` missed part of the strain of the displayed field
/// `Σ w_i A_i y*`: frames slid against each other almost for free and the
/// error grew with the frame count; (2) a central difference across a
/// material interface gives the stiff voxel the soft voxel's slope (a stiff
/// voxel next to a soft one got several times its strain: too stiff).
pub fn consistent_influences(
    grid: &VoxelGrid,
    weights: &Weights,
    i: usize,
) -> Vec<(u32, f64, DVec3)> {
    let c = grid.coords(i);
    let h = grid.spacing;
    let neighbour = |a: usize, s: i64| -> Option<usize> {
        let mut p = [c[0] as i64, c[1] as i64, c[2] as i64];
        p[a] += s;
        if p[a] < 0 || p[a] >= grid.dims[a] as i64 {
            return None;
        }
        let j = grid.index(p[0] as usize, p[1] as usize, p[2] as usize);
        grid.is_material(j).then_some(j)
    };
    let nb: Vec<[Option<usize>; 2]> = (0..3)
        .map(|a| [neighbour(a, 1), neighbour(a, -1)])
        .collect();
    let own = voxel_influences(weights, i);
    let w_at = |j: usize, f: u32| -> f64 {
        let s: f64 = weights.of(j).map(|x| x.1 as f64).sum();
        weights
            .of(j)
            .find(|x| x.0 == f)
            .map_or(0.0, |x| x.1 as f64 / s.max(f64::MIN_POSITIVE))
    };
    let comp = |j: usize| 1.0 / (grid.young[j] as f64).max(f64::MIN_POSITIVE);
    let mut frames: Vec<u32> = own.iter().map(|x| x.0).collect();
    frames.extend(
        nb.iter()
            .flatten()
            .flatten()
            .flat_map(|&j| weights.of(j).filter(|s| s.1 > 0.0).map(|s| s.0)),
    );
    frames.sort_unstable();
    frames.dedup();
    let ci = comp(i);
    let mut v: Vec<(u32, f64, DVec3)> = frames
        .into_iter()
        .map(|f| {
            let wi = own.iter().find(|x| x.0 == f).map_or(0.0, |x| x.1);
            let face = |j: usize| {
                let cj = comp(j);
                (cj * wi + ci * w_at(j, f)) / (ci + cj)
            };
            let mut g = DVec3::ZERO;
            for a in 0..3 {
                g[a] = match nb[a] {
                    [Some(p), Some(m)] => (face(p) - face(m)) / h,
                    [Some(p), None] => (face(p) - wi) / (0.5 * h),
                    [None, Some(m)] => (wi - face(m)) / (0.5 * h),
                    [None, None] => 0.0,
                };
            }
            (f, wi, g)
        })
        .filter(|x| x.1 > 0.0 || x.2 != DVec3::ZERO)
        .collect();
    renormalise(&mut v);
    v
}

fn renormalise(v: &mut [(u32, f64, DVec3)]) {
    let s: f64 = v.iter().map(|x| x.1).sum();
    if s > 0.0 {
        for x in v.iter_mut() {
            x.1 /= s;
        }
    }
    let g: DVec3 = v.iter().map(|x| x.2).sum();
    for x in v.iter_mut() {
        x.2 -= g * x.1;
    }
}

fn check(grid: &VoxelGrid, weights: &Weights, frames: usize) -> Result<()> {
    let n = grid.len();
    if weights.k == 0
        || weights.frame.len() != n * weights.k
        || weights.weight.len() != n * weights.k
        || weights.gradient.len() != n * weights.k
    {
        return Err(Error::Model(format!(
            "weights do not match the grid: k={}, {} slots for {} voxels",
            weights.k,
            weights.frame.len(),
            n
        )));
    }
    if let Some(f) = weights
        .frame
        .iter()
        .find(|&&f| f != Weights::NONE && f as usize >= frames)
    {
        return Err(Error::Model(format!(
            "weights name frame {f} but there are {frames} frames"
        )));
    }
    Ok(())
}

fn law_of(e: f64, nu: f64) -> LawParams {
    LawParams::from_young(e, nu)
}

/// Offsets (in half voxels) of the per-voxel samples: the centre, or Stroud's
/// four-point degree-2 rule on the cube (`(0, ±√(2/3), −1/√3)`,
/// `(±√(2/3), 0, 1/√3)`, each `V/4`), which integrates the corotational
/// energy of affine frames exactly over each voxel (F is affine there: the
/// weights are `w + ∇w·d` with the voxel's gradient). Why: the centre alone
/// drops each voxel's own `h²/12` second moment from the bending stiffness,
/// `Σ y_c² / Σ (y_c² + h²/12)`: 6.3% too soft with 4 voxels across a beam,
/// 1.6% with 8 (docs/bench/frames_accuracy.md).
pub fn voxel_rule(per_voxel: usize) -> Result<Vec<DVec3>> {
    match per_voxel {
        1 => Ok(vec![DVec3::ZERO]),
        4 => {
            let (a, b) = ((2.0f64 / 3.0).sqrt(), 1.0 / 3.0f64.sqrt());
            Ok(vec![
                DVec3::new(0.0, a, -b),
                DVec3::new(-a, 0.0, b),
                DVec3::new(0.0, -a, -b),
                DVec3::new(a, 0.0, b),
            ])
        }
        n => Err(Error::Model(format!(
            "voxel_samples = {n}: must be 1 (voxel centre) or 4 (degree-2 rule)"
        ))),
    }
}

/// Builds the samples for `mode` (`per_voxel` samples per voxel in voxels
/// mode, [`voxel_rule`]).
pub fn build(
    grid: &VoxelGrid,
    weights: &Weights,
    frames: usize,
    _ty: FrameType,
    mode: IntegrationCount,
    gradients: WeightGradients,
    per_voxel: usize,
) -> Result<Samples> {
    check(grid, weights, frames)?;
    let mat: Vec<usize> = (0..grid.len()).filter(|&i| grid.density[i] > 0.0).collect();
    if mat.is_empty() {
        return Err(Error::Model("the voxel map has no material".into()));
    }
    let h = grid.spacing;
    let vol = h * h * h;
    let infl: Vec<Vec<(u32, f64, DVec3)>> = mat
        .iter()
        .map(|&i| influences(grid, weights, i, gradients))
        .collect();
    if let Some(k) = infl.iter().position(|v| v.is_empty()) {
        return Err(Error::Model(format!(
            "material voxel {} has no frame influence",
            mat[k]
        )));
    }
    match mode {
        IntegrationCount::Voxels => {
            let sub = voxel_rule(per_voxel)?;
            let samples: Vec<Sample> = mat
                .iter()
                .zip(&infl)
                .flat_map(|(&i, inf)| {
                    let sub = &sub;
                    let c = DVec3::from_array(grid.centre(i));
                    sub.iter().map(move |&o| {
                        let d = o * (0.5 * h);
                        Sample {
                            x: c + d,
                            volume: vol / sub.len() as f64,
                            density: grid.density[i] as f64,
                            law: law_of(grid.young[i] as f64, grid.poisson[i] as f64),
                            influences: inf.iter().map(|&(f, w, g)| (f, w + g.dot(d), g)).collect(),
                            owner: i as u32,
                        }
                    })
                })
                .collect();
            let max_influences = samples
                .iter()
                .map(|s| s.influences.len())
                .max()
                .unwrap_or(0);
            Ok(Samples {
                samples,
                points: Vec::new(),
                max_influences,
                mean_fit_residual: 0.0,
            })
        }
        IntegrationCount::Count(n) => {
            if n == 0 {
                return Err(Error::Model("integration_points must be > 0".into()));
            }
            points_mode(grid, &mat, &infl, n)
        }
    }
}

struct Region {
    members: Vec<usize>, // indices into mat
    frames: Vec<u32>,
    fit: Fit,
}

struct Fit {
    centroid: DVec3,
    cov: DMat3, // per unit volume, incl. h²/12
    infl: Vec<(u32, f64, DVec3)>,
    error: f64,
    residual_abs: f64,
}

fn fit(
    grid: &VoxelGrid,
    mat: &[usize],
    infl: &[Vec<(u32, f64, DVec3)>],
    members: &[usize],
    frames: &[u32],
) -> Fit {
    let h = grid.spacing;
    let e = h * h / 12.0;
    let n = members.len() as f64;
    let pos = |m: usize| DVec3::from_array(grid.centre(mat[m]));
    let c: DVec3 = members.iter().map(|&m| pos(m)).sum::<DVec3>() / n;
    let mut cov = DMat3::ZERO;
    for &m in members {
        let d = pos(m) - c;
        cov += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let sum_cov = cov + DMat3::IDENTITY * (e * n);
    let inv = sum_cov.inverse();
    let wget = |m: usize, f: u32| -> (f64, DVec3) {
        infl[m]
            .iter()
            .find(|x| x.0 == f)
            .map(|x| (x.1, x.2))
            .unwrap_or((0.0, DVec3::ZERO))
    };
    let mut out = Vec::with_capacity(frames.len());
    for &f in frames {
        let mut a = 0.0;
        let mut b = DVec3::ZERO;
        for &m in members {
            let (w, g) = wget(m, f);
            a += w;
            b += (pos(m) - c) * w + g * e;
        }
        a /= n;
        // Σ d (w − a) = Σ d w since Σ d = 0.
        out.push((f, a, inv * b));
    }
    renormalise(&mut out);
    let mut err = 0.0;
    let mut rabs = 0.0;
    for &m in members {
        let d = pos(m) - c;
        for &(f, a, g) in &out {
            let (w, gw) = wget(m, f);
            let r = a + g.dot(d) - w;
            err += r * r + e * (g - gw).length_squared();
            rabs += r.abs();
        }
    }
    let vol = h * h * h;
    Fit {
        centroid: c,
        cov: cov / n + DMat3::IDENTITY * e,
        infl: out,
        error: err * vol,
        residual_abs: rabs / frames.len().max(1) as f64,
    }
}

fn points_mode(
    grid: &VoxelGrid,
    mat: &[usize],
    infl: &[Vec<(u32, f64, DVec3)>],
    count: usize,
) -> Result<Samples> {
    let mut groups: HashMap<Vec<u32>, Vec<usize>> = HashMap::new();
    for (m, inf) in infl.iter().enumerate() {
        let mut key: Vec<u32> = inf.iter().filter(|x| x.1 > 0.0).map(|x| x.0).collect();
        if key.is_empty() {
            key = inf.iter().map(|x| x.0).collect();
        }
        key.sort_unstable();
        groups.entry(key).or_default().push(m);
    }
    let mut keys: Vec<Vec<u32>> = groups.keys().cloned().collect();
    keys.sort();
    let mut regions: Vec<Region> = keys
        .into_iter()
        .map(|k| {
            let members = groups.remove(&k).unwrap_or_default();
            // Fit every frame that touches the region (weights may be 0 on part of it).
            let mut frames: Vec<u32> = members
                .iter()
                .flat_map(|&m| infl[m].iter().map(|x| x.0))
                .collect();
            frames.sort_unstable();
            frames.dedup();
            let fit = fit(grid, mat, infl, &members, &frames);
            Region {
                members,
                frames,
                fit,
            }
        })
        .collect();
    while regions.len() < count {
        let Some((worst, _)) = regions
            .iter()
            .enumerate()
            .filter(|(_, r)| r.members.len() > 1)
            .max_by(|a, b| a.1.fit.error.total_cmp(&b.1.fit.error))
        else {
            break;
        };
        let r = regions.swap_remove(worst);
        let (_, vecs) = sym_eigen(r.fit.cov);
        let (vals, _) = sym_eigen(r.fit.cov);
        let k = (0..3)
            .max_by(|&a, &b| vals[a].total_cmp(&vals[b]))
            .unwrap_or(0);
        let axis = vecs.col(k);
        let c = r.fit.centroid;
        let (mut left, mut right): (Vec<usize>, Vec<usize>) = r
            .members
            .iter()
            .partition(|&&m| (DVec3::from_array(grid.centre(mat[m])) - c).dot(axis) < 0.0);
        if left.is_empty() || right.is_empty() {
            // Degenerate: split by index order along the axis.
            let mut all = r.members.clone();
            all.sort_by(|&a, &b| {
                let pa = DVec3::from_array(grid.centre(mat[a])).dot(axis);
                let pb = DVec3::from_array(grid.centre(mat[b])).dot(axis);
                pa.total_cmp(&pb)
            });
            right = all.split_off(all.len() / 2);
            left = all;
        }
        for part in [left, right] {
            let fit = fit(grid, mat, infl, &part, &r.frames);
            regions.push(Region {
                members: part,
                frames: r.frames.clone(),
                fit,
            });
        }
    }
    let h = grid.spacing;
    let vol = h * h * h;
    let mut points = Vec::with_capacity(regions.len());
    let mut samples = Vec::new();
    let mut res_total = 0.0;
    for r in &regions {
        let n = r.members.len() as f64;
        let mut comp = 0.0;
        let mut nu = 0.0;
        let mut rho = 0.0;
        for &m in &r.members {
            let i = mat[m];
            comp += 1.0 / grid.young[i] as f64;
            nu += grid.poisson[i] as f64;
            rho += grid.density[i] as f64;
        }
        res_total += r.fit.residual_abs;
        let p = IntegrationPoint {
            volume: n * vol,
            centroid: r.fit.centroid,
            second_moment: r.fit.cov,
            influences: r.fit.infl.clone(),
            young: n / comp,
            poisson: nu / n,
            density: rho / n,
            voxels: r.members.len(),
            fit_error: r.fit.error,
        };
        let law = law_of(p.young, p.poisson);
        let (vals, vecs) = sym_eigen(p.second_moment);
        for k in 0..3 {
            let off = vecs.col(k) * (3.0 * vals[k].max(0.0)).sqrt();
            for s in [-1.0, 1.0] {
                let x = p.centroid + off * s;
                let mut inf: Vec<(u32, f64, DVec3)> = p
                    .influences
                    .iter()
                    .map(|&(f, w, g)| (f, w + g.dot(x - p.centroid), g))
                    .collect();
                renormalise(&mut inf);
                samples.push(Sample {
                    x,
                    volume: p.volume / 6.0,
                    density: p.density,
                    law,
                    influences: inf,
                    owner: points.len() as u32,
                });
            }
        }
        points.push(p);
    }
    let max_influences = samples
        .iter()
        .map(|s| s.influences.len())
        .max()
        .unwrap_or(0);
    Ok(Samples {
        samples,
        points,
        max_influences,
        mean_fit_residual: res_total / mat.len() as f64,
    })
}
