//! Label tables (`labels.tsv` of ICRP 110, `classes.tsv` of TotalSegmentator): which voxel
//! ids make each organ, bone and the body.
//!
//! A table is tab-separated with a header naming at least `id` and `group` (and `name` for
//! TotalSegmentator). Organs map through [`organ_for_label`]: ICRP by `group`,
//! TotalSegmentator by `name`. Bones map by `group`: `ribs` → `rib_cage`, `sternum`,
//! `spine_cervical`/`spine_thoracic`/`spine_lumbar` → `spine`, `pelvis`, `sacrum`. Keypoint
//! sources by `group`: `femur`, `humerus`, `spine_cervical`, `spine_thoracic`. The skin is the
//! body mask `label > 0`, and only for a table that has a `skin` group (a segmentation that
//! labels the whole body; TotalSegmentator labels organs only).

use std::collections::BTreeMap;
use std::path::Path;

use same_schemas::vocab::{LabelSource, OrganKey, organ_for_label};

use crate::ari::error::AriError;

/// The label source of a table, and which column names its organs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableKind {
    Icrp,
    TotalSegmentator,
}

impl TableKind {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "icrp" => Some(TableKind::Icrp),
            "totalsegmentator" => Some(TableKind::TotalSegmentator),
            _ => None,
        }
    }
}

/// The voxel ids (sorted) of every structure a table defines.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LabelTable {
    pub organs: BTreeMap<OrganKey, Vec<u16>>,
    pub bones: BTreeMap<&'static str, Vec<u16>>,
    /// Ids by raw `group` (for keypoints).
    pub groups: BTreeMap<String, Vec<u16>>,
    /// Whether the table labels the whole body (has a `skin` group).
    pub labels_body: bool,
}

fn bone_of_group(group: &str) -> Option<&'static str> {
    Some(match group {
        "ribs" => "rib_cage",
        "sternum" => "sternum",
        "spine_cervical" | "spine_thoracic" | "spine_lumbar" => "spine",
        "pelvis" => "pelvis",
        "sacrum" => "sacrum",
        _ => return None,
    })
}

impl LabelTable {
    pub fn read(path: &Path, kind: TableKind) -> Result<Self, AriError> {
        let text = std::fs::read_to_string(path).map_err(|e| AriError::io(path, e))?;
        Self::parse(&text, kind).map_err(|message| AriError::LabelTable {
            path: path.to_owned(),
            message,
        })
    }

    pub fn parse(text: &str, kind: TableKind) -> Result<Self, String> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<&str> = lines.next().ok_or("empty table")?.split('\t').collect();
        let col = |name: &str| {
            header
                .iter()
                .position(|h| h.trim() == name)
                .ok_or_else(|| format!("no `{name}` column"))
        };
        let (id_col, group_col) = (col("id")?, col("group")?);
        let name_col = match kind {
            TableKind::TotalSegmentator => Some(col("name")?),
            TableKind::Icrp => None,
        };
        let mut t = LabelTable::default();
        for (n, line) in lines.enumerate() {
            let f: Vec<&str> = line.split('\t').collect();
            let get = |c: usize| {
                f.get(c)
                    .map(|s| s.trim())
                    .ok_or_else(|| format!("row {}: too few columns", n + 2))
            };
            let id: u16 = get(id_col)?
                .parse()
                .map_err(|e| format!("row {}: id: {e}", n + 2))?;
            let group = get(group_col)?;
            if id == 0 {
                continue;
            }
            t.labels_body |= group == "skin";
            t.groups.entry(group.to_owned()).or_default().push(id);
            let (source, label) = match name_col {
                Some(c) => (LabelSource::TotalSegmentator, get(c)?),
                None => (LabelSource::Icrp, group),
            };
            for organ in organ_for_label(source, label) {
                t.organs.entry(organ).or_default().push(id);
            }
            if let Some(bone) = bone_of_group(group) {
                t.bones.entry(bone).or_default().push(id);
            }
        }
        for ids in t
            .organs
            .values_mut()
            .chain(t.bones.values_mut())
            .chain(t.groups.values_mut())
        {
            ids.sort_unstable();
            ids.dedup();
        }
        Ok(t)
    }

    /// Ids of the named raw groups, merged and sorted.
    pub fn group_ids(&self, groups: &[&str]) -> Vec<u16> {
        let mut ids: Vec<u16> = groups
            .iter()
            .filter_map(|g| self.groups.get(*g))
            .flatten()
            .copied()
            .collect();
        ids.sort_unstable();
        ids
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icrp_groups_and_totalsegmentator_names_map_to_organs() {
        let icrp = "id\tname\tgroup\n0\tair\tbackground\n89\tKidney, left cortex\tleft_kidney\n90\tKidney, left medulla\tleft_kidney\n43\tRibs\tribs\n122\tSkin\tskin\n";
        let t = LabelTable::parse(icrp, TableKind::Icrp).unwrap();
        let kidney = OrganKey::new("kidney_left").unwrap();
        assert_eq!(t.organs[&kidney], vec![89, 90]);
        assert_eq!(t.bones["rib_cage"], vec![43]);
        assert!(t.labels_body);
        let ts = "id\tname\tgroup\n52\taorta\taorta\n27\tvertebrae_L5\tspine_lumbar\n";
        let t = LabelTable::parse(ts, TableKind::TotalSegmentator).unwrap();
        assert_eq!(t.organs[&OrganKey::new("aorta").unwrap()], vec![52]);
        assert_eq!(t.bones["spine"], vec![27]);
        assert!(!t.labels_body);
        assert!(LabelTable::parse("id\tname\n1\tx\n", TableKind::Icrp).is_err());
    }
}
