//! The demo chain end to end on one in-process Zenoh peer: complaints become targets,
//! anatomy and probe poses, outcomes come back, and everything lands in one MCAP file.
//! Different complaints give different targets: the demo is not a script of answers.

use std::time::Duration;

use same_agents::demo;
use same_agents::runtime::{Bus, Mode, ZenohArgs};
use same_cloud::db::Database;
use same_cloud::ground::Grounder;
use same_recordings::RecordingReader;
use same_schemas::{AnyMessage, MessageKind, OrganKey};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn different_complaints_give_different_targets_and_a_full_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    // The BM25 retriever keeps this test fast and model-free; `same demo` uses MiniLM.
    let grounder = Grounder::lexical(
        Database::committed()
            .expect("committed db")
            .units()
            .to_vec(),
    );
    let session = ZenohArgs::loopback(Mode::Peer, &[], &[])
        .open()
        .await
        .expect("session");
    let bus = Bus::new(session, same_agents::producer("same-demo-test"));
    let complaints = [demo::COMPLAINTS[0], demo::COMPLAINTS[1]];
    let report = demo::run(
        &bus,
        grounder,
        Vec::new(),
        &complaints,
        dir.path().to_path_buf(),
        Duration::from_secs(120),
        None,
    )
    .await
    .expect("demo runs");

    let organs: Vec<OrganKey> = report
        .messages
        .iter()
        .filter_map(|m| match m {
            AnyMessage::Target(t) => Some(t.primary.organ),
            _ => None,
        })
        .collect();
    assert_eq!(organs.len(), 2);
    assert_ne!(
        organs[0], organs[1],
        "two different complaints, two different targets"
    );
    let probes: Vec<_> = report
        .messages
        .iter()
        .filter_map(|m| match m {
            AnyMessage::ProbeInit(p) => Some(p),
            _ => None,
        })
        .collect();
    assert!(!probes.is_empty(), "at least one probe initialization");
    for p in &probes {
        assert!(p.synthetic, "the demo body is synthetic and says so");
        assert!(organs.contains(&p.organ));
    }

    assert_eq!(report.recording.files.len(), 1);
    let reader = RecordingReader::open(&report.recording.files[0]).expect("a valid MCAP file");
    let kinds: Vec<MessageKind> = reader
        .messages()
        .expect("messages")
        .iter()
        .filter_map(|m| m.kind())
        .collect();
    for kind in demo::SESSION_KINDS.iter().chain([&MessageKind::Outcome]) {
        assert!(kinds.contains(kind), "the recording holds a {kind}");
    }
    let text = demo::summary(&report);
    assert!(
        text.contains("CSG:") && text.contains("ATI") && text.contains("synthetic"),
        "{text}"
    );
}

/// Quality floor: with the default dense grounding (as `same demo` runs it), the demo's
/// complaints ground to the organs the README documents: a liver case, a right-kidney case
/// and an ambiguous one.
///
/// Measured: the liver case grounds to the liver; the right-flank case to three organs of
/// nearly equal confidence, `kidney_left` 0.331 first, `ureter` 0.331, `kidney_right` 0.329
/// (retrieval does not weigh the complaint's side), so the floor asks for the right kidney
/// among its targets and a kidney or ureter first, not for the right kidney first. The
/// ambiguous complaint grounds to the stomach at 0.332 (the liver case: 0.321), above the
/// low-confidence cut (0.3) and not flagged: no floor holds it yet, it is printed.
#[test]
fn the_demo_complaints_ground_to_their_documented_organs() {
    use same_agents::cli::ground::{Method, load_grounder};
    use same_schemas::local::{FETCH_MODELS, models_dir, require};
    if require(models_dir().join("minilm/model.safetensors"), FETCH_MODELS).is_none() {
        return;
    }
    let grounder = load_grounder(Method::Dense, None, None)
        .expect("dense grounder")
        .grounder;
    let ground = |text: &str| grounder.ground(text).expect("grounded");
    let liver = ground(demo::COMPLAINTS[0]);
    assert_eq!(liver.primary.organ.as_str(), "liver", "{liver:?}");
    assert!(!liver.low_confidence, "{liver:?}");
    let kidney = ground(demo::COMPLAINTS[1]);
    let organs: Vec<&str> = kidney.targets().map(|t| t.organ.as_str()).collect();
    assert!(organs.contains(&"kidney_right"), "{organs:?}");
    assert!(
        ["kidney_right", "kidney_left", "ureter"].contains(&organs[0]),
        "{organs:?}"
    );
    assert!(!kidney.low_confidence, "{kidney:?}");
    let vague = ground(demo::COMPLAINTS[2]);
    println!(
        "liver {} {:.3}; flank {organs:?} {:.3}; vague {} {:.3} (low confidence: {})",
        liver.primary.organ.as_str(),
        liver.primary.confidence,
        kidney.primary.confidence,
        vague.primary.organ.as_str(),
        vague.primary.confidence,
        vague.low_confidence
    );
}
