//! Enhanced assumed strain (EAS) against Poisson locking of affine frames.
//!
//! Where blend weights vary along one direction `g` (a beam's axis), an
//! affine blend keeps every cross-section affine: the transverse normal
//! strains cannot vary across the section, while bending needs
//! `ε_nn = −ν ε_gg` to vary linearly over it. The section then bends with
//! `λ + 2μ` instead of `E` (1.35 E at ν = 0.3; 23% short of Timoshenko).
//!
//! Remedy (Simo-Rifai style incompatible strains, one set per frame-set
//! region, i.e. per group of integration points that split one region): on
//! the group's samples, the strain becomes `ε + ε̃` with
//! `ε̃(d) = Σ α_ab (n_a ⊗ n_a)(n_b · d)`, `a, b ∈ {1, 2}`, `n_1, n_2 ⟂ g`
//! (`g` the principal direction of `Σ_i ∇w_i ∇w_iᵀ` over the group) and `d`
//! the sample's offset from the group's centroid: transverse normal strains
//! varying linearly across the section. The four `α` are condensed per group,
//! `α = −K_αα⁻¹ Σ_s V_s E(d_s) : C ε_s` (exact for the linear law on the
//! corotational strain, which is why the option needs it).
//!
//! Large deformation (St Venant-Kirchhoff, neo-Hookean, Mooney-Rivlin, all on
//! the Green-Lagrange strain): the same modes enhance `E(F)`, Büchter-Ramm /
//! Simo-Rifai style: `E = E(F) + ε̃`, `P = F S(E)`. For St Venant-Kirchhoff the
//! energy stays quadratic in `α` with the constant `C`, so the closed form
//! above holds unchanged (with `ε = E(F)`); for the other laws [`Enhanced::condense`]
//! finds the stationary `α` per group by Newton (`r = Σ V E_m : S`,
//! `H = Σ V E_m : ∂S/∂E : E_n`) and keeps `H⁻¹` there for the consistent
//! tangent `δα = −H⁻¹ Σ V E_m : ∂S/∂E : δE`.
//!
//! Properties: the modes have zero mean over the group's samples
//! (`Σ V_s d_s = 0`: each point's six samples reproduce its centroid), so a constant strain gives `α = 0`: the patch test is
//! untouched. The condensed energy is `min_α` of a positive quadratic, so it
//! stays ≥ 0; the modes are normal strains transverse to `g` varying across
//! `g`, which a blend whose weights vary along `g` never produces, so no
//! compatible motion is relaxed to zero energy (tested: the stiffness stays
//! positive definite on free DOFs).

use super::integration::Samples;
use super::linalg::sym_eigen;
use crate::material::{ddot, law, Law, LawParams, StrainEval};
use glam::{DMat3, DVec3};

/// Fewest samples a group needs for its four modes (points mode: one
/// point's six samples; voxel mode: frame sets of fewer voxels get none).
const MIN_GROUP: usize = 6;

/// Per-point condensation data.
#[derive(Clone, Debug)]
struct Point {
    samples: Vec<usize>,
    /// Modes `E_m(d_s)` per sample of the point.
    modes: Vec<[DMat3; 4]>,
    /// `K_αα⁻¹` (4×4 row-major).
    kinv: Vec<f64>,
    /// The transverse directions `n_1, n_2` and, per sample, `n_b · d_s`
    /// (the modes' factors, uploaded by the GPU path).
    n: [DVec3; 2],
    t: Vec<[f64; 2]>,
}

/// One group's static condensation data (the GPU path uploads it):
/// `E_{2a+b}(d_s) = (n_a ⊗ n_a) t_s[b]`.
pub(crate) struct Group<'a> {
    pub samples: &'a [usize],
    pub n: [DVec3; 2],
    pub t: &'a [[f64; 2]],
    pub kinv: &'a [f64],
}

