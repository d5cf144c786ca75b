//! Every message type round-trips through the typed helpers over real Zenoh sessions on
//! loopback, peer to peer and client to client through a router; invalid payloads become
//! `ErrorReport`s naming the field, and the subscriber lives on.

mod support;

use std::time::Duration;

use same_agents::runtime::{Bus, Mode, TypedSubscriber};
use same_schemas::{
    AnyMessage, ErrorCause, ErrorReport, KeyFilter, MessageKey, MessageKind, Namespace, examples,
};
use support::{endpoint, free_port, open};

const TIMEOUT: Duration = Duration::from_secs(10);

async fn recv<T: same_schemas::Decoded>(
    sub: &TypedSubscriber<T>,
) -> same_agents::runtime::Received<T> {
    tokio::time::timeout(TIMEOUT, sub.recv())
        .await
        .expect("a message within the timeout")
        .expect("subscriber open")
}

/// Publishes every example from `tx` and checks `rx` receives each one unchanged.
async fn round_trip_all(tx: &Bus, rx: &Bus) {
    let sub = rx
        .subscribe::<AnyMessage>(&KeyFilter::all())
        .await
        .expect("subscribe");
    // Let the subscription propagate to the publisher side.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let route = examples::route();
    for message in examples::all(&route) {
        let key = match &message {
            AnyMessage::Complaint(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Target(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Camera(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Observation(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Body(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Anatomy(m) => tx.publish(m.as_ref()).await,
            AnyMessage::ProbeInit(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Command(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Outcome(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Status(m) => tx.publish(m.as_ref()).await,
            AnyMessage::Error(m) => tx.publish(m.as_ref()).await,
        }
        .expect("publish");
        assert_eq!(key, MessageKey::for_route(&route, message.kind()));
        let got = recv(&sub).await;
        assert_eq!(got.key, key);
        assert_eq!(
            got.message,
            message,
            "{} changed on the wire",
            message.kind()
        );
    }
}

/// A malformed and an invalid payload each yield an ErrorReport on the session's error key
/// that names the field; the subscriber stays alive and still delivers the next message.
async fn invalid_payloads_become_error_reports(tx: &Bus, rx: &Bus) {
    let route = examples::route();
    let targets = rx
        .subscribe::<same_schemas::GroundedTarget>(&KeyFilter::kind(MessageKind::Target))
        .await
        .expect("subscribe");
    let errors = tx
        .subscribe::<ErrorReport>(&KeyFilter::kind(MessageKind::Error))
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_millis(300)).await;
    let key = MessageKey::for_route(&route, MessageKind::Target).to_string();

    let AnyMessage::Target(good) = examples::example(MessageKind::Target, &route) else {
        unreachable!()
    };
    let mut value = serde_json::to_value(good.as_ref()).expect("json");
    value["primary"]["confidence"] = serde_json::json!(7.5);
    tx.put_raw(&key, serde_json::to_vec(&value).expect("json"))
        .await
        .expect("put");
    tx.put_raw(&key, b"{not json".to_vec()).await.expect("put");
    tx.publish(good.as_ref())
        .await
        .expect("publish the valid one");

    // The subscriber reports the two bad payloads while it reads on to the valid one.
    let delivered = recv(&targets).await.message;
    assert_eq!(
        &delivered,
        good.as_ref(),
        "the subscriber survived and delivered the valid target"
    );

    // The reports are published from the Zenoh callback without waiting, each on its own
    // task, so they may arrive in either order.
    let mut reports = [recv(&errors).await.message, recv(&errors).await.message];
    reports.sort_by_key(|r| r.cause != ErrorCause::Invalid);
    let [first, second] = reports;
    assert_eq!(first.cause, ErrorCause::Invalid);
    assert_eq!(first.field.as_deref(), Some("primary.confidence"));
    assert_eq!(first.key.as_deref(), Some(key.as_str()));
    assert_eq!(first.message_id, Some(good.envelope.message_id.clone()));
    assert_eq!(second.cause, ErrorCause::Malformed);
    assert_eq!(second.field.as_deref(), Some("<root>"));
    assert_eq!(rx.rejected(), 2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn peer_to_peer_round_trip() {
    let port = free_port();
    let a = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let b = open(Mode::Peer, &[endpoint(port)], &[]).await;
    round_trip_all(&a, &b).await;
    invalid_payloads_become_error_reports(&a, &b).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn client_to_client_through_a_router() {
    let port = free_port();
    let _router = open(Mode::Router, &[], &[endpoint(port)]).await;
    let a = open(Mode::Client, &[endpoint(port)], &[]).await;
    let b = open(Mode::Client, &[endpoint(port)], &[]).await;
    round_trip_all(&a, &b).await;
    invalid_payloads_become_error_reports(&a, &b).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_late_subscriber_gets_the_history_and_replays_stay_apart() {
    let port = free_port();
    let a = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let route = examples::route();
    let AnyMessage::Target(target) = examples::example(MessageKind::Target, &route) else {
        unreachable!()
    };
    let key = MessageKey::for_route(&route, MessageKind::Target);
    let publisher = a
        .declare_publisher::<same_schemas::GroundedTarget>(&key, 4)
        .await
        .expect("publisher");
    publisher.put(&target).await.expect("put");

    // Joins after the put, and still receives it from the publisher's history cache.
    let b = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let live = b
        .subscribe_with_history::<same_schemas::GroundedTarget>(&KeyFilter::kind(
            MessageKind::Target,
        ))
        .await
        .expect("subscribe");
    let got = recv(&live).await;
    assert_eq!(&got.message, target.as_ref());

    // A replayed message does not reach a live subscriber.
    let plain = b
        .subscribe::<same_schemas::GroundedTarget>(&KeyFilter::kind(MessageKind::Target))
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_millis(300)).await;
    a.publish_in(Namespace::Replay, target.as_ref())
        .await
        .expect("replay publish");
    assert!(
        tokio::time::timeout(Duration::from_millis(500), plain.recv())
            .await
            .is_err(),
        "replay leaked into live keys"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn liveliness_tracks_agents() {
    use same_agents::runtime::liveliness::{Presence, declare};
    use same_schemas::{AgentId, AgentRole};
    let port = free_port();
    let a = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let b = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let presence = Presence::watch(b.session(), AgentRole::Recorder)
        .await
        .expect("watch");
    let token = declare(
        a.session(),
        AgentRole::Recorder,
        &AgentId::new("rec-1").expect("id"),
    )
    .await
    .expect("token");
    assert!(
        support::eventually(TIMEOUT, || presence.any()).await,
        "recorder seen"
    );
    drop(token);
    assert!(
        support::eventually(TIMEOUT, || !presence.any()).await,
        "recorder gone"
    );
}

/// A subscriber whose reader stops reading drops what its bounded queue cannot hold and
/// reports each drop as a `busy` error about that message (rate-limited: the drops past the
/// limiter's burst are counted as suppressed); the session is not blocked, so another
/// subscriber on it keeps receiving, and nothing is lost silently.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_subscriber_reports_what_it_drops_and_blocks_nothing() {
    use same_agents::runtime::bus::SUBSCRIBER_QUEUE;
    let port = free_port();
    let tx = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let rx = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let complaints = KeyFilter::kind(MessageKind::Complaint);
    // Never read: its queue fills.
    let stalled = rx
        .subscribe::<same_schemas::Complaint>(&complaints)
        .await
        .expect("subscribe");
    let errors = tx
        .subscribe::<ErrorReport>(&KeyFilter::kind(MessageKind::Error))
        .await
        .expect("subscribe");

    let outcomes = rx
        .subscribe::<same_schemas::Outcome>(&KeyFilter::kind(MessageKind::Outcome))
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_millis(300)).await;

    let route = examples::route();
    let example = |kind| {
        examples::all(&route)
            .into_iter()
            .find(|m| m.kind() == kind)
            .expect("an example of every kind")
    };
    let AnyMessage::Complaint(template) = example(MessageKind::Complaint) else {
        unreachable!("a complaint")
    };
    let AnyMessage::Outcome(outcome) = example(MessageKind::Outcome) else {
        unreachable!("an outcome")
    };
    let extra = 20;
    let mut ids = std::collections::BTreeSet::new();
    for _ in 0..SUBSCRIBER_QUEUE + extra {
        let mut c = (*template).clone();
        c.envelope = tx.envelope(route.clone(), []);
        ids.insert(c.envelope.message_id.clone());
        tx.publish(&c).await.expect("publish");
    }
    // Every dropped complaint comes back as a busy report naming it, or is counted as a
    // suppressed report.
    assert!(
        support::eventually(TIMEOUT, || rx.overflowed() == extra as u64).await,
        "{} of {extra} dropped",
        rx.overflowed()
    );
    let mut reported = std::collections::BTreeSet::new();
    let mut suppressed_in_reports = 0;
    while reported.len() as u64 + rx.suppressed_reports() < extra as u64 {
        let e = recv(&errors).await.message;
        suppressed_in_reports += e.suppressed;
        assert_eq!(e.cause, ErrorCause::Busy, "{}", e.text);
        let id = e.message_id.expect("the report names the dropped message");
        assert!(ids.contains(&id), "a report about a published complaint");
        reported.insert(id);
    }
    let burst = rx.report_limits().per_key.burst as usize;
    assert!(
        (burst.min(extra)..extra).contains(&reported.len()),
        "{} reports for {extra} drops, with a burst of {burst}",
        reported.len()
    );
    assert!(suppressed_in_reports <= rx.suppressed_reports());
    // The stalled reader blocks nothing else on its session.
    tx.publish(outcome.as_ref()).await.expect("publish");
    assert_eq!(recv(&outcomes).await.message, *outcome);
    // The queue kept the first ones, in order, and the reader still gets them.
    let first = recv(&stalled).await;
    assert!(ids.contains(&first.message.envelope.message_id));
    assert!(!reported.contains(&first.message.envelope.message_id));
}
