//! The committed ontology tables of `cloud/data/`, compiled in and parsed on load.

use same_schemas::vocab::{LocationKey, OrganKey};

use super::OntologyError;
use super::laterality::Anatomy;

pub(super) const ORGAN_TERMS_TSV: &str = include_str!("../../data/organ_terms.tsv");
pub(super) const REGIONS_TSV: &str = include_str!("../../data/regions.tsv");
pub(super) const LOCATIONS_EXTRA_TSV: &str = same_schemas::vocab::LOCATIONS_EXTRA_TSV;

/// A structure with the locations a term points to within it (empty: the whole structure).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    pub anatomy: Anatomy,
    pub locations: Vec<LocationKey>,
}

/// How an organ term relates to the organ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TermKind {
    Label,
    Synonym,
    Lay,
    /// A combining form matched as a word prefix (`hepat-`).
    Stem,
}

/// A row of `organ_terms.tsv`.
#[derive(Debug, Clone)]
pub struct OrganTerm {
    pub term: String,
    pub targets: Vec<Target>,
    pub kind: TermKind,
    pub source: String,
}

/// A row of `regions.tsv`: a body-region phrase and the structures it overlies.
#[derive(Debug, Clone)]
pub struct RegionTerm {
    pub term: String,
    pub targets: Vec<Target>,
    pub source: String,
}

/// A row of `locations_extra.tsv`.
#[derive(Debug, Clone)]
pub struct ExtraLocation {
    pub organ: OrganKey,
    pub location: LocationKey,
    pub label: String,
    pub source: String,
}

/// The data rows of a TSV with its header, as (1-based line number, fields).
fn rows(
    table: &'static str,
    tsv: &'static str,
    columns: usize,
) -> Result<Vec<(usize, Vec<&'static str>)>, OntologyError> {
    let mut out = Vec::new();
    for (i, line) in tsv.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split('\t').map(str::trim).collect();
        if fields.len() != columns || fields.iter().any(|f| f.is_empty()) {
            return Err(OntologyError::table(
                table,
                i + 1,
                format!("expected {columns} non-empty fields"),
            ));
        }
        out.push((i + 1, fields));
    }
    Ok(out)
}

/// Parses a `name[:loc|loc]` target.
fn target(table: &'static str, line: usize, spec: &str) -> Result<Target, OntologyError> {
    let (name, locs) = spec.split_once(':').unwrap_or((spec, ""));
    let anatomy = Anatomy::named(name)
        .ok_or_else(|| OntologyError::table(table, line, format!("unknown organ `{name}`")))?;
    let locations = locs
        .split('|')
        .filter(|l| !l.is_empty())
        .map(|l| {
            LocationKey::new(l)
                .ok_or_else(|| OntologyError::table(table, line, format!("bad location `{l}`")))
        })
        .collect::<Result<_, _>>()?;
    Ok(Target { anatomy, locations })
}

fn targets(
    table: &'static str,
    line: usize,
    specs: &str,
    separator: char,
) -> Result<Vec<Target>, OntologyError> {
    specs
        .split(separator)
        .filter(|s| !s.is_empty())
        .map(|s| target(table, line, s))
        .collect()
}

pub(super) fn organ_terms() -> Result<Vec<OrganTerm>, OntologyError> {
    const T: &str = "organ_terms.tsv";
    rows(T, ORGAN_TERMS_TSV, 4)?
        .into_iter()
        .map(|(line, f)| {
            let kind = match f[2] {
                "label" => TermKind::Label,
                "synonym" => TermKind::Synonym,
                "lay" => TermKind::Lay,
                "stem" => TermKind::Stem,
                other => {
                    return Err(OntologyError::table(
                        T,
                        line,
                        format!("unknown kind `{other}`"),
                    ));
                }
            };
            Ok(OrganTerm {
                term: f[0].to_lowercase(),
                targets: targets(T, line, f[1], ',')?,
                kind,
                source: f[3].to_owned(),
            })
        })
        .collect()
}

pub(super) fn regions() -> Result<Vec<RegionTerm>, OntologyError> {
    const T: &str = "regions.tsv";
    rows(T, REGIONS_TSV, 3)?
        .into_iter()
        .map(|(line, f)| {
            Ok(RegionTerm {
                term: f[0].to_lowercase(),
                targets: targets(T, line, f[1], ' ')?,
                source: f[2].to_owned(),
            })
        })
        .collect()
}

pub(super) fn extra_locations() -> Result<Vec<ExtraLocation>, OntologyError> {
    const T: &str = "locations_extra.tsv";
    rows(T, LOCATIONS_EXTRA_TSV, 4)?
        .into_iter()
        .map(|(line, f)| {
            let organ = OrganKey::new(f[0]).ok_or_else(|| {
                OntologyError::table(T, line, format!("unknown organ `{}`", f[0]))
            })?;
            let location = LocationKey::new(f[1])
                .ok_or_else(|| OntologyError::table(T, line, format!("bad location `{}`", f[1])))?;
            Ok(ExtraLocation {
                organ,
                location,
                label: f[2].to_owned(),
                source: f[3].to_owned(),
            })
        })
        .collect()
}