/// Enhanced-strain data of a model (points mode).
#[derive(Clone, Debug, Default)]
pub struct Enhanced {
    points: Vec<Point>,
    n: usize,
    /// The groups' condensed state at the last force evaluation (laws whose
    /// stress is not linear in the strain; empty otherwise).
    pub(crate) state: Condensed,
}

/// Per-group `α` and `H⁻¹` (4×4 row-major) at one configuration; zero for
/// groups that do not enhance.
#[derive(Clone, Debug, Default)]
pub struct Condensed {
    alpha: Vec<[f64; 4]>,
    hinv: Vec<[f64; 16]>,
}

/// Newton iterations of the local condensation at most, and its stop: the
/// largest strain change of an iteration.
const LOCAL_NEWTON: usize = 30;
const LOCAL_TOL: f64 = 1e-13;

fn mode_sum(m: &[DMat3; 4], a: &[f64]) -> DMat3 {
    (0..4).fold(DMat3::ZERO, |acc, k| acc + m[k] * a[k])
}

fn c_times(p: &LawParams, e: DMat3) -> DMat3 {
    e * (2.0 * p.mu) + DMat3::IDENTITY * (p.lambda * (e.x_axis.x + e.y_axis.y + e.z_axis.z))
}

impl Enhanced {
    /// Builds the modes of every integration point of `samples`.
    pub fn build(samples: &Samples) -> Enhanced {
        // Group the points that split one frame-set region (same fitted frame
        // list): the enhanced field spans the whole region, e.g. a beam's
        // whole cross-section, however the region was subdivided.
        // (samples, volume, centroid, Σ V ∇w∇wᵀ) per group.
        let groups: Vec<(Vec<usize>, f64, DVec3, DMat3)> = if samples.points.is_empty() {
            // Per-voxel integration: group the voxel samples by frame set.
            let mut by: std::collections::BTreeMap<Vec<u32>, Vec<usize>> = Default::default();
            for (s, smp) in samples.samples.iter().enumerate() {
                let mut key: Vec<u32> = smp
                    .influences
                    .iter()
                    .filter(|x| x.1 > 0.0)
                    .map(|x| x.0)
                    .collect();
                key.sort_unstable();
                by.entry(key).or_default().push(s);
            }
            by.into_values()
                .map(|idx| {
                    let vol: f64 = idx.iter().map(|&s| samples.samples[s].volume).sum();
                    let c = idx
                        .iter()
                        .map(|&s| samples.samples[s].x * samples.samples[s].volume)
                        .sum::<DVec3>()
                        / vol.max(f64::MIN_POSITIVE);
                    let mut g = DMat3::ZERO;
                    for &s in &idx {
                        let smp = &samples.samples[s];
                        for &(_, _, gr) in &smp.influences {
                            g += DMat3::from_cols(gr * gr.x, gr * gr.y, gr * gr.z) * smp.volume;
                        }
                    }
                    (idx, vol, c, g)
                })
                .collect()
        } else {
            let mut by: std::collections::BTreeMap<Vec<u32>, Vec<usize>> = Default::default();
            for (k, p) in samples.points.iter().enumerate() {
                let mut key: Vec<u32> = p.influences.iter().map(|x| x.0).collect();
                key.sort_unstable();
                by.entry(key).or_default().push(k);
            }
            let mut per: Vec<Vec<usize>> = vec![Vec::new(); samples.points.len()];
            for (s, smp) in samples.samples.iter().enumerate() {
                if let Some(v) = per.get_mut(smp.owner as usize) {
                    v.push(s);
                }
            }
            by.into_values()
                .map(|ks| {
                    let idx: Vec<usize> = ks.iter().flat_map(|&k| per[k].iter().copied()).collect();
                    let vol: f64 = ks.iter().map(|&k| samples.points[k].volume).sum();
                    let centroid = ks
                        .iter()
                        .map(|&k| samples.points[k].centroid * samples.points[k].volume)
                        .sum::<DVec3>()
                        / vol.max(f64::MIN_POSITIVE);
                    let mut g = DMat3::ZERO;
                    for &k in &ks {
                        let p = &samples.points[k];
                        for &(_, _, gr) in &p.influences {
                            g += DMat3::from_cols(gr * gr.x, gr * gr.y, gr * gr.z) * p.volume;
                        }
                    }
                    (idx, vol, centroid, g)
                })
                .collect()
        };
        let points = groups
            .into_iter()
            .map(|(idx, _vol, centroid, g)| {
                let (vals, vecs) = sym_eigen(g);
                let k = (0..3)
                    .max_by(|&a, &b| vals[a].total_cmp(&vals[b]))
                    .unwrap_or(0);
                let n: Vec<DVec3> = (0..3).filter(|&j| j != k).map(|j| vecs.col(j)).collect();
                let t: Vec<[f64; 2]> = idx
                    .iter()
                    .map(|&s| {
                        let d = samples.samples[s].x - centroid;
                        [n[0].dot(d), n[1].dot(d)]
                    })
                    .collect();
                let modes: Vec<[DMat3; 4]> = idx
                    .iter()
                    .map(|&s| {
                        let d = samples.samples[s].x - centroid;
                        let mut m = [DMat3::ZERO; 4];
                        for a in 0..2 {
                            let nn = DMat3::from_cols(n[a] * n[a].x, n[a] * n[a].y, n[a] * n[a].z);
                            for b in 0..2 {
                                m[2 * a + b] = nn * n[b].dot(d);
                            }
                        }
                        m
                    })
                    .collect();
                let mut kaa = vec![0.0; 16];
                for (j, &s) in idx.iter().enumerate() {
                    let smp = &samples.samples[s];
                    for a in 0..4 {
                        let ca = c_times(&smp.law, modes[j][a]);
                        for b in 0..4 {
                            kaa[a * 4 + b] += smp.volume * ddot(ca, modes[j][b]);
                        }
                    }
                }
                let tr: f64 = (0..4)
                    .map(|a| kaa[a * 5])
                    .sum::<f64>()
                    .max(f64::MIN_POSITIVE);
                for a in 0..4 {
                    kaa[a * 5] += 1e-12 * tr;
                }
                // A group too small to span the modes (voxel mode: a frame
                // set of a few voxels) or a singular K_αα gets no enhancement.
                let kinv = super::linalg::invert(&kaa, 4)
                    .filter(|k| idx.len() >= MIN_GROUP && k.iter().all(|x| x.is_finite()))
                    .unwrap_or_else(|| vec![0.0; 16]);
                Point {
                    samples: idx,
                    modes,
                    kinv,
                    n: [n[0], n[1]],
                    t,
                }
            })
            .collect();
        Enhanced {
            points,
            n: samples.samples.len(),
            state: Condensed::default(),
        }
    }

