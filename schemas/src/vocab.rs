//! The target vocabulary: organ keys, location keys per organ, and the one table that maps
//! dataset label names to organ keys.
//!
//! Organ keys are the `organ_key` column of the semantic prior's `organs.tsv`; location keys
//! are the bare part after the dot in `locations.tsv`, extended for the broad organs by
//! `locations_extra.tsv` (each row with its source). Both tables are compiled in from
//! `schemas/data/`, so no run-time file is needed.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt;
use std::sync::LazyLock;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The location key for the organ as a whole.
pub const WHOLE: &str = "whole";
/// Accepted wherever a target is named, as an alias of [`WHOLE`].
pub const CENTROID_ALIAS: &str = "centroid";

const ORGANS_TSV: &str = include_str!("../data/organs.tsv");
const LOCATIONS_TSV: &str = include_str!("../data/locations.tsv");
/// Locations of the broad organs that `locations.tsv` leaves empty (joint, tendon,
/// lymph_node, ...), one cited source per row: `organ_key, location_key, label, source`.
pub const LOCATIONS_EXTRA_TSV: &str = include_str!("../data/locations_extra.tsv");
const LABEL_MAP_TSV: &str = include_str!("../data/label_map.tsv");

/// One row of the organ vocabulary.
#[derive(Debug, Clone)]
pub struct OrganInfo {
    pub key: &'static str,
    pub label: &'static str,
    pub body_region: &'static str,
    /// `left`, `right` or empty.
    pub laterality: &'static str,
    /// Bare location keys of this organ, `whole` first.
    pub locations: Vec<&'static str>,
}

/// A source of labelled anatomy whose label names [`organ_for_label`] maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LabelSource {
    /// ICRP 110 phantoms, by the `group` column of their label table.
    Icrp,
    /// TotalSegmentator class names.
    TotalSegmentator,
    /// HuBMAP CCF Visible Human file names.
    Hubmap,
    /// The organ names of the SAMe paper's ARI evaluation (11 organs).
    Paper,
}

impl LabelSource {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "icrp" => Self::Icrp,
            "totalsegmentator" => Self::TotalSegmentator,
            "hubmap" => Self::Hubmap,
            "paper" => Self::Paper,
            _ => return None,
        })
    }
}

struct Vocabulary {
    organs: Vec<OrganInfo>,
    index: BTreeMap<&'static str, usize>,
    labels: BTreeMap<(LabelSource, &'static str), Vec<&'static str>>,
}

fn rows(tsv: &'static str) -> impl Iterator<Item = Vec<&'static str>> {
    tsv.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split('\t').collect())
}

static VOCAB: LazyLock<Vocabulary> = LazyLock::new(|| {
    let mut organs = Vec::new();
    let mut index = BTreeMap::new();
    for r in rows(ORGANS_TSV) {
        index.insert(r[0], organs.len());
        organs.push(OrganInfo {
            key: r[0],
            label: r.get(1).copied().unwrap_or(""),
            body_region: r.get(2).copied().unwrap_or(""),
            laterality: r.get(3).copied().unwrap_or(""),
            locations: vec![WHOLE],
        });
    }
    for r in rows(LOCATIONS_TSV).chain(rows(LOCATIONS_EXTRA_TSV)) {
        if let Some(&i) = index.get(r[0])
            && r[1] != WHOLE
            && !organs[i].locations.contains(&r[1])
        {
            organs[i].locations.push(r[1]);
        }
    }
    let mut labels: BTreeMap<(LabelSource, &'static str), Vec<&'static str>> = BTreeMap::new();
    for r in rows(LABEL_MAP_TSV) {
        if let (Some(src), Some(organ)) = (LabelSource::parse(r[0]), index.get_key_value(r[2])) {
            labels.entry((src, r[1])).or_default().push(organ.0);
        }
    }
    Vocabulary {
        organs,
        index,
        labels,
    }
});

/// All organs of the vocabulary, in table order.
pub fn organs() -> &'static [OrganInfo] {
    &VOCAB.organs
}

/// The organ keys that a dataset label stands for: usually one, two for the paper's "lung".
/// Empty when the label is not an organ of the vocabulary (bones, skin, background).
pub fn organ_for_label(source: LabelSource, label: &str) -> Vec<OrganKey> {
    VOCAB
        .labels
        .get(&(source, label))
        .map(|v| v.iter().filter_map(|k| OrganKey::new(k)).collect())
        .unwrap_or_default()
}

/// An organ key of the vocabulary. Invalid keys cannot be constructed or deserialized.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct OrganKey(&'static str);

impl OrganKey {
    /// The key, if it is in the vocabulary.
    pub fn new(key: &str) -> Option<Self> {
        VOCAB.index.get_key_value(key).map(|(k, _)| Self(k))
    }

