//! Replay scheduling from a real recording: delays, rate, looping, namespace and session remap.

mod common;

use std::io::Cursor;
use std::time::Duration;

use common::*;
use same_recordings::scene::SCENE_TOPIC;
use same_recordings::*;
use same_schemas::{MessageKind, Namespace};

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

fn recorded() -> Vec<RecordedMessage> {
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &metadata(),
        WriterOptions::default(),
    )
    .expect("test recording");
    for (i, at) in [0, 100 * MS, 150 * MS, 400 * MS].into_iter().enumerate() {
        let kind = MessageKind::ALL[i];
        w.write(
            &key("s1", kind),
            &message(kind, "s1", i as u64, T0 + at),
            T0 + at,
        )
        .expect("test recording");
    }
    w.write_foxglove(
        SCENE_TOPIC,
        &foxglove::SceneUpdate::default(),
        T0 + 200 * MS,
    )
    .expect("test recording");
    w.write_undecoded("same/v1/site1/bed2/s1/outcome", b"{", T0 + 500 * MS)
        .expect("test recording");
    let bytes = w.finish().expect("test recording").into_inner();
    RecordingReader::from_bytes(bytes)
        .expect("test recording")
        .messages()
        .expect("test recording")
}

#[test]
fn delays_follow_the_recording_scaled_by_the_rate() {
    let messages = recorded();
    let replay = Replay::new(
        &messages,
        ReplayOptions {
            rate: ReplayRate::new(2.0).unwrap(),
            selection: ReplaySelection::All,
            ..ReplayOptions::default()
        },
    );
    assert_eq!(replay.skipped(), 1, "the scene channel has no SAMe key");
    assert_eq!(replay.len(), 5);
    let items: Vec<ReplayItem<'_>> = replay.collect();
    let delays: Vec<Duration> = items.iter().map(|i| i.delay).collect();
    let ms = Duration::from_millis;
    assert_eq!(delays, [ms(0), ms(50), ms(25), ms(125), ms(50)]);
    for item in &items {
        assert_eq!(item.key.namespace, Namespace::Replay);
        assert!(
            item.key
                .to_string()
                .starts_with("same/replay/v1/site1/bed2/s1/")
        );
        assert_eq!(item.pass, 0);
    }
    // The undecoded payload is replayed too, unchanged.
    assert_eq!(items[4].message.payload, b"{");
}

#[test]
fn loops_and_remaps_the_session() {
    let messages = recorded();
    let options = ReplayOptions {
        rate: ReplayRate::UNLIMITED,
        selection: ReplaySelection::All,
        looping: true,
        remap_session: Some(session("replay-7")),
        namespace: Namespace::Replay,
    };
    let items: Vec<ReplayItem<'_>> = Replay::new(&messages, options).take(12).collect();
    assert_eq!(items.len(), 12);
    assert!(
        items
            .iter()
            .all(|i| i.delay == Duration::ZERO && i.key.session.as_str() == "replay-7")
    );
    assert_eq!(
        items.iter().map(|i| i.pass).collect::<Vec<_>>(),
        [0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2]
    );
    assert_eq!(items[5].message, items[0].message);
    // The envelope's route follows the key, so that subscribers accept the message.
    for item in items.iter().filter(|i| i.message.decode().is_ok()) {
        let decoded =
            same_schemas::AnyMessage::decode(item.key.kind, &item.payload).expect("re-encoded");
        assert_eq!(decoded.envelope().route.session.as_str(), "replay-7");
        assert_eq!(
            same_schemas::codec::content(&decoded),
            same_schemas::codec::content(&item.message.decode().unwrap()),
            "only the route changes"
        );
    }

    let live = ReplayOptions {
        namespace: Namespace::Live,
        selection: ReplaySelection::All,
        ..ReplayOptions::default()
    };
    let first = Replay::new(&messages, live).next().unwrap();
    assert_eq!(Some(first.key), first.message.key);
    assert_eq!(
        &*first.payload,
        &first.message.payload[..],
        "unchanged bytes"
    );
}

#[test]
fn by_default_only_the_inputs_are_replayed() {
    let messages = recorded();
    let replay = Replay::new(&messages, ReplayOptions::default());
    let kinds: Vec<MessageKind> = replay.map(|i| i.key.kind).collect();
    assert!(!kinds.is_empty());
    assert!(
        kinds
            .iter()
            .all(|k| ReplaySelection::INPUT_KINDS.contains(k)),
        "{kinds:?}"
    );
}

#[test]
fn empty_recordings_end_even_when_looping() {
    let none: Vec<RecordedMessage> = Vec::new();
    let mut replay = Replay::new(
        &none,
        ReplayOptions {
            looping: true,
            ..ReplayOptions::default()
        },
    );
    assert!(replay.is_empty());
    assert!(replay.next().is_none());
}
