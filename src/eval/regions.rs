//! The paper's Table I groups landmark errors by face region of the iBUG 68 scheme.

use serde::Serialize;

/// Regions of the iBUG/Multi-PIE 68 scheme (iBUG 0 is the subject's right jaw end), in the order
/// the table prints them.
pub const REGIONS: [&str; 8] = [
    "eyebrows",
    "eyes",
    "nose",
    "mouth",
    "chin",
    "right face",
    "left face",
    "other",
];

/// The region of an iBUG landmark id ("0".."67"); anything else is "other".
pub fn region(id: &str) -> &'static str {
    match id.parse::<u32>() {
        Ok(17..=26) => "eyebrows",
        Ok(36..=47) => "eyes",
        Ok(27..=35) => "nose",
        Ok(48..=67) => "mouth",
        Ok(6..=10) => "chin",
        Ok(0..=5) => "right face",
        Ok(11..=16) => "left face",
        _ => "other",
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Stats {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
}

impl Stats {
    pub fn of(v: &[f64]) -> Stats {
        let n = v.len();
        if n == 0 {
            return Stats {
                n,
                mean: f64::NAN,
                std: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        Stats {
            n,
            mean,
            std: var.sqrt(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct RegionRow {
    pub region: String,
    #[serde(flatten)]
    pub stats: Stats,
}
