//! Key expressions build and parse, and ids that would break the key grammar are refused.

use same_schemas::keys::{self, KeyFilter, MessageKey, Namespace};
use same_schemas::{AgentId, AgentRole, BedId, KeyError, MessageKind, SessionId, SiteId};

fn key() -> MessageKey {
    MessageKey::new(
        SiteId::new("site-a").expect("id"),
        BedId::new("bed-1").expect("id"),
        SessionId::new("s1").expect("id"),
        MessageKind::ProbeInit,
    )
}

#[test]
fn message_keys_round_trip() {
    let k = key();
    assert_eq!(k.to_string(), "same/v1/site-a/bed-1/s1/probe_init");
    assert_eq!(MessageKey::parse(&k.to_string()).expect("parses"), k);
    let r = k.clone().in_namespace(Namespace::Replay);
    assert_eq!(r.to_string(), "same/replay/v1/site-a/bed-1/s1/probe_init");
    assert_eq!(MessageKey::parse(&r.to_string()).expect("parses"), r);
    for kind in MessageKind::ALL {
        let k = MessageKey { kind, ..key() };
        assert_eq!(
            MessageKey::parse(&k.to_string()).expect("parses").kind,
            kind
        );
    }
}

#[test]
fn ids_that_break_the_grammar_are_refused() {
    for bad in [
        "",
        "a/b",
        "*",
        "**",
        "a*",
        "$x",
        "-lead",
        "a b",
        "é",
        &"x".repeat(65),
    ] {
        assert!(
            matches!(SiteId::new(bad), Err(KeyError::BadId(_))),
            "{bad:?} accepted"
        );
    }
    assert!(SiteId::new("_").expect("reserved n/a id").is_na());
    assert!(MessageKey::parse("same/v1/a/b/c").is_err());
    assert!(MessageKey::parse("same/v1/a/b/c/d/e").is_err());
    assert!(matches!(
        MessageKey::parse("same/v1/a/b/c/nope"),
        Err(KeyError::UnknownKind(_))
    ));
    assert!(MessageKey::parse("other/v1/a/b/c/target").is_err());
    assert!(MessageKey::parse("same/v1/a/*/c/target").is_err());
}

#[test]
fn filters_give_the_wildcard_forms() {
    assert_eq!(KeyFilter::all().to_string(), "same/v1/**");
    assert_eq!(
        KeyFilter::all().in_namespace(Namespace::Replay).to_string(),
        "same/replay/v1/**"
    );
    assert_eq!(
        KeyFilter::kind(MessageKind::Complaint).to_string(),
        "same/v1/*/*/*/complaint"
    );
    let bed = KeyFilter::bed(
        SiteId::new("site-a").expect("id"),
        BedId::new("bed-1").expect("id"),
    );
    assert_eq!(
        bed.clone().of_kind(MessageKind::Target).to_string(),
        "same/v1/site-a/bed-1/*/target"
    );
    assert!(bed.matches(&key()));
    assert!(!KeyFilter::kind(MessageKind::Target).matches(&key()));
    assert!(!KeyFilter::all().matches(&key().in_namespace(Namespace::Replay)));
}

#[test]
fn liveliness_and_status_keys() {
    let agent = AgentId::new("cloud-1").expect("id");
    assert_eq!(
        keys::liveliness(AgentRole::Cloud, &agent),
        "same/alive/v1/cloud/cloud-1"
    );
    assert_eq!(
        keys::status_queryable(AgentRole::Cloud, &agent),
        "same/status/v1/cloud/cloud-1"
    );
    assert_eq!(
        keys::liveliness_of_role(AgentRole::Recorder),
        "same/alive/v1/recorder/*"
    );
    assert_eq!(
        keys::agent_of_key("same/alive/v1/cloud/cloud-1"),
        Some((AgentRole::Cloud, agent))
    );
}
