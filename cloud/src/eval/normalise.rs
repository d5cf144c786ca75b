//! Key normalisation of the reference scorer (`shared/eval/score_csg.py`), applied to gold
//! and prediction alike unless scoring is strict: organ keys of the semantic tables that the
//! labels do not use become an organ and location of the label vocabulary, and location
//! synonyms become their canonical key.

use std::collections::BTreeMap;

/// Organ keys that are not label keys → (label organ, added location).
const ORGAN_ALIAS: [(&str, &str, Option<&str>); 7] = [
    ("axillary_lymph_node", "lymph_node", Some("axillary")),
    ("cervical_lymph_node", "neck_lymph_node", None),
    ("hip_joint", "joint", Some("hip")),
    ("duodenum", "small_intestine", Some("duodenum")),
    ("epididymis", "scrotum", Some("epididymis")),
    ("subcutaneous_tissue", "soft_tissue", None),
    ("inguinal_canal", "abdominal_wall", Some("inguinal_region")),
];

/// Location synonyms per organ → canonical key.
const LOCATION_ALIAS: &[(&str, &[(&str, &str)])] = &[
    (
        "peritoneal_cavity",
        &[
            ("morison_pouch", "hepatorenal_recess"),
            ("pelvis", "pelvic_cavity"),
            ("rectouterine_pouch", "pelvic_cavity"),
            ("rectovesical_pouch", "pelvic_cavity"),
            ("subphrenic_space", "right_subphrenic"),
        ],
    ),
    (
        "aorta",
        &[
            ("abdominal_aorta", "abdominal"),
            ("infrarenal_aorta", "infrarenal"),
            ("thoracic_aorta", "descending_thoracic"),
            ("descending", "descending_thoracic"),
        ],
    ),
    (
        "urinary_bladder",
        &[("bladder_wall", "wall"), ("bladder_neck", "neck")],
    ),
    (
        "ureter",
        &[
            ("ureteropelvic_junction", "pelviureteric_junction"),
            ("upj", "pelviureteric_junction"),
            ("uvj", "ureterovesical_junction"),
        ],
    ),
    (
        "uterus",
        &[
            ("endometrial_cavity", "cavity"),
            ("lower_uterine_segment", "isthmus"),
        ],
    ),
    ("breast", &[("retroareolar", "subareolar")]),
    (
        "pericardium",
        &[
            ("pericardial_space", "pericardial_cavity"),
            ("whole", "pericardial_cavity"),
            ("pericardium", "pericardial_cavity"),
        ],
    ),
    (
        "portal_vein",
        &[
            ("main_portal_vein", "whole"),
            ("splenic_confluence", "confluence"),
        ],
    ),
    (
        "colon",
        &[
            ("sigmoid_colon", "sigmoid"),
            ("descending_colon", "descending"),
            ("ascending_colon", "ascending"),
            ("transverse_colon", "transverse"),
        ],
    ),
    ("lung_right", &[("base", "lower_lobe")]),
    ("lung_left", &[("base", "lower_lobe")]),
    (
        "pleura",
        &[
            ("costophrenic_recess", "costodiaphragmatic_recess"),
            ("pleural_space", "pleural_cavity"),
            ("pleural_line", "parietal_pleura"),
        ],
    ),
    ("neck_lymph_node", &[("cervical_chain", "whole")]),
    (
        "carotid_artery",
        &[
            ("carotid_bifurcation", "bifurcation"),
            ("internal_carotid", "internal"),
            ("external_carotid", "external"),
        ],
    ),
    ("jugular_vein", &[("internal_jugular_vein", "internal")]),
    ("abdominal_wall", &[("umbilical_region", "umbilicus")]),
    (
        "placenta",
        &[
            ("placental_edge", "internal_os"),
            ("retroplacental_space", "decidua_basalis"),
        ],
    ),
    ("fetus", &[("amniotic_fluid", "amniotic_cavity")]),
];

fn location_alias<'a>(organ: &str, location: &'a str) -> &'a str {
    LOCATION_ALIAS
        .iter()
        .find(|(o, _)| *o == organ)
        .and_then(|(_, m)| m.iter().find(|(from, _)| *from == location))
        .map_or(location, |(_, to)| to)
}

/// Organs in order and their locations, as the scorer compares them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Normalised {
    pub organs: Vec<String>,
    pub locations: BTreeMap<String, Vec<String>>,
}

impl Normalised {
    fn add(&mut self, organ: &str, locations: &[&str]) {
        if !self.organs.iter().any(|o| o == organ) {
            self.organs.push(organ.to_owned());
        }
        let list = self.locations.entry(organ.to_owned()).or_default();
        for l in locations {
            let l = location_alias(organ, l);
            if !list.iter().any(|x| x == l) {
                list.push(l.to_owned());
            }
        }
    }
}

/// The scorer's `normalise(organs, locations, strict)`.
pub fn normalise(
    organs: &[String],
    locations: &BTreeMap<String, Vec<String>>,
    strict: bool,
) -> Normalised {
    if strict {
        return Normalised {
            organs: organs.to_vec(),
            locations: locations.clone(),
        };
    }
    let mut out = Normalised::default();
    let none: Vec<String> = Vec::new();
    for o in organs {
        let ls: Vec<&str> = locations
            .get(o)
            .unwrap_or(&none)
            .iter()
            .map(String::as_str)
            .collect();
        if let Some((_, target, extra)) = ORGAN_ALIAS.iter().find(|(from, _, _)| from == o) {
            let mut all: Vec<&str> = extra.iter().copied().collect();
            all.extend(ls.iter().filter(|l| !matches!(**l, "left" | "right")));
            out.add(target, &all);
        } else if o == "renal_artery" {
            let mut sides: Vec<&str> = ["right", "left"]
                .into_iter()
                .filter(|s| ls.contains(s))
                .collect();
            if sides.is_empty() {
                sides = vec!["right", "left"];
            }
            for s in sides {
                out.add(&format!("kidney_{s}"), &["renal_artery"]);
            }
        } else {
            out.add(o, &ls);
            if o == "heart"
                && ls
                    .iter()
                    .any(|l| matches!(*l, "pericardium" | "pericardial_cavity"))
            {
                out.add("pericardium", &["pericardial_cavity"]);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn aliases_map_organs_and_locations() {
        let mut locs = BTreeMap::new();
        locs.insert("hip_joint".to_owned(), strings(&["left"]));
        locs.insert(
            "peritoneal_cavity".to_owned(),
            strings(&["morison_pouch", "hepatorenal_recess"]),
        );
        locs.insert("heart".to_owned(), strings(&["pericardium"]));
        let organs = strings(&["hip_joint", "peritoneal_cavity", "renal_artery", "heart"]);
        let n = normalise(&organs, &locs, false);
        assert_eq!(
            n.organs,
            strings(&[
                "joint",
                "peritoneal_cavity",
                "kidney_right",
                "kidney_left",
                "heart",
                "pericardium"
            ])
        );
        assert_eq!(n.locations["joint"], strings(&["hip"]));
        assert_eq!(
            n.locations["peritoneal_cavity"],
            strings(&["hepatorenal_recess"])
        );
        assert_eq!(n.locations["kidney_left"], strings(&["renal_artery"]));
        assert_eq!(n.locations["pericardium"], strings(&["pericardial_cavity"]));
        let strict = normalise(&organs, &locs, true);
        assert_eq!(strict.organs, organs);
    }
}
