//! Laterality: sides of paired organs and the side words of a text.

use same_schemas::vocab::OrganKey;

use super::text::Token;

/// A body side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Side {
    Left,
    Right,
}

/// What a text says about the side of a paired structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Laterality {
    /// One side is named.
    Stated(Side),
    /// Both sides are named ("bilateral", "both").
    Both,
    /// No side is named; both sides are candidates, right first by convention.
    Unstated,
}

/// A structure the vocabulary has once, or once per side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Anatomy {
    Organ(OrganKey),
    Paired { left: OrganKey, right: OrganKey },
}

impl Anatomy {
    /// Resolves a name of the vocabulary: an organ key, or the stem of a paired pair
    /// (`kidney` for `kidney_left` and `kidney_right`).
    pub fn named(name: &str) -> Option<Self> {
        if let Some(organ) = OrganKey::new(name) {
            return Some(Self::Organ(organ));
        }
        let left = OrganKey::new(&format!("{name}_left"))?;
        let right = OrganKey::new(&format!("{name}_right"))?;
        Some(Self::Paired { left, right })
    }

    /// The organ keys this structure stands for under `laterality`: right before left when
    /// both sides are meant.
    pub fn resolve(self, laterality: Laterality) -> Vec<OrganKey> {
        match (self, laterality) {
            (Self::Organ(o), _) => vec![o],
            (Self::Paired { left, .. }, Laterality::Stated(Side::Left)) => vec![left],
            (Self::Paired { right, .. }, Laterality::Stated(Side::Right)) => vec![right],
            (Self::Paired { left, right }, _) => vec![right, left],
        }
    }

    /// Whether a side word changes what this structure resolves to.
    pub fn is_paired(self) -> bool {
        matches!(self, Self::Paired { .. })
    }
}

fn side_word(word: &str) -> Option<Laterality> {
    Some(match word {
        "left" | "lt" => Laterality::Stated(Side::Left),
        "right" | "rt" => Laterality::Stated(Side::Right),
        "bilateral" | "both" | "bilaterally" => Laterality::Both,
        _ => return None,
    })
}

/// How many words before a mention are searched for a side word.
const LOOK_BEHIND: usize = 3;

/// The side stated for the mention at tokens `[start, end)`: the nearest side word up to
/// three words before it, else the word right after it, within the same clause.
pub fn laterality_at(tokens: &[Token], start: usize, end: usize) -> Laterality {
    let Some(clause) = tokens.get(start).map(|t| t.clause) else {
        return Laterality::Unstated;
    };
    let behind = tokens[start.saturating_sub(LOOK_BEHIND)..start]
        .iter()
        .rev();
    let after = tokens.get(end).into_iter();
    behind
        .chain(after)
        .take_while(|t| t.clause == clause)
        .find_map(|t| side_word(&t.text))
        .unwrap_or(Laterality::Unstated)
}

#[cfg(test)]
mod tests {
    use super::super::text::tokenize;
    use super::*;

    fn key(k: &str) -> OrganKey {
        OrganKey::new(k).expect("vocabulary key")
    }

    #[test]
    fn paired_names_resolve_by_side() {
        let kidney = Anatomy::named("kidney").expect("paired stem");
        assert!(kidney.is_paired());
        assert_eq!(
            kidney.resolve(Laterality::Stated(Side::Left)),
            [key("kidney_left")]
        );
        assert_eq!(
            kidney.resolve(Laterality::Unstated),
            [key("kidney_right"), key("kidney_left")]
        );
        assert_eq!(Anatomy::named("liver"), Some(Anatomy::Organ(key("liver"))));
        assert_eq!(Anatomy::named("wing"), None);
    }

    #[test]
    fn side_words_bind_within_the_clause() {
        let t = tokenize("left sided renal pain");
        assert_eq!(laterality_at(&t, 2, 3), Laterality::Stated(Side::Left));
        let t = tokenize("left knee, renal pain");
        assert_eq!(laterality_at(&t, 2, 3), Laterality::Unstated);
        let t = tokenize("kidney right");
        assert_eq!(laterality_at(&t, 0, 1), Laterality::Stated(Side::Right));
        let t = tokenize("bilateral hydronephrosis of the kidneys");
        assert_eq!(laterality_at(&t, 4, 5), Laterality::Unstated);
        assert_eq!(laterality_at(&t, 1, 2), Laterality::Both);
    }
}
