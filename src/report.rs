//! `DIR/report.json`: what a run did, for people and scripts.
//!
//! The keys of issue 2 are fixed (`scene`, `backend`, `counts`, `timings_ms`,
//! `probes`, `energy`); later stages add keys through [`Report::extra`] and never
//! rename these.

use crate::error::{Error, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Clone, Debug, Default, Serialize)]
pub struct BackendReport {
    /// "gpu" or "cpu".
    pub kind: String,
    /// Adapter name, or "cpu reference" on the CPU path.
    pub adapter: String,
    /// "Vulkan", "Gl", ... (empty on the CPU path).
    pub api: String,
    /// True for lavapipe/llvmpipe: timings are not GPU performance.
    pub software: bool,
    /// Why this backend was chosen (`--backend`, auto's rule, the environment).
    #[serde(default)]
    pub reason: String,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Counts {
    /// Voxels holding material.
    pub voxels: usize,
    /// Voxels holding material at the end of the run (fewer after cuts).
    pub voxels_final: usize,
    pub frames: usize,
    pub integration_points: usize,
    pub vertices: usize,
    pub triangles: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct StepTimes {
    pub mean: f64,
    pub median: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    /// Milliseconds per init stage, by stage name.
    pub init: BTreeMap<String, f64>,
    pub step: StepTimes,
    /// Milliseconds per step of the loop's own stages (`collision`: the
    /// detection after each step), by stage name; absent when none ran.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub step_stages: BTreeMap<String, StepTimes>,
}

impl StepTimes {
    /// Mean and median of `ms` (zeros when empty).
    pub fn of(ms: &[f64]) -> StepTimes {
        if ms.is_empty() {
            return StepTimes::default();
        }
        let mut s = ms.to_vec();
        s.sort_by(f64::total_cmp);
        let mid = s.len() / 2;
        let median = if s.len() % 2 == 1 {
            s[mid]
        } else {
            0.5 * (s[mid - 1] + s[mid])
        };
        StepTimes {
            mean: ms.iter().sum::<f64>() / ms.len() as f64,
            median,
        }
    }
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ProbeReport {
    pub name: String,
    pub rest: [f64; 3],
    pub position: [f64; 3],
    pub displacement: [f64; 3],
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    pub scene: String,
    pub backend: BackendReport,
    pub counts: Counts,
    pub timings_ms: Timings,
    pub probes: Vec<ProbeReport>,
    /// Total energy per step (kinetic + elastic + gravity potential), J.
    pub energy: Vec<f64>,
    /// Keys added by later stages (frames, solver diagnostics, ...).
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl Report {
    /// Records step durations (ms) as mean and median.
    pub fn set_step_times(&mut self, ms: &[f64]) {
        if ms.is_empty() {
            return;
        }
        self.timings_ms.step = StepTimes::of(ms);
    }

    /// Adds or replaces an extra top-level key.
    pub fn put(&mut self, key: &str, value: impl Serialize) {
        let v = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
        self.extra.insert(key.to_string(), v);
    }

    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join("report.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::io(&path, e))?;
        crate::io::write_bytes(&path, text.as_bytes())
    }
}
