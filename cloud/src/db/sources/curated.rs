//! `cloud/data/curated.tsv`: common clinical knowledge written for SAMe, every row with a
//! citation to a textbook, guideline or paper.

use same_schemas::vocab::{LocationKey, OrganKey};

use super::super::BuildError;
use super::super::unit::{Basis, SourceId, Unit};

const CURATED_TSV: &str = include_str!("../../../data/curated.tsv");
const TABLE: &str = "cloud/data/curated.tsv";

/// The curated units. A row naming an unknown organ or a malformed location is an error.
pub fn units() -> Result<Vec<Unit>, BuildError> {
    let mut out = Vec::new();
    for (i, line) in CURATED_TSV.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let line_no = i + 1;
        let f: Vec<&str> = line.split('\t').map(str::trim).collect();
        let [symptom, diagnosis, organ, locations, citation] = f.as_slice() else {
            return Err(BuildError::parse(TABLE, line_no, "expected 5 fields"));
        };
        if citation.is_empty() || symptom.is_empty() {
            return Err(BuildError::parse(
                TABLE,
                line_no,
                "empty symptom or citation",
            ));
        }
        let organ = OrganKey::new(organ)
            .ok_or_else(|| BuildError::parse(TABLE, line_no, format!("unknown organ `{organ}`")))?;
        let locations = locations
            .split('|')
            .map(|l| {
                LocationKey::new(l)
                    .ok_or_else(|| BuildError::parse(TABLE, line_no, format!("bad location `{l}`")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let basis = Basis {
            source: SourceId::Curated,
            reference: (*citation).to_owned(),
            excerpt: format!("{symptom} -> {diagnosis} ({organ})"),
        };
        let diagnosis = Some(*diagnosis).filter(|d| !d.is_empty());
        out.push(Unit::new(symptom, diagnosis, organ, locations, basis));
    }
    Ok(out)
}
