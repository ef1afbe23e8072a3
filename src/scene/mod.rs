//! Scene files: one TOML file describes the volume, its materials, the model, the
//! solver, boundary conditions and probes. Every section except `[volume]` is
//! optional and every key has a default. Unknown keys, wrong types and bad values
//! are refused while parsing with one line, `file:line: dotted.key: message`
//! ([`Error::Scene`]).
//!
//! ```
//! use voxframe::scene::Scene;
//! let s = Scene::from_str(r#"
//! [volume]
//! shape = "box"
//! size = [0.08, 0.03, 0.02]
//! voxel = 0.01
//! [material]
//! young = 5e4
//! "#, "doc.toml").unwrap();
//! let g = s.build_grid().unwrap();
//! assert_eq!(g.dims, [10, 5, 4]);   // 8x3x2 voxels + one empty voxel each side
//! assert_eq!(g.material_count(), 48);
//! let e = Scene::from_str("[volume]\n[material]\nyoung = 0\n", "bad.toml").unwrap_err();
//! assert!(e.to_string().starts_with("bad.toml:3: material.young:"));
//! ```
//!
//! # Keys (`key` = `default`)
//!
//! - `name` = the file stem (or `"scene"`): the scene's name.
//! - `[volume]` (required)
//!   - `shape` = `"box"`: `"box" | "sphere" | "cylinder" | "file" | "meshes"`.
//!   - `size` = `[0.1, 0.1, 0.1]` (box): edge lengths; the box's min corner is the origin.
//!   - `center` = `[0,0,0]`, `radius` = `0.05` (sphere, cylinder); `height` = `0.1` and
//!     `axis` = `"z"` (cylinder, centred on `center` along `axis`).
//!   - `file` (file, required): a MetaImage `.mhd` label image (value 0 = empty).
//!     Its spacing must be cubic (voxframe refuses anisotropic images rather than
//!     resampling them silently: resample beforehand). Values must be integers >= 0.
//!   - `voxel` = `0.01` (all but file): voxel edge in metres.
//!   - `[[volume.mesh]]` (meshes, at least one): `path` (OBJ/STL, closed), `label`
//!     = position + 1. Later meshes override earlier ones where they overlap.
//!   - `max_voxels` = `64_000_000`: the grid (margin included) is refused before
//!     allocation when larger.
//!   - A key the shape does not use is an error (it would be silently ignored).
//! - `[material]`: default material `young` = `1e6 Pa`, `poisson` = `0.3` in (-1, 0.5),
//!   `density` = `1000 kg/m³`.
//!   - `[[material.label]]`: `value` (>= 1), `young`, `poisson`, `density` (each
//!     defaulting to `[material]`), `rigid` = `false`. A voxel's label picks its
//!     material here; a label without an entry gets the default material. Procedural
//!     shapes give label 1; `file` gives the image value; `meshes` the mesh's label.
//!     `rigid = true` raises the label's modulus to at least
//!     `10 × shape.rigid_ratio × E_min` (E_min over the non-rigid voxels), so it is
//!     near-rigid for the compliance distance; see [`MaterialSpec::rigid_labels`].
//!   - `[[material.region]]`: one of `box = [[min],[max]]`, `sphere = {center, radius}`,
//!     `label = N`; then `young`/`poisson`/`density` overrides, `empty` = `false` carves
//!     the region out. With box/sphere, `label = N` assigns label N (and N's table
//!     material before the overrides); alone, `label = N` selects the voxels labelled
//!     N at that point. Regions apply in file order, later over earlier, and only to
//!     material voxels (they never add material).
//! - `[model]`: `kind` = `"frames"` | "hexfem"; `frames` = `9` total frames (user frames
//!   included; capped, with a warning, so each cell holds at least 1.5 material voxels
//!   per frame DOF: 9 rigid, 18 affine, 45 quadratic, see `app::frames::frame_budget`); `frame_type` = `"affine"` | "rigid" | "quadratic"; `blending` = `"linear"`
//!   | "dual_quaternion" (rigid frames only); `integration_points` = N or `"voxels"`;
//!   `strain` = "green_lagrange" | "corotational" (default: corotational for frames with
//!   the Hooke law and hexfem with `levels > 0`, else green_lagrange); `law` = `"hooke"` | "svk" |
//!   "neo_hookean" | "mooney_rivlin"; `levels` = `0` hexfem coarsenings (<= 12);
//!   `coarse` = `"plane_hats"` | "bubble" | "trilinear": hexfem coarse elements
//!   (`fem::coarse`; the incompatible modes of the first two bend: a cantilever one
//!   level-2 cell thick is −0.3 % off level 0 instead of −33 % with trilinear cells);
//!   `budget_ms`, `target_error`, `volume_stiffness` (k of k/2 (J-1)²): optional;
//!   `enhanced_strain`: affine/quadratic frames relax the transverse normal strains
//!   of each integration region (enhanced assumed strain, condensed per point), which removes
//!   the Poisson locking of affine cross-sections (cantilever ν = 0.3: 26 % short without,
//!   0.8 % with); counted or per-voxel integration points, linear blending, corotational
//!   Hooke (CPU and GPU) or Green-Lagrange svk / neo_hookean / mooney_rivlin (enhanced
//!   Green-Lagrange strain, CPU only: the GPU refuses it). Default: on with per-voxel
//!   integration of affine/quadratic frames, linear blending, no volume term, and
//!   corotational Hooke (both backends) or Green-Lagrange svk / neo_hookean (so a GPU
//!   run of those needs `enhanced_strain = false`); off otherwise.
//!   `voxel_samples` = `4` | 1: samples per voxel of per-voxel frame integration (4: a
//!   degree-2 rule, exact for the corotational energy of affine frames over the voxel;
//!   1, the voxel centre, was 6 % soft in bending with 4 voxels across a beam).
//!   The frame defaults (voxels, corotational, enhanced strain, border weights, medial placement)
//!   were chosen by measurement: docs/bench/frames_accuracy.md.
//! - `[shape]`: `kind` = `"border"` (hats along the path between adjacent frames,
//!   `shape::border`) | "voronoi" | "harmonic"; `subdivisions` = `1`; `max_influences`
//!   = `4` (1..=16); `distance` = `"dijkstra"` | "fast_marching"; `lloyd_iterations` = `10`;
//!   `rigid_ratio` = `100` (> 1): E above ratio × E_min is near-rigid; `placement` =
//!   `"medial"` (frames held to the medial axis of thick parts, `sampling::medial`;
//!   a straight elongated part with a flat or a wide section, such as a plate, a
//!   beam of rectangular section or one five voxels across, puts its frames on its
//!   principal line two voxels apart, one at each free end, and takes 1-D hats
//!   linear in compliance along that line over each section, `sampling::axis`,
//!   `shape::axial`) | "cvt".
//! - `[[frame]]`: `point` — user frames, kept fixed by placement.
//! - `[[pin]]`: a region (box/sphere/label) and `frame` (index into `[[frame]]`):
//!   the region's weights are pinned to that frame.
//! - `[solver]`: `mode` = `"dynamic"` | "static"; `dt` = `0.01 s`; `steps` = `200`;
//!   `gravity` = `[0, -9.81, 0]`; `rayleigh_mass` = `0`, `rayleigh_stiffness` = `0`;
//!   `cg_iterations` = `200`; `cg_tolerance` = `1e-6` (`0`: a fixed budget of exactly
//!   `cg_iterations` CG iterations per linear solve, as SOFA's benchmarks run; frames then
//!   use CG whatever their size; a dynamic step that stops at the budget is a warning in
//!   report.json `solver.warnings`, never a failed run); `newton_iterations` = `20`;
//!   `load_steps` = `1`; `residual_tolerance` = `1e-6`; `step_newton_iterations` = `4` and
//!   `step_newton_tolerance` = `1e-3` (dynamic steps, hexfem and frames: Newton iterations at most, and
//!   the residual fraction that stops them; 1 iteration is the linearised step); `every` = `0` (output every N steps,
//!   0 = at the end only).
//! - `[surface]`: `file` (optional mesh skinned onto the model); `smooth_iterations` = `10`.
//! - `[[fixed]]`: a region whose material is held fixed: hexfem holds the
//!   lattice nodes inside it (a thin box around a face clamps that face), frames
//!   the voxels whose extent meets it (see `Region::nodes`). Static mode needs one
//!   (a free body has no equilibrium); without one a dynamic body falls freely.
//! - `[[load]]`: a region and `force` (N, total): hexfem spreads it over the
//!   region's nodes by lumped volume, i.e. over a face by area; frames over the
//!   voxels meeting it by mass.
//! - `[[probe]]`: `name` = `"probe<i>"`, `point`; a point within half a voxel of
//!   the material reads the nearest material point (report.json `probe_points`).
//! - `[[obstacle]]`: a rigid kinematic body ([`crate::collide::Obstacle`]):
//!   `shape` = "box" (`box = [[min], [max]]`) | "sphere" (`center`, `radius`,
//!   `subdivisions` = `3`) | "plane" (`point`, outward `normal`, `extent` = `1`
//!   m: the slab closing the half-space) | "mesh" (`file`, closed OBJ/STL); keys
//!   another shape uses are refused. `[[obstacle.key]]`: `time` (s, increasing),
//!   `translate` = `[0,0,0]` m, `rotate` = `[0,0,0]` degrees about x, y, z
//!   (`Rz·Ry·Rx` about the shape's centre), linear between keys, held outside.
//! - `[collision]`: `enabled` = `false`; `resolution` = `64` pixels along the
//!   longest side of each pair's overlap box; `slots` = `32` crossings per pixel
//!   (more drop the pixel, counted in report.json); `stiffness` = per pair
//!   `E / (voxel · A)`, `E` the pressed material's modulus ([`default_stiffness`]); `self` = `false` (self-collision
//!   is not built; `true` is refused). `enabled` runs the penalty response
//!   (`app::contact`) on either path, in dynamic mode (static is refused).
//!   Tools then push through it too.
//! - `[[tool]]`: `kind` = "blade" | "pusher", `threshold` (Pa, blades only:
//!   the contact pressure above which the blade cuts), then an obstacle's
//!   shape keys and `[[tool.key]]` path ([`tool::ToolSpec`], [`crate::cut`]).
//!
//! Relative paths are relative to the scene file ([`Scene::resolve`]).

