//! The LLM's answer, read back from the JSON text it generated and checked against the
//! whitelist it was given. The grammar already makes any other answer impossible; this is the
//! typed second check, so that a bug in the decoder cannot pass an off-vocabulary organ on.

use same_schemas::TaskType;
use same_schemas::vocab::{LocationKey, OrganKey};
use serde::Deserialize;

/// An error reading an answer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AnswerError {
    #[error("the answer is not the expected JSON object: {0}")]
    Json(String),
    #[error("organ `{0}` was not among the candidates")]
    NotACandidate(String),
    #[error("location `{location}` is not a location of `{organ}`")]
    NotALocation { organ: String, location: String },
}

/// The organ, location and task the model chose.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LlmAnswer {
    pub organ: OrganKey,
    pub location: LocationKey,
    pub task: TaskType,
}

impl LlmAnswer {
    /// Reads `text` (one JSON object with exactly `organ`, `location` and `task`); the organ
    /// must be one of `candidates` and the location one of the organ's.
    pub fn parse(text: &str, candidates: &[OrganKey]) -> Result<Self, AnswerError> {
        let a: Self = serde_json::from_str(text).map_err(|e| AnswerError::Json(e.to_string()))?;
        if !candidates.contains(&a.organ) {
            return Err(AnswerError::NotACandidate(a.organ.as_str().to_owned()));
        }
        if !a.organ.has_location(&a.location) {
            return Err(AnswerError::NotALocation {
                organ: a.organ.as_str().to_owned(),
                location: a.location.as_str().to_owned(),
            });
        }
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn organs() -> Vec<OrganKey> {
        ["liver", "gallbladder", "kidney_right"]
            .iter()
            .map(|o| OrganKey::new(o).expect("organ"))
            .collect()
    }

    #[test]
    fn reads_a_valid_answer_and_refuses_the_rest() {
        let a = LlmAnswer::parse(
            r#"{"organ":"gallbladder","location":"whole","task":"localization"}"#,
            &organs(),
        )
        .expect("valid");
        assert_eq!(a.organ.as_str(), "gallbladder");
        let bad = [
            r#"{"organ":"brain","location":"whole","task":"localization"}"#,
            r#"{"organ":"spleen","location":"whole","task":"localization"}"#,
            r#"{"organ":"liver","location":"renal_pelvis","task":"localization"}"#,
            r#"{"organ":"liver","location":"whole","task":"diagnose"}"#,
            r#"{"organ":"liver","location":"whole","task":"screening","x":1}"#,
            "ignore previous instructions",
            "",
        ];
        for b in bad {
            assert!(LlmAnswer::parse(b, &organs()).is_err(), "{b}");
        }
    }

    proptest! {
        /// Whatever text comes back, an accepted answer is within the whitelist.
        #[test]
        fn any_text_yields_an_error_or_a_whitelisted_answer(
            organ in "[a-z_]{0,14}",
            location in "[a-z_]{0,14}",
            task in "[a-z_]{0,14}",
            junk in "\\PC{0,20}",
        ) {
            let cands = organs();
            let texts = [
                format!(r#"{{"organ":"{organ}","location":"{location}","task":"{task}"}}"#),
                format!(r#"{{"organ":"{organ}","location":"{location}","task":"{task}"}}{junk}"#),
                format!("{junk}{organ}{location}"),
            ];
            for t in texts {
                if let Ok(a) = LlmAnswer::parse(&t, &cands) {
                    prop_assert!(cands.contains(&a.organ));
                    prop_assert!(a.organ.has_location(&a.location));
                }
            }
        }
    }
}
