//! MiniLM embeddings against the independent NumPy reference of
//! `cloud/tools/minilm_reference.py` (`tests/data/minilm_reference.json`).
//!
//! Needs the fetched models (`bash deploy/fetch-models.sh`): `$SAME_MODELS_DIR/minilm`, else
//! `~/.cache/same/models/minilm`; skipped with a message when they are absent.

mod common;
use common::model_dir;

use std::path::Path;

use same_cloud::embed::MiniLm;
use serde::Deserialize;

#[derive(Deserialize)]
struct Reference {
    max_seq_length: usize,
    sentences: Vec<Sentence>,
}

#[derive(Deserialize)]
struct Sentence {
    text: String,
    tokens: usize,
    vector: Vec<f32>,
}

#[test]
fn vectors_match_the_numpy_reference() {
    let Some(dir) = model_dir() else { return };
    let reference: Reference = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/minilm_reference.json"),
        )
        .expect("reference file"),
    )
    .expect("reference JSON");
    let model = MiniLm::load(&dir).expect("model loads");
    assert_eq!(model.dim(), 384);
    assert_eq!(model.max_seq_length(), reference.max_seq_length);
    let texts: Vec<&str> = reference
        .sentences
        .iter()
        .map(|s| s.text.as_str())
        .collect();
    // One batch: short texts are padded to the longest (256 tokens) and must not change.
    let vectors = model.embed(&texts).expect("embed");
    for (i, s) in reference.sentences.iter().enumerate() {
        assert_eq!(
            model.token_count(&s.text).expect("tokens"),
            s.tokens,
            "sentence {i}"
        );
        let worst = vectors
            .row(i)
            .iter()
            .zip(&s.vector)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        println!(
            "sentence {i} ({} tokens): max |rust - numpy| = {worst:.2e}",
            s.tokens
        );
        assert!(worst < 1e-4, "sentence {i}: {worst}");
    }
    assert_eq!(
        vectors,
        model.embed(&texts).expect("embed"),
        "bit-identical rerun"
    );
}
