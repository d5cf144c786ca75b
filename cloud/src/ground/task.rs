//! Task-type inference from cue phrases of the complaint.
//!
//! The rules follow the task definitions of the CSG labelling guide, checked in its order
//! (the first that matches wins): trauma → `fast_exam`; a needle or catheter procedure →
//! `guidance`; planned re-imaging of a known or treated condition → `follow_up`; a protocol
//! examination defined by standard planes (echocardiography, obstetric biometry, neonatal
//! hips, elastography) → `standard_view`; an asymptomatic or risk-based search, or a
//! non-localising survey → `screening`; otherwise `localization`. The cue lists are written
//! from those definitions and common clinical wording, not fitted to any labelled item.

use same_schemas::TaskType;

use crate::ontology::text::canonical;

/// Cue phrases per task, in rule order; each phrase is matched on word boundaries of the
/// canonical text (lowercase words joined by single spaces).
const RULES: [(TaskType, &[&str]); 5] = [
    (
        TaskType::FastExam,
        &[
            "trauma",
            "traumatic injury",
            "motor vehicle",
            "mvc",
            "mva",
            "car accident",
            "collision",
            "blunt abdominal",
            "blunt chest",
            "penetrating",
            "stab wound",
            "gunshot",
            "fast exam",
            "fast scan",
            "efast",
            "hemoperitoneum",
            "haemoperitoneum",
            "fell from",
            "fall from",
        ],
    ),
    (
        TaskType::Guidance,
        &[
            "biopsy",
            "aspiration",
            "aspirate",
            "paracentesis",
            "thoracentesis",
            "pericardiocentesis",
            "arthrocentesis",
            "drainage",
            "drain placement",
            "central line",
            "central venous catheter",
            "picc",
            "cannulation",
            "line placement",
            "catheter placement",
            "needle",
            "guided",
            "guidance",
            "injection",
            "nerve block",
            "seed implantation",
            "brachytherapy",
            "wire localization",
            "intraoperative",
            "intra operative",
        ],
    ),
    (
        TaskType::FollowUp,
        &[
            "follow up",
            "followup",
            "surveillance of known",
            "monitoring",
            "monitor",
            "reassessment",
            "reassess",
            "re evaluation",
            "re evaluate",
            "post treatment",
            "after treatment",
            "post operative",
            "postoperative",
            "post op",
            "status post",
            "recurrence",
            "interval growth",
            "serial",
            "previously treated",
        ],
    ),
    (
        TaskType::StandardView,
        &[
            "echocardiogram",
            "echocardiography",
            "echo",
            "transthoracic",
            "ejection fraction",
            "stress echo",
            "heart murmur",
            "murmur",
            "valve",
            "cardiomyopathy",
            "heart failure",
            "pregnant",
            "pregnancy",
            "gestation",
            "gestational age",
            "weeks gestation",
            "dating",
            "biometry",
            "fetal growth",
            "fetal anatomy",
            "anatomy scan",
            "viability",
            "biophysical profile",
            "nuchal translucency",
            "cervical length",
            "hip dysplasia",
            "developmental dysplasia",
            "elastography",
            "fibroscan",
        ],
    ),
    (
        TaskType::Screening,
        &[
            "screening",
            "screen",
            "asymptomatic",
            "risk factors",
            "high risk",
            "surveillance",
            "family history",
            "bruit",
            "diffuse abdominal pain",
            "generalized abdominal pain",
            "generalised abdominal pain",
            "abdominal pain all over",
            "ovarian reserve",
        ],
    ),
];

/// The inferred task and the cue that decided it (`None` for the `localization` default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskInference {
    pub task: TaskType,
    pub cue: Option<&'static str>,
}

/// The task type of `text`, by the first rule with a matching cue.
pub fn infer_task(text: &str) -> TaskInference {
    let padded = format!(" {} ", canonical(text));
    for (task, cues) in RULES {
        if let Some(cue) = cues
            .iter()
            .copied()
            .find(|c| padded.contains(&format!(" {c} ")))
        {
            return TaskInference {
                task,
                cue: Some(cue),
            };
        }
    }
    TaskInference {
        task: TaskType::Localization,
        cue: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(text: &str) -> TaskType {
        infer_task(text).task
    }

    #[test]
    fn rules_apply_in_order() {
        assert_eq!(
            task("Restrained driver after a motor-vehicle collision, hypotensive"),
            TaskType::FastExam
        );
        assert_eq!(
            task("Ultrasound-guided biopsy of a thyroid nodule"),
            TaskType::Guidance
        );
        assert_eq!(task("Follow-up of a known renal cyst"), TaskType::FollowUp);
        assert_eq!(
            task("Echocardiogram for shortness of breath"),
            TaskType::StandardView
        );
        assert_eq!(
            task("Asymptomatic patient with cirrhosis"),
            TaskType::Screening
        );
        assert_eq!(
            task("Pain in the right upper quadrant"),
            TaskType::Localization
        );
        // Trauma outranks the procedure it may need.
        assert_eq!(
            task("trauma patient, needle decompression"),
            TaskType::FastExam
        );
    }

    #[test]
    fn cues_match_whole_words_only() {
        // "echo" must not fire inside "echogenic", nor "screen" inside "screening" twice.
        assert_eq!(
            task("echogenic focus in the kidney"),
            TaskType::Localization
        );
        let inf = infer_task("screening for abdominal aortic aneurysm");
        assert_eq!(inf.task, TaskType::Screening);
        assert_eq!(inf.cue, Some("screening"));
        assert_eq!(infer_task("").task, TaskType::Localization);
    }
}