mod build;
mod check;
pub mod collision;
pub mod de;
pub mod locate;
mod region;
mod spec;
pub mod tool;

pub use collision::{default_stiffness, CollisionSpec, ObstacleShape, ObstacleSpec};
pub use region::{Load, MaterialRegion, Pin, Region, SphereSpec};
pub use spec::*;
pub use tool::{ToolKind, ToolSpec};

use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A parsed, validated scene.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default)]
    pub name: String,
    pub volume: VolumeSpec,
    #[serde(default)]
    pub material: MaterialSpec,
    #[serde(default)]
    pub model: ModelSpec,
    #[serde(default)]
    pub shape: ShapeSpec,
    #[serde(default, rename = "frame")]
    pub frames: Vec<FrameSpec>,
    #[serde(default, rename = "pin")]
    pub pins: Vec<Pin>,
    #[serde(default)]
    pub solver: SolverSpec,
    #[serde(default)]
    pub surface: SurfaceSpec,
    #[serde(default)]
    pub fixed: Vec<Region>,
    #[serde(default, rename = "load")]
    pub loads: Vec<Load>,
    #[serde(default, rename = "probe")]
    pub probes: Vec<ProbeSpec>,
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleSpec>,
    #[serde(default)]
    pub collision: CollisionSpec,
    #[serde(default, rename = "tool")]
    pub tools: Vec<ToolSpec>,
    /// Directory relative paths are resolved against.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file name used in error messages.
    #[serde(skip)]
    pub file: String,
    /// The TOML text, kept to point later errors (missing files) at their line.
    #[serde(skip)]
    source: String,
}

