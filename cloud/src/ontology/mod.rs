//! The CSG ontology: organ keys (from `same_schemas::vocab`), the location set of each organ,
//! organ synonyms and lay terms, body regions, and laterality, with a normaliser from free
//! text to [`OrganKey`] and bare [`LocationKey`]s restricted to the organ's set.
//!
//! The tables live in `cloud/data/` and are compiled in, so no run-time file is needed:
//! - `organ_terms.tsv`: term → organ(s), with kind (label, synonym, lay, stem) and source;
//! - `regions.tsv`: body-region phrases ("right upper quadrant", "flank", "tummy") → the
//!   structures beneath them, each row with a textbook or guideline citation;
//! - `locations_extra.tsv`: locations of the broad organs that `locations.tsv` leaves empty.

mod laterality;
mod lexicon;
mod locations;
mod tables;
pub mod text;

use std::collections::BTreeSet;

use same_schemas::vocab::{LocationKey, OrganKey};

pub use laterality::{Anatomy, Laterality, Side};
pub use lexicon::{Lexicon, Match, MatchRule};
pub use locations::LocationSets;
pub use tables::{ExtraLocation, OrganTerm, RegionTerm, Target, TermKind};

/// A committed ontology table is malformed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{table} line {line}: {reason}")]
pub struct OntologyError {
    pub table: &'static str,
    pub line: usize,
    pub reason: String,
}

impl OntologyError {
    fn table(table: &'static str, line: usize, reason: impl Into<String>) -> Self {
        Self {
            table,
            line,
            reason: reason.into(),
        }
    }
}

/// Whether a mention names the organ or a body region over it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum MentionKind {
    Organ,
    Region,
}

/// An organ found in a text, with the locations the text names for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OrganMention {
    pub organ: OrganKey,
    /// Locations of `organ`, in the order found; never empty (`whole` at least).
    pub locations: Vec<LocationKey>,
    pub kind: MentionKind,
    /// Token range `[start, end)` of the mention in [`text::tokenize`] of the text.
    pub start: usize,
    pub end: usize,
}

#[derive(Debug, Clone)]
struct Entry {
    targets: Vec<Target>,
    kind: MentionKind,
}

/// The loaded ontology and its normaliser.
#[derive(Debug, Clone)]
pub struct Ontology {
    locations: LocationSets,
    extra: Vec<ExtraLocation>,
    terms: Lexicon<Entry>,
    location_terms: Lexicon<LocationKey>,
    organ_terms: Vec<OrganTerm>,
    regions: Vec<RegionTerm>,
}

impl Ontology {
    /// Parses and checks the committed tables: every organ and location they name must be
    /// in the vocabulary and in the organ's location set.
    pub fn load() -> Result<Self, OntologyError> {
        let extra = tables::extra_locations()?;
        let locations = LocationSets::new();
        let organ_terms = tables::organ_terms()?;
        let regions = tables::regions()?;
        let mut terms = Lexicon::default();
        for (table, term, targets, rule, kind) in organ_terms
            .iter()
            .map(|t| {
                let rule = if t.kind == TermKind::Stem {
                    MatchRule::Stem
                } else {
                    MatchRule::Exact
                };
                (
                    "organ_terms.tsv",
                    &t.term,
                    &t.targets,
                    rule,
                    MentionKind::Organ,
                )
            })
            .chain(regions.iter().map(|r| {
                (
                    "regions.tsv",
                    &r.term,
                    &r.targets,
                    MatchRule::Exact,
                    MentionKind::Region,
                )
            }))
        {
            check_targets(&locations, table, term, targets)?;
            let entry = Entry {
                targets: targets.clone(),
                kind,
            };
            if !terms.insert(&text::canonical(term), rule, entry) {
                return Err(OntologyError::table(table, 0, format!("bad term `{term}`")));
            }
        }
        let mut location_terms = Lexicon::default();
        for (_, location) in locations.iter() {
            if !location.is_whole() {
                location_terms.insert(
                    &location.as_str().replace('_', " "),
                    MatchRule::Exact,
                    location.clone(),
                );
            }
        }
        Ok(Self {
            locations,
            extra,
            terms,
            location_terms,
            organ_terms,
            regions,
        })
    }

    /// The location set of every organ.
    pub fn locations(&self) -> &LocationSets {
        &self.locations
    }

    /// The rows of `locations_extra.tsv`.
    pub fn extra_locations(&self) -> &[ExtraLocation] {
        &self.extra
    }

    /// The rows of `organ_terms.tsv`.
    pub fn organ_terms(&self) -> &[OrganTerm] {
        &self.organ_terms
    }

    /// The rows of `regions.tsv`.
    pub fn regions(&self) -> &[RegionTerm] {
        &self.regions
    }

