//! A reader for the OBO flat-file format (HPO, Symptom Ontology): terms with name, is_a,
//! synonyms and definition.

/// A synonym with its scope and type (`layperson` for HPO lay terms).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Synonym {
    pub text: String,
    pub layperson: bool,
}

/// One `[Term]` stanza.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Term {
    pub id: String,
    pub name: String,
    pub definition: String,
    pub is_a: Vec<String>,
    pub synonyms: Vec<Synonym>,
    pub obsolete: bool,
}

/// The first double-quoted string of `s`.
fn quoted(s: &str) -> &str {
    s.split('"').nth(1).unwrap_or("")
}

/// The non-obsolete terms of an OBO file, in file order.
pub fn terms(text: &str) -> Vec<Term> {
    let mut out = Vec::new();
    let mut current: Option<Term> = None;
    for line in text.lines() {
        let line = line.trim_end();
        if line.starts_with('[') {
            out.extend(current.take().filter(|t| !t.obsolete && !t.id.is_empty()));
            if line == "[Term]" {
                current = Some(Term::default());
            }
            continue;
        }
        let Some(term) = current.as_mut() else {
            continue;
        };
        let Some((tag, value)) = line.split_once(": ") else {
            continue;
        };
        match tag {
            "id" => term.id = value.to_owned(),
            "name" => term.name = value.to_owned(),
            "def" => term.definition = quoted(value).to_owned(),
            "is_a" => term
                .is_a
                .push(value.split(" !").next().unwrap_or(value).trim().to_owned()),
            "synonym" => term.synonyms.push(Synonym {
                text: quoted(value).to_owned(),
                layperson: value
                    .rsplit('"')
                    .next()
                    .is_some_and(|t| t.contains("layperson")),
            }),
            "is_obsolete" => term.obsolete = value == "true",
            _ => {}
        }
    }
    out.extend(current.filter(|t| !t.obsolete && !t.id.is_empty()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_terms_synonyms_and_skips_obsolete() {
        let text = "format-version: 1.2\n\n[Term]\nid: HP:1\nname: Abdominal pain\ndef: \"Pain.\" [x]\nsynonym: \"Stomach pain\" EXACT layperson []\nsynonym: \"Belly ache\" EXACT []\nis_a: HP:0 ! root\n\n[Term]\nid: HP:2\nname: old\nis_obsolete: true\n\n[Typedef]\nid: part_of\n";
        let t = terms(text);
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].name, "Abdominal pain");
        assert_eq!(t[0].definition, "Pain.");
        assert_eq!(t[0].is_a, ["HP:0"]);
        assert!(t[0].synonyms[0].layperson);
        assert!(!t[0].synonyms[1].layperson);
    }
}