    /// Condenses the groups for a law whose stress is not linear in the
    /// Green-Lagrange strain: Newton on `α` from the last state, `strains`
    /// (one per sample, compatible `E(F)`) replaced by the enhanced ones.
    /// A group whose local Newton fails (singular or non-finite `H`) keeps
    /// `α = 0` and no tangent correction.
    pub(crate) fn condense(
        &self,
        samples: &Samples,
        law: Law,
        strains: &mut [StrainEval],
    ) -> Condensed {
        let ng = self.points.len();
        let mut out = Condensed {
            alpha: vec![[0.0; 4]; ng],
            hinv: vec![[0.0; 16]; ng],
        };
        for (g, p) in self.points.iter().enumerate() {
            if p.kinv.iter().all(|&x| x == 0.0) {
                continue;
            }
            let base: Vec<StrainEval> = p.samples.iter().map(|&s| strains[s]).collect();
            let tmax =
                p.t.iter()
                    .fold(0.0f64, |a, t| a.max(t[0].abs()).max(t[1].abs()));
            let eval = |a: &[f64; 4]| -> Vec<StrainEval> {
                base.iter()
                    .enumerate()
                    .map(|(j, se)| se.enhanced(mode_sum(&p.modes[j], a)))
                    .collect()
            };
            let mut alpha = self.state.alpha.get(g).copied().unwrap_or([0.0; 4]);
            let mut cur = eval(&alpha);
            let mut done = None;
            for _ in 0..LOCAL_NEWTON {
                let mut r = [0.0; 4];
                let mut h = vec![0.0; 16];
                for (j, &s) in p.samples.iter().enumerate() {
                    let smp = &samples.samples[s];
                    let st = law::stress(law, &smp.law, &cur[j]);
                    for a in 0..4 {
                        r[a] += smp.volume * ddot(p.modes[j][a], st);
                        let da = law::stress_delta(law, &smp.law, &cur[j], p.modes[j][a]);
                        for b in 0..4 {
                            h[a * 4 + b] += smp.volume * ddot(da, p.modes[j][b]);
                        }
                    }
                }
                let Some(hi) =
                    super::linalg::invert(&h, 4).filter(|k| k.iter().all(|x| x.is_finite()))
                else {
                    break;
                };
                let d: [f64; 4] =
                    std::array::from_fn(|a| -(0..4).map(|b| hi[a * 4 + b] * r[b]).sum::<f64>());
                let step = d.iter().fold(0.0f64, |m, x| m.max(x.abs())) * tmax;
                if !step.is_finite() {
                    break;
                }
                for a in 0..4 {
                    alpha[a] += d[a];
                }
                cur = eval(&alpha);
                if step <= LOCAL_TOL {
                    done = Some(std::array::from_fn(|k| hi[k]));
                    break;
                }
            }
            if let Some(hi) = done {
                for (j, &s) in p.samples.iter().enumerate() {
                    strains[s] = cur[j];
                }
                out.alpha[g] = alpha;
                out.hinv[g] = hi;
            }
        }
        out
    }