    /// Every organ a text names, directly or through a body region, in text order. Paired
    /// organs take the side stated next to them (both sides, right first, when none is).
    /// Location words of the same clause that belong to the organ are attached to it.
    pub fn organ_mentions(&self, text: &str) -> Vec<OrganMention> {
        let tokens = text::tokenize(text);
        let located = self.location_terms.find(&tokens);
        let mut out = Vec::new();
        for m in self.terms.find(&tokens) {
            let laterality = laterality::laterality_at(&tokens, m.start, m.end);
            let clause = tokens[m.start].clause;
            for target in &m.payload.targets {
                for organ in target.anatomy.resolve(laterality) {
                    let mut locs: Vec<LocationKey> = target.locations.clone();
                    for l in &located {
                        if tokens[l.start].clause == clause
                            && self.locations.contains(organ, l.payload)
                            && !locs.contains(l.payload)
                        {
                            locs.push(l.payload.clone());
                        }
                    }
                    if locs.is_empty() {
                        locs.push(LocationKey::WHOLE);
                    }
                    out.push(OrganMention {
                        organ,
                        locations: locs,
                        kind: m.payload.kind,
                        start: m.start,
                        end: m.end,
                    });
                }
            }
        }
        out
    }

    /// The distinct organs a text names, in order of first mention.
    pub fn organs_in(&self, text: &str) -> Vec<OrganKey> {
        let mut seen = BTreeSet::new();
        self.organ_mentions(text)
            .into_iter()
            .map(|m| m.organ)
            .filter(|o| seen.insert(*o))
            .collect()
    }

    /// The locations of `organ` that a text names, in text order (no `whole` fallback).
    pub fn locations_in(&self, organ: OrganKey, text: &str) -> Vec<LocationKey> {
        let tokens = text::tokenize(text);
        let mut out: Vec<LocationKey> = Vec::new();
        for m in self.location_terms.find(&tokens) {
            if self.locations.contains(organ, m.payload) && !out.contains(m.payload) {
                out.push(m.payload.clone());
            }
        }
        out
    }
}

fn check_targets(
    locations: &LocationSets,
    table: &'static str,
    term: &str,
    targets: &[Target],
) -> Result<(), OntologyError> {
    for t in targets {
        for organ in t.anatomy.resolve(Laterality::Both) {
            if let Some(l) = t.locations.iter().find(|l| !locations.contains(organ, l)) {
                return Err(OntologyError::table(
                    table,
                    0,
                    format!("term `{term}`: `{l}` is not a location of `{organ}`"),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ontology() -> Ontology {
        Ontology::load().expect("committed tables are valid")
    }

    fn key(k: &str) -> OrganKey {
        OrganKey::new(k).expect("vocabulary key")
    }

    fn loc(k: &str) -> LocationKey {
        LocationKey::new(k).expect("location key")
    }

    #[test]
    fn broad_organs_have_extra_locations() {
        let o = ontology();
        for organ in [
            "joint",
            "tendon",
            "lymph_node",
            "soft_tissue",
            "muscle",
            "pericardium",
            "neck_lymph_node",
            "upper_limb_veins",
        ] {
            assert!(o.locations().of(key(organ)).count() > 2, "{organ}");
        }
        assert!(o.locations().contains(key("joint"), &loc("knee")));
        assert!(o.locations().contains(key("liver"), &loc("porta_hepatis")));
        assert!(!o.locations().contains(key("liver"), &loc("knee")));
    }

    #[test]
    fn laterality_picks_the_side() {
        let o = ontology();
        assert_eq!(o.organs_in("pain in the left kidney"), [key("kidney_left")]);
        assert_eq!(
            o.organs_in("renal colic"),
            [key("kidney_right"), key("kidney_left")]
        );
        assert_eq!(
            o.organs_in("right flank pain"),
            [key("kidney_right"), key("ureter")]
        );
    }

    #[test]
    fn lay_terms_and_regions_map_to_organs() {
        let o = ontology();
        let ruq = o.organs_in("pain in the right upper quadrant after fatty meals");
        assert_eq!(ruq.first(), Some(&key("liver")));
        assert!(ruq.contains(&key("gallbladder")));
        assert!(o.organs_in("my tummy hurts").contains(&key("pancreas")));
        assert_eq!(o.organs_in("swollen testicle"), [key("testis")]);
        assert_eq!(o.organs_in("hepatomegaly"), [key("liver")]);
    }

    #[test]
    fn locations_are_restricted_to_the_organ() {
        let o = ontology();
        let m = o.organ_mentions("stone in the gallbladder neck");
        assert_eq!(m[0].organ, key("gallbladder"));
        assert_eq!(m[0].locations, [loc("neck")]);
        let m = o.organ_mentions("liver lesion near the porta hepatis, knee pain");
        assert_eq!(m[0].locations, [loc("porta_hepatis")]);
        assert_eq!(
            o.locations_in(key("pancreas"), "mass in the pancreatic head"),
            [loc("head")]
        );
        assert!(
            o.locations_in(key("pancreas"), "mass in the knee")
                .is_empty()
        );
        let m = o.organ_mentions("a liver");
        assert_eq!(m[0].locations, [LocationKey::WHOLE]);
    }
}
