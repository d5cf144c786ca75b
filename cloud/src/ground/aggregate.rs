//! Similarity-weighted vote aggregation of retrieved units into ranked organs and, per organ,
//! ranked locations restricted to the organ's set.
//!
//! Each retrieved unit `i` with similarity `s_i` casts a vote of weight
//! `w_i = exp((s_i − s_1) / T)`, `s_1` the best similarity and `T` the temperature: the
//! softmax of the similarities, as in the contrastive objective the embedder was trained
//! with. An organ's share is the sum of its units' weights over the total; a location's
//! share within an organ is the weight of the organ's units that name it (each unit splits
//! its weight evenly over its locations) over the organ's weight.

use std::collections::BTreeMap;

use same_schemas::vocab::{LocationKey, OrganKey};

use crate::db::Unit;

/// A retrieved unit and its similarity to the complaint.
#[derive(Debug, Clone, Copy)]
pub struct Retrieved<'a> {
    pub unit: &'a Unit,
    pub score: f32,
}

/// An organ with its vote share and its locations' shares, best first.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganVote {
    pub organ: OrganKey,
    /// The organ's share of all votes, in `(0, 1]`.
    pub share: f64,
    /// Locations of the organ with their share of the organ's votes, best first; never
    /// empty.
    pub locations: Vec<(LocationKey, f64)>,
}

/// Accumulated vote weight, the rank at which it was first seen (for ties), and its parts.
#[derive(Debug, Default)]
struct Tally<P> {
    first: usize,
    weight: f64,
    parts: P,
}

impl<P: Default> Tally<P> {
    fn new(first: usize) -> Self {
        Self {
            first,
            weight: 0.0,
            parts: P::default(),
        }
    }
}

/// Aggregates `retrieved` into organs ranked by share (ties by first retrieval), each with
/// its ranked locations. Empty when nothing was retrieved.
pub fn aggregate(retrieved: &[Retrieved<'_>], temperature: f64) -> Vec<OrganVote> {
    let Some(best) = retrieved
        .iter()
        .map(|r| f64::from(r.score))
        .max_by(f64::total_cmp)
    else {
        return Vec::new();
    };
    let t = temperature.max(f64::MIN_POSITIVE);
    let mut organs: BTreeMap<OrganKey, Tally<BTreeMap<LocationKey, Tally<()>>>> = BTreeMap::new();
    let mut total = 0.0;
    for (rank, r) in retrieved.iter().enumerate() {
        let w = ((f64::from(r.score) - best) / t).exp();
        total += w;
        let organ = organs
            .entry(r.unit.organ)
            .or_insert_with(|| Tally::new(rank));
        organ.weight += w;
        let locations = &r.unit.locations;
        let each = w / locations.len().max(1) as f64;
        for (j, l) in locations.iter().enumerate() {
            // Order of first mention: by rank, then position in the unit (sets are small).
            let first = rank * 1024 + j.min(1023);
            let loc = organ
                .parts
                .entry(l.clone())
                .or_insert_with(|| Tally::new(first));
            loc.weight += each;
        }
    }
    let mut out: Vec<(usize, OrganVote)> = organs
        .into_iter()
        .map(
            |(
                organ,
                Tally {
                    first,
                    weight,
                    parts,
                },
            )| {
                let mut locs: Vec<(usize, LocationKey, f64)> = parts
                    .into_iter()
                    .map(|(l, t)| (t.first, l, t.weight / weight))
                    .collect();
                locs.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.cmp(&b.0)));
                let mut locations: Vec<(LocationKey, f64)> =
                    locs.into_iter().map(|(_, l, s)| (l, s)).collect();
                if locations.is_empty() {
                    locations.push((LocationKey::WHOLE, 1.0));
                }
                (
                    first,
                    OrganVote {
                        organ,
                        share: weight / total,
                        locations,
                    },
                )
            },
        )
        .collect();
    out.sort_by(|a, b| b.1.share.total_cmp(&a.1.share).then(a.0.cmp(&b.0)));
    out.into_iter().map(|(_, v)| v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::{Basis, SourceId};

    fn unit(organ: &str, locations: &[&str]) -> Unit {
        Unit::new(
            &format!("symptom of {organ}"),
            None,
            OrganKey::new(organ).expect("organ"),
            locations.iter().map(|l| LocationKey::new(l).expect("loc")),
            Basis {
                source: SourceId::Curated,
                reference: "t".into(),
                excerpt: String::new(),
            },
        )
    }

    #[test]
    fn votes_are_similarity_weighted() {
        let units = [
            unit("liver", &["whole"]),
            unit("gallbladder", &["fundus", "neck"]),
            unit("gallbladder", &["neck"]),
            unit("kidney_right", &["whole"]),
        ];
        let scores = [0.80, 0.78, 0.77, 0.40];
        let retrieved: Vec<Retrieved> = units
            .iter()
            .zip(scores)
            .map(|(unit, score)| Retrieved { unit, score })
            .collect();
        let votes = aggregate(&retrieved, 0.05);
        let organs: Vec<&str> = votes.iter().map(|v| v.organ.as_str()).collect();
        assert_eq!(organs, ["gallbladder", "liver", "kidney_right"]);
        let sum: f64 = votes.iter().map(|v| v.share).sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert!(votes[2].share < 1e-3, "a far unit has almost no vote");
        let gb = &votes[0].locations;
        assert_eq!(gb[0].0.as_str(), "neck");
        assert_eq!(gb[1].0.as_str(), "fundus");
        assert!((gb.iter().map(|l| l.1).sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_high_temperature_flattens_the_votes() {
        let units = [unit("liver", &["whole"]), unit("spleen", &["whole"])];
        let retrieved = [
            Retrieved {
                unit: &units[0],
                score: 0.9,
            },
            Retrieved {
                unit: &units[1],
                score: 0.1,
            },
        ];
        let hot = aggregate(&retrieved, 100.0);
        assert!((hot[0].share - 0.5).abs() < 0.01);
        let cold = aggregate(&retrieved, 0.01);
        assert!(cold[0].share > 0.999);
        assert!(aggregate(&[], 0.05).is_empty());
    }
}
