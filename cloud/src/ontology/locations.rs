//! The location set of every organ, as `same_schemas::vocab` defines it (`locations.tsv`
//! extended by `locations_extra.tsv`), indexed for the normaliser.

use std::collections::{BTreeMap, BTreeSet};

use same_schemas::vocab::{self, LocationKey, OrganKey};

/// Allowed bare location keys per organ, `whole` included for every organ.
#[derive(Debug, Clone)]
pub struct LocationSets {
    sets: BTreeMap<OrganKey, BTreeSet<LocationKey>>,
}

impl LocationSets {
    pub(super) fn new() -> Self {
        let mut sets: BTreeMap<OrganKey, BTreeSet<LocationKey>> = BTreeMap::new();
        for info in vocab::organs() {
            let Some(organ) = OrganKey::new(info.key) else {
                continue;
            };
            let set = sets.entry(organ).or_default();
            set.insert(LocationKey::WHOLE);
            set.extend(info.locations.iter().filter_map(|l| LocationKey::new(l)));
        }
        Self { sets }
    }

    /// Whether `location` is one of `organ`'s.
    pub fn contains(&self, organ: OrganKey, location: &LocationKey) -> bool {
        self.sets.get(&organ).is_some_and(|s| s.contains(location))
    }

    /// The locations of `organ`, sorted.
    pub fn of(&self, organ: OrganKey) -> impl Iterator<Item = &LocationKey> {
        self.sets.get(&organ).into_iter().flatten()
    }

    /// Every (organ, location) pair, sorted.
    pub fn iter(&self) -> impl Iterator<Item = (OrganKey, &LocationKey)> {
        self.sets
            .iter()
            .flat_map(|(o, s)| s.iter().map(move |l| (*o, l)))
    }
}
