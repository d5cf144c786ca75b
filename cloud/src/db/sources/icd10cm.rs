//! ICD-10-CM chapter 18 (R00-R99, symptoms and signs): codes whose description or inclusion
//! terms name a body site or region.

use quick_xml::Reader;
use quick_xml::events::Event;

use super::super::BuildError;
use super::super::inputs::Inputs;
use super::super::unit::{Basis, SourceId, Unit};
use super::mentions;
use crate::ontology::Ontology;

const TABULAR: &str = "icd10cm/icd10c-tabular-April-1-2026.xml";
/// The chapter of symptoms, signs and abnormal findings.
const SYMPTOM_CHAPTER: &str = "18";

/// A `<diag>` element: code, description and inclusion terms.
#[derive(Debug, Default)]
struct Diag {
    code: String,
    desc: String,
    inclusions: Vec<String>,
}

/// The `<diag>` records of one chapter, outermost first.
fn chapter_diags(xml: &str, chapter: &str) -> Result<Vec<Diag>, BuildError> {
    let mut reader = Reader::from_str(xml);
    let err = |e: String| BuildError::parse(TABULAR, 0, e);
    let mut path: Vec<String> = Vec::new();
    let mut in_chapter = false;
    let mut open: Vec<Diag> = Vec::new();
    let mut done = Vec::new();
    let mut text = String::new();
    loop {
        match reader.read_event().map_err(|e| err(e.to_string()))? {
            Event::Start(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if name == "chapter" {
                    in_chapter = false;
                }
                if name == "diag" && in_chapter {
                    open.push(Diag::default());
                }
                path.push(name);
                text.clear();
            }
            Event::Text(t) => text.push_str(&t.decode().map_err(|e| err(e.to_string()))?),
            Event::GeneralRef(r) => {
                let name = r.decode().map_err(|e| err(e.to_string()))?;
                let resolved = quick_xml::escape::resolve_predefined_entity(&name)
                    .map(str::to_owned)
                    .or_else(|| r.resolve_char_ref().ok().flatten().map(String::from));
                text.push_str(resolved.as_deref().unwrap_or(""));
            }
            Event::End(_) => {
                let value = std::mem::take(&mut text).trim().to_owned();
                let tail: Vec<&str> = path.iter().rev().take(2).map(String::as_str).collect();
                let current = open.last_mut();
                match (tail.as_slice(), current) {
                    (["name", "chapter"], _) => in_chapter = value == chapter,
                    (["name", "diag"], Some(d)) => d.code = value,
                    (["desc", "diag"], Some(d)) => d.desc = value,
                    (["note", "inclusionTerm"], Some(d)) => d.inclusions.push(value),
                    _ => {}
                }
                if path.pop().as_deref() == Some("diag")
                    && in_chapter
                    && let Some(d) = open.pop()
                {
                    done.push(d);
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    done.sort_by(|a, b| a.code.cmp(&b.code));
    Ok(done)
}

/// Units of the symptom codes that name an organ or region.
pub fn units(inputs: &mut Inputs, ontology: &Ontology) -> Result<Vec<Unit>, BuildError> {
    let xml = inputs.text(TABULAR)?;
    let mut out = Vec::new();
    for d in chapter_diags(&xml, SYMPTOM_CHAPTER)? {
        let basis = Basis {
            source: SourceId::Icd10cm,
            reference: d.code.clone(),
            excerpt: format!("ICD-10-CM {} {}", d.code, d.desc),
        };
        for text in std::iter::once(&d.desc).chain(&d.inclusions) {
            out.extend(mentions::units(ontology, text, &basis));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_diags_of_one_chapter() {
        let xml = "<ICD10CM.tabular><chapter><name>1</name><section><diag><name>A00</name><desc>Cholera</desc></diag></section></chapter>\
            <chapter><name>18</name><section><diag><name>R10</name><desc>Abdominal and pelvic pain</desc>\
            <diag><name>R10.11</name><desc>Right upper quadrant pain</desc><inclusionTerm><note>RUQ pain &amp; ache</note></inclusionTerm></diag></diag></section></chapter></ICD10CM.tabular>";
        let diags = chapter_diags(xml, "18").expect("parses");
        let codes: Vec<&str> = diags.iter().map(|d| d.code.as_str()).collect();
        assert_eq!(codes, ["R10", "R10.11"]);
        assert_eq!(diags[1].inclusions, ["RUQ pain & ache"]);
    }
}
