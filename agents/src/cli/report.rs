//! The header every offline body report shares (`same anatomy`, `same probe`): the frame and
//! units of its numbers, whether they come from synthetic data, which skin was used and the
//! prior asset's hash.

use serde::Serialize;

use super::anatomy::{Instantiated, SkinSource};

/// The shared head of an offline report, flattened into each report's JSON.
#[derive(Debug, Clone, Serialize)]
pub struct ReportHeader {
    /// Always `world`: the frame of the observation or skin mesh.
    pub frame: &'static str,
    /// Always `m`.
    pub units: &'static str,
    pub synthetic: bool,
    pub skin: SkinSource,
    pub prior_sha256: String,
}

impl ReportHeader {
    /// The header of a report on `body`.
    pub fn of(body: &Instantiated) -> Self {
        ReportHeader {
            frame: "world",
            units: "m",
            synthetic: body.anatomy.synthetic,
            skin: body.skin_source,
            prior_sha256: body.prior.sha256().to_owned(),
        }
    }

    /// The parenthesised context of a text report's first line.
    pub fn context(&self) -> String {
        format!(
            "frame {}, metres{}; prior {}",
            self.frame,
            if self.synthetic { "; synthetic" } else { "" },
            self.prior_sha256.get(..12).unwrap_or(&self.prior_sha256)
        )
    }
}