impl Scene {
    /// Parses and validates a scene; `file` names it in errors. Relative paths
    /// resolve against the current directory; no file is touched.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, file: &str) -> Result<Scene> {
        let de = toml::Deserializer::new(text);
        let mut scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
            let mut key = e.path().to_string();
            let inner = e.into_inner();
            let msg = inner.message().trim().to_string();
            // The offending key is in the message, not the path, for these two.
            for pat in ["unknown field `", "missing field `"] {
                if let Some(rest) = msg.strip_prefix(pat) {
                    let name = rest.split('`').next().unwrap_or("");
                    // serde_path_to_error already ends the path with an unknown key.
                    let last = key.rsplit(['.', ']']).next().unwrap_or("");
                    if !name.is_empty() && last != name {
                        key = if key == "." {
                            name.to_string()
                        } else {
                            format!("{key}.{name}")
                        };
                    }
                }
            }
            let line = locate::line_of(text, &key)
                .or_else(|| inner.span().map(|s| locate::line_of_offset(text, s.start)))
                .unwrap_or(1);
            let key = if key == "." {
                "(toml)".into()
            } else {
                printable(&key)
            };
            Error::Scene {
                file: file.to_string(),
                line,
                key,
                msg: one_line(&msg),
            }
        })?;
        scene.file = file.to_string();
        scene.source = text.to_string();
        scene.base_dir = PathBuf::from(".");
        if scene.name.is_empty() {
            scene.name = Path::new(file)
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .filter(|s| !s.is_empty())
                .unwrap_or_else(|| "scene".into());
        }
        for (i, p) in scene.probes.iter_mut().enumerate() {
            if p.name.is_empty() {
                p.name = format!("probe{i}");
            }
        }
        check::check(&scene).map_err(|(key, msg)| scene.err_at(&key, msg))?;
        Ok(scene)
    }

    /// Reads a scene file; relative paths inside resolve against its directory,
    /// and the files it names must exist.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let text = read_capped(path)?;
        let mut scene = Scene::from_str(&text, &path.display().to_string())?;
        scene.base_dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let mut files: Vec<(String, PathBuf)> = Vec::new();
        if let (VolumeShape::File, Some(f)) = (scene.volume.shape, &scene.volume.file) {
            files.push(("volume.file".into(), f.clone()));
        }
        if scene.volume.shape == VolumeShape::Meshes {
            for (i, m) in scene.volume.mesh.iter().enumerate() {
                files.push((format!("volume.mesh[{i}].path"), m.path.clone()));
            }
        }
        if let Some(f) = &scene.surface.file {
            files.push(("surface.file".into(), f.clone()));
        }
        for (i, o) in scene.obstacles.iter().enumerate() {
            if let Some(f) = &o.file {
                files.push((format!("obstacle[{i}].file"), f.clone()));
            }
        }
        for (i, t) in scene.tools.iter().enumerate() {
            if let Some(f) = &t.body.file {
                files.push((format!("tool[{i}].file"), f.clone()));
            }
        }
        for (key, f) in files {
            let full = scene.resolve(&f);
            if !full.is_file() {
                return Err(scene.err_at(&key, format!("no such file {}", full.display())));
            }
        }
        Ok(scene)
    }

    /// Every file the scene reads: the scene file itself (when it is one), the
    /// MetaImage header and its data file, meshes, the surface file. Runs
    /// register them with [`crate::io::protect`] so no output replaces them.
    pub fn input_files(&self) -> Vec<PathBuf> {
        let mut out = vec![PathBuf::from(&self.file)];
        if let (VolumeShape::File, Some(f)) = (self.volume.shape, &self.volume.file) {
            let h = self.resolve(f);
            if let Ok(crate::voxel::mhd_read::MetaHeader {
                data_file: crate::voxel::mhd_read::DataFile::File(d),
                ..
            }) = crate::voxel::mhd_read::read_header(&h)
            {
                out.push(d);
            }
            out.push(h);
        }
        if self.volume.shape == VolumeShape::Meshes {
            out.extend(self.volume.mesh.iter().map(|m| self.resolve(&m.path)));
        }
        out.extend(self.surface.file.iter().map(|f| self.resolve(f)));
        out.extend(
            self.obstacles
                .iter()
                .filter_map(|o| o.file.as_ref())
                .chain(self.tools.iter().filter_map(|t| t.body.file.as_ref()))
                .map(|f| self.resolve(f)),
        );
        out.retain(|p| p.is_file());
        out
    }

    /// `p` relative to the scene file's directory (unchanged when absolute).
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// An [`Error::Scene`] at `key` (dotted path), with the key's line in the file.
    pub fn err_at(&self, key: &str, msg: impl std::fmt::Display) -> Error {
        Error::Scene {
            file: self.file.clone(),
            line: locate::line_of(&self.source, key).unwrap_or(1),
            key: printable(key),
            msg: one_line(&msg.to_string()),
        }
    }
}

/// Scene files are small; a bigger file (a mistaken path, `/dev/zero`) is refused
/// before it is read into memory.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;

fn read_capped(path: &Path) -> Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_SCENE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > MAX_SCENE_BYTES {
        return Err(Error::io(
            path,
            format!(
                "larger than {} MiB: not a scene file",
                MAX_SCENE_BYTES >> 20
            ),
        ));
    }
    String::from_utf8(bytes).map_err(|e| Error::io(path, format!("not UTF-8 text ({e})")))
}

/// A key as written in the file, with control characters (a quoted TOML key
/// may hold a line break) escaped so the error stays on one line.
fn printable(key: &str) -> String {
    key.chars()
        .flat_map(|c| {
            let esc: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            esc
        })
        .collect()
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