    /// `δε̃_s` for strain changes `de` at the state [`Self::condense`] left
    /// in [`Self::state`]: `δα = −H⁻¹ Σ V E_m : tangent(s, δε_s)`.
    pub(crate) fn relax_tangent(
        &self,
        samples: &Samples,
        tangent: impl Fn(usize, DMat3) -> DMat3,
        de: &[DMat3],
    ) -> Vec<DMat3> {
        let mut out = vec![DMat3::ZERO; self.n];
        for (g, p) in self.points.iter().enumerate() {
            let Some(hi) = self
                .state
                .hinv
                .get(g)
                .filter(|h| h.iter().any(|&x| x != 0.0))
            else {
                continue;
            };
            let mut r = [0.0; 4];
            for (j, &s) in p.samples.iter().enumerate() {
                let ce = tangent(s, de[s]);
                for (m, rm) in r.iter_mut().enumerate() {
                    *rm += samples.samples[s].volume * ddot(p.modes[j][m], ce);
                }
            }
            let da: Vec<f64> = (0..4)
                .map(|a| -(0..4).map(|b| hi[a * 4 + b] * r[b]).sum::<f64>())
                .collect();
            for (j, &s) in p.samples.iter().enumerate() {
                out[s] = mode_sum(&p.modes[j], &da);
            }
        }
        out
    }

    /// The condensed enhanced strains `ε̃_s` for compatible strains `eps`
    /// (one per sample; linear in `eps`, so it also maps `δε` to `δε̃`).
    pub fn relax(&self, samples: &Samples, eps: &[DMat3]) -> Vec<DMat3> {
        let mut out = vec![DMat3::ZERO; self.n];
        for p in &self.points {
            let mut r = [0.0; 4];
            for (j, &s) in p.samples.iter().enumerate() {
                let smp = &samples.samples[s];
                let ce = c_times(&smp.law, eps[s]);
                for (m, rm) in r.iter_mut().enumerate() {
                    *rm += smp.volume * ddot(p.modes[j][m], ce);
                }
            }
            let alpha: Vec<f64> = (0..4)
                .map(|a| -(0..4).map(|b| p.kinv[a * 4 + b] * r[b]).sum::<f64>())
                .collect();
            for (j, &s) in p.samples.iter().enumerate() {
                out[s] = (0..4).fold(DMat3::ZERO, |acc, m| acc + p.modes[j][m] * alpha[m]);
            }
        }
        out
    }

