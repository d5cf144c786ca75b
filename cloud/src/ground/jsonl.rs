//! The JSON-lines format of `same ground --input FILE.jsonl --out OUT.jsonl`.
//!
//! Input: one object per line with `id` and `text` (other fields, such as the labels of an
//! evaluation set, are ignored). Output: one object per input line, in order:
//! `{"id","organs":[...],"locations":{"organ":[...]},"task":"...","confidence":x,
//! "low_confidence":b,"evidence":[...]}`; an item that cannot be grounded gets empty
//! `organs` and an `error` naming the reason, so one bad complaint never stops a batch.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};

use same_schemas::vocab::{LocationKey, OrganKey};
use same_schemas::{Evidence, TaskType};
use serde::{Deserialize, Serialize};

use super::{GroundError, Grounder, Grounding};

/// One input line.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct ComplaintLine {
    pub id: String,
    pub text: String,
}

/// One output line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionLine {
    pub id: String,
    /// Organs, primary first.
    pub organs: Vec<OrganKey>,
    /// Listed locations of each organ, best first.
    pub locations: BTreeMap<OrganKey, Vec<LocationKey>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TaskType>,
    /// The primary organ's confidence; 0 when there is none.
    pub confidence: f64,
    #[serde(default)]
    pub low_confidence: bool,
    #[serde(default)]
    pub evidence: Vec<Evidence>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl PredictionLine {
    /// The line for a grounded item.
    pub fn grounded(id: String, g: &Grounding) -> Self {
        Self {
            id,
            organs: g.targets().map(|t| t.organ).collect(),
            locations: g
                .targets()
                .map(|t| {
                    let locs = t.locations.iter().map(|l| l.location.clone()).collect();
                    (t.organ, locs)
                })
                .collect(),
            task: Some(g.primary.task),
            confidence: g.primary.confidence,
            low_confidence: g.low_confidence,
            evidence: g.evidence.clone(),
            error: None,
        }
    }

    /// The line for an item that could not be grounded.
    pub fn failed(id: String, error: &GroundError) -> Self {
        Self {
            id,
            organs: Vec::new(),
            locations: BTreeMap::new(),
            task: None,
            confidence: 0.0,
            low_confidence: true,
            evidence: Vec::new(),
            error: Some(error.to_string()),
        }
    }
}

/// An error reading or writing the JSON-lines files.
#[derive(Debug, thiserror::Error)]
pub enum JsonlError {
    #[error("input line {line}: {source}")]
    Read { line: usize, source: std::io::Error },
    #[error("input line {line}: {source}")]
    Parse {
        line: usize,
        source: serde_json::Error,
    },
    #[error("output: {0}")]
    Write(#[source] std::io::Error),
}

/// What a batch did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BatchSummary {
    pub grounded: usize,
    pub failed: usize,
}

/// Grounds every line of `input` and writes one prediction line per item to `output`.
/// Blank lines are skipped; a line that is not a complaint object is an error.
pub fn ground_jsonl(
    grounder: &Grounder,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<BatchSummary, JsonlError> {
    let mut summary = BatchSummary::default();
    for (i, line) in input.lines().enumerate() {
        let line = line.map_err(|source| JsonlError::Read {
            line: i + 1,
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let item: ComplaintLine =
            serde_json::from_str(&line).map_err(|source| JsonlError::Parse {
                line: i + 1,
                source,
            })?;
        let out = match grounder.ground(&item.text) {
            Ok(g) => {
                summary.grounded += 1;
                PredictionLine::grounded(item.id, &g)
            }
            Err(e) => {
                summary.failed += 1;
                PredictionLine::failed(item.id, &e)
            }
        };
        serde_json::to_writer(&mut output, &out)
            .map_err(|e| JsonlError::Write(std::io::Error::other(e)))?;
        output.write_all(b"\n").map_err(JsonlError::Write)?;
    }
    output.flush().map_err(JsonlError::Write)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::{Basis, SourceId, Unit};
    use crate::ground::{GroundingParams, Ramp};

    fn grounder() -> Grounder {
        let unit = |s: &str, o: &str| {
            Unit::new(
                s,
                None,
                OrganKey::new(o).expect("organ"),
                [LocationKey::WHOLE],
                Basis {
                    source: SourceId::Curated,
                    reference: "t".into(),
                    excerpt: s.into(),
                },
            )
        };
        Grounder::lexical(vec![
            unit("yellow skin", "liver"),
            unit("painful swollen testicle", "testis"),
        ])
        .with_params(GroundingParams {
            relevance: Ramp {
                zero: 0.0,
                one: 1e-6,
            },
            ..GroundingParams::LEXICAL
        })
    }

    #[test]
    fn writes_one_line_per_item_in_order() {
        let input = concat!(
            r#"{"id":"a1","text":"swollen testicle","organs":["testis"]}"#,
            "\n\n",
            r#"{"id":"a2","text":"   "}"#,
            "\n",
            r#"{"id":"a3","text":"yellow skin for a week"}"#,
            "\n"
        );
        let mut out = Vec::new();
        let s = ground_jsonl(&grounder(), input.as_bytes(), &mut out).expect("batch");
        assert_eq!(
            s,
            BatchSummary {
                grounded: 2,
                failed: 1
            }
        );
        let lines: Vec<PredictionLine> = String::from_utf8(out)
            .expect("utf8")
            .lines()
            .map(|l| serde_json::from_str(l).expect("prediction line"))
            .collect();
        let ids: Vec<&str> = lines.iter().map(|l| l.id.as_str()).collect();
        assert_eq!(ids, ["a1", "a2", "a3"]);
        assert_eq!(lines[0].organs[0].as_str(), "testis");
        assert_eq!(lines[0].task, Some(TaskType::Localization));
        assert_eq!(
            lines[0].locations[&lines[0].organs[0]],
            [LocationKey::WHOLE]
        );
        assert!(lines[1].organs.is_empty() && lines[1].error.is_some());
        assert_eq!(lines[2].organs[0].as_str(), "liver");
    }

    #[test]
    fn a_malformed_line_is_a_typed_error() {
        let err = ground_jsonl(&grounder(), "{\"id\":1}\n".as_bytes(), Vec::new());
        assert!(matches!(err, Err(JsonlError::Parse { line: 1, .. })));
        let binary: &[u8] = &[0xff, 0xfe, b'\n'];
        assert!(matches!(
            ground_jsonl(&grounder(), binary, Vec::new()),
            Err(JsonlError::Read { line: 1, .. })
        ));
    }
}