    /// The key as text.
    pub fn as_str(self) -> &'static str {
        self.0
    }

    /// The organ's vocabulary row.
    pub fn info(self) -> &'static OrganInfo {
        &VOCAB.organs[VOCAB.index[self.0]]
    }

    /// Whether `location` (a bare key; `centroid` counts as `whole`) is one of this organ's.
    pub fn has_location(self, location: &LocationKey) -> bool {
        self.info().locations.contains(&location.as_str())
    }
}

impl fmt::Display for OrganKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

impl fmt::Debug for OrganKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "OrganKey({})", self.0)
    }
}

impl std::str::FromStr for OrganKey {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::new(s).ok_or_else(|| format!("unknown organ key `{s}`"))
    }
}

impl Serialize for OrganKey {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0)
    }
}

impl<'de> Deserialize<'de> for OrganKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = Cow::<'de, str>::deserialize(d)?;
        Self::new(&s).ok_or_else(|| serde::de::Error::custom(format!("unknown organ key `{s}`")))
    }
}

impl JsonSchema for OrganKey {
    fn schema_name() -> Cow<'static, str> {
        "OrganKey".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        let keys: Vec<&str> = organs().iter().map(|o| o.key).collect();
        json_schema!({
            "type": "string",
            "enum": keys,
            "description": "An organ key of the SAMe vocabulary (organs.tsv)"
        })
    }
}

/// A bare location key within an organ, snake_case (`porta_hepatis`, `upper_pole`, `whole`).
/// `centroid` is read as `whole`. Whether it belongs to a given organ is checked by the
/// message that pairs the two (see [`OrganKey::has_location`]).
#[derive(Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LocationKey(Cow<'static, str>);

impl LocationKey {
    /// The organ as a whole.
    pub const WHOLE: LocationKey = LocationKey(Cow::Borrowed(WHOLE));

    /// A location key, if `key` is bare snake_case (1-64 chars of `[a-z0-9_]`).
    pub fn new(key: &str) -> Option<Self> {
        if key == CENTROID_ALIAS {
            return Some(Self::WHOLE);
        }
        let ok = !key.is_empty()
            && key.len() <= 64
            && key.as_bytes()[0].is_ascii_lowercase()
            && key
                .bytes()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == b'_');
        ok.then(|| Self(Cow::Owned(key.to_owned())))
    }

    /// The key as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether this is the organ as a whole.
    pub fn is_whole(&self) -> bool {
        self.0 == WHOLE
    }
}

impl fmt::Display for LocationKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl fmt::Debug for LocationKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "LocationKey({})", self.0)
    }
}

impl std::str::FromStr for LocationKey {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::new(s).ok_or_else(|| format!("`{s}` is not a bare snake_case location key"))
    }
}

impl Serialize for LocationKey {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for LocationKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = Cow::<'de, str>::deserialize(d)?;
        Self::new(&s).ok_or_else(|| {
            serde::de::Error::custom(format!("`{s}` is not a bare snake_case location key"))
        })
    }
}

impl JsonSchema for LocationKey {
    fn schema_name() -> Cow<'static, str> {
        "LocationKey".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "string",
            "pattern": "^[a-z][a-z0-9_]{0,63}$",
            "description": "A bare location key within an organ (locations.tsv); `centroid` is an alias of `whole`"
        })
    }
}