    /// The groups that enhance (a zero `K_αα⁻¹` relaxes nothing).
    pub(crate) fn groups(&self) -> impl Iterator<Item = Group<'_>> {
        self.points
            .iter()
            .filter(|p| p.kinv.iter().any(|&x| x != 0.0))
            .map(|p| Group {
                samples: &p.samples,
                n: p.n,
                t: &p.t,
                kinv: &p.kinv,
            })
    }

    /// `C ε` of a sample's law (Hooke).
    pub fn stress(p: &LawParams, e: DMat3) -> DMat3 {
        c_times(p, e)
    }
}

impl super::FrameModel {
    /// Adds the condensed enhancement `−Σ_g R_gᵀ K_αα⁻¹ R_g` to the dense
    /// positive stiffness `k` (ndof × ndof, row-major) assembled without it,
    /// `R_g[m, j] = Σ_s V_s E_m(d_s) : C δε_s(e_j)` over the group's samples
    /// and the DOFs of their frames: the cost of one pass over the samples,
    /// where columns of the full product cost one pass per DOF.
    pub(crate) fn add_enhanced_stiffness(&self, k: &mut [f64]) {
        let Some(en) = &self.enhanced else { return };
        let n = self.ndof();
        let nd = self.params.frame_type.dofs();
        let nonlinear = self.params.law != Law::Hooke;
        let mut e = vec![0.0; n];
        for (g, p) in en.points.iter().enumerate() {
            // The condensation's `K_αα⁻¹` (Hooke) or `H⁻¹` at the current state.
            let kinv: &[f64] = if nonlinear {
                en.state.hinv.get(g).map_or(&[], |h| &h[..])
            } else {
                &p.kinv
            };
            if !kinv.iter().any(|&x| x != 0.0) {
                continue;
            }
            let mut r: std::collections::BTreeMap<usize, [f64; 4]> = Default::default();
            for (j, &si) in p.samples.iter().enumerate() {
                let s = &self.samples.samples[si];
                for &(fr, _, _) in &s.influences {
                    let fr = fr as usize;
                    for kk in 0..nd {
                        e[fr * nd + kk] = 1.0;
                        let lifted = self.lift_one(fr, &e);
                        let df = self.delta_f_one(si, fr, &e, &lifted);
                        e[fr * nd + kk] = 0.0;
                        let ce = self.enhanced_tangent(si, self.cache[si].strain.push(df));
                        let row = r.entry(fr * nd + kk).or_insert([0.0; 4]);
                        for (m, x) in row.iter_mut().enumerate() {
                            *x += s.volume * ddot(p.modes[j][m], ce);
                        }
                    }
                }
            }
            for (&a, ra) in &r {
                let ka: Vec<f64> = (0..4)
                    .map(|m| (0..4).map(|q| kinv[m * 4 + q] * ra[q]).sum())
                    .collect();
                for (&b, rb) in &r {
                    k[a * n + b] -= (0..4).map(|m| ka[m] * rb[m]).sum::<f64>();
                }
            }
        }
    }

    /// `δσ` of sample `si` for a strain change `de` at the cached (enhanced)
    /// state: Hooke's constant `C`, else the law's tangent.
    pub(crate) fn enhanced_tangent(&self, si: usize, de: DMat3) -> DMat3 {
        let s = &self.samples.samples[si];
        if self.params.law == Law::Hooke {
            c_times(&s.law, de)
        } else {
            law::stress_delta(self.params.law, &s.law, &self.cache[si].strain, de)
        }
    }
}
