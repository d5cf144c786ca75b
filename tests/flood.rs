//! No echo amplification: 10 000 malformed, invalid and oversized complaints, spread over 100
//! sessions, flood a real `same cloud` process through a real `same router` over loopback,
//! with one valid complaint in the middle. The valid complaint is grounded (the flood never
//! reaches the cloud agent's queues: it is rejected in the Zenoh callback, before them), and
//! the error reports on the bus are bounded by the cloud agent's report limiter, with
//! `suppressed` (in the reports and in the agent's status) accounting for every rejection.
//! No timing is asserted: the waits are hang guards, and the bound on the reports is computed
//! from the limiter's rates over the time the test took.

mod support;

use std::time::{Duration, Instant};

use same_agents::runtime::{Bus, Mode, ReportLimits};
use same_schemas::limits;
use same_schemas::{
    AgentId, AgentRole, AgentStatus, ErrorCause, ErrorReport, GroundedTarget, KeyFilter,
    MessageKey, MessageKind, Route,
};
use support::{Running, complaint, endpoint, free_port, open, spawn};

const FLOOD: u64 = 10_000;
const SESSIONS: u64 = 100;
const OVERSIZED: u64 = 4;
/// The hang guard of every wait.
const GUARD: Duration = Duration::from_secs(120);

fn route(session: &str) -> Route {
    Route {
        site: "site-x".parse().expect("id"),
        bed: "bed-1".parse().expect("id"),
        session: session.parse().expect("id"),
    }
}

/// The `i`th bad payload and its key: oversized, then alternately malformed (truncated
/// JSON) and invalid (an empty text), each on one of [`SESSIONS`] sessions.
fn bad_payload(bus: &Bus, i: u64) -> (String, Vec<u8>, ErrorCause) {
    let r = route(&format!("flood-{}", i % SESSIONS));
    let key = MessageKey::for_route(&r, MessageKind::Complaint).to_string();
    if i < OVERSIZED {
        let max = limits::max_payload_bytes(MessageKind::Complaint);
        return (key, vec![b' '; max + 1], ErrorCause::TooLarge);
    }
    let mut c = complaint(bus, &r, "pain");
    if i % 2 == 0 {
        let json = serde_json::to_vec(&c).expect("json");
        (key, json[..json.len() / 2].to_vec(), ErrorCause::Malformed)
    } else {
        c.text = String::new();
        (
            key,
            serde_json::to_vec(&c).expect("json"),
            ErrorCause::Invalid,
        )
    }
}

async fn status(bus: &Bus, agent: &AgentId) -> Option<AgentStatus> {
    bus.status(AgentRole::Cloud, agent, Duration::from_secs(2))
        .await
        .expect("query the status")
}

/// Polls until `f` holds for the cloud agent's status, up to [`GUARD`]; the last status.
async fn status_until(
    bus: &Bus,
    agent: &AgentId,
    mut f: impl FnMut(&AgentStatus) -> bool,
) -> AgentStatus {
    let deadline = Instant::now() + GUARD;
    loop {
        if let Some(s) = status(bus, agent).await {
            if f(&s) {
                return s;
            }
            assert!(
                Instant::now() < deadline,
                "hang guard: the cloud agent's status stayed {s:?}"
            );
        }
        assert!(Instant::now() < deadline, "hang guard: no status");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The error reports received so far about complaints.
fn drain(
    errors: &mut tokio::sync::mpsc::UnboundedReceiver<ErrorReport>,
    into: &mut Vec<ErrorReport>,
) {
    while let Ok(e) = errors.try_recv() {
        into.push(e);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_malformed_complaints_is_not_echoed_and_a_valid_one_completes() {
    let ep = endpoint(free_port());
    let _router: Running = spawn(&["--loopback", "--listen", &ep, "router"]);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let agent = AgentId::new("cloud-flood").expect("id");
    let _cloud = spawn(&[
        "--mode",
        "client",
        "--no-multicast",
        "--connect",
        &ep,
        "cloud",
        "--method",
        "lexical",
        "--agent-id",
        agent.as_str(),
    ]);
    let bus = open(Mode::Client, std::slice::from_ref(&ep), &[]).await;
    let ready = status_until(&bus, &agent, |s| s.rejected == 0).await;
    assert_eq!(ready.suppressed_reports, 0);

    let targets = bus
        .subscribe::<GroundedTarget>(&KeyFilter::kind(MessageKind::Target))
        .await
        .expect("subscribe");
    let reports = bus
        .subscribe::<ErrorReport>(&KeyFilter::kind(MessageKind::Error))
        .await
        .expect("subscribe");
    // Read the reports while flooding, so this test's own queue never drops one.
    let (report_tx, mut report_rx) = tokio::sync::mpsc::unbounded_channel();
    let reader = tokio::spawn(async move {
        while let Some(r) = reports.recv().await {
            let about_complaint = r
                .message
                .key
                .as_deref()
                .and_then(|k| MessageKey::parse(k).ok())
                .is_some_and(|k| k.kind == MessageKind::Complaint);
            if about_complaint && report_tx.send(r.message).is_err() {
                break;
            }
        }
    });
    tokio::time::sleep(Duration::from_millis(500)).await;

    let started = Instant::now();
    let valid = complaint(
        &bus,
        &route("valid-1"),
        "Pain in the right upper abdomen after fatty meals",
    );
    let mut causes = std::collections::BTreeMap::<String, u64>::new();
    for i in 0..FLOOD {
        if i == FLOOD / 2 {
            bus.publish(&valid)
                .await
                .expect("publish the valid complaint");
        }
        let (key, bytes, cause) = bad_payload(&bus, i);
        *causes.entry(format!("{cause:?}")).or_default() += 1;
        bus.put_raw(&key, bytes).await.expect("put");
    }

    // The valid complaint, published behind 5 000 bad ones and followed by 5 000 more,
    // is grounded.
    let target = tokio::time::timeout(GUARD, async {
        loop {
            let t = targets.recv().await.expect("the target subscriber is open");
            if t.message.complaint_message == valid.envelope.message_id {
                break t.message;
            }
        }
    })
    .await
    .expect("hang guard: the valid complaint was grounded");
    assert_eq!(target.complaint_id, valid.complaint_id);

    // Every bad payload was rejected at the cloud agent's bus boundary.
    status_until(&bus, &agent, |s| s.rejected == FLOOD).await;

    // Probe with one more malformed complaint at a time until one is reported: the last
    // rejection is then a published report, so nothing is pending in the limiter and the
    // `suppressed` fields add up to the status's count exactly.
    let mut seen = Vec::new();
    let mut rejected = FLOOD;
    let mut reports_before_probe = 0;
    let probe_key = MessageKey::for_route(&route("probe"), MessageKind::Complaint).to_string();
    loop {
        // Wait until every rejection so far is accounted for: reported (and received) or
        // suppressed.
        let deadline = Instant::now() + GUARD;
        loop {
            let s = status_until(&bus, &agent, |s| s.rejected == rejected).await;
            drain(&mut report_rx, &mut seen);
            if seen.len() as u64 + s.suppressed_reports == rejected {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "hang guard: {} reports and {} suppressed for {rejected} rejections",
                seen.len(),
                s.suppressed_reports
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        // The probe was either reported or suppressed.
        if rejected > FLOOD && seen.len() > reports_before_probe {
            let last = seen.last().expect("a report");
            assert_eq!(last.key.as_deref(), Some(probe_key.as_str()));
            break;
        }
        reports_before_probe = seen.len();
        assert!(
            rejected < FLOOD + 1000,
            "the limiter never let a probe through"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
        bus.put_raw(&probe_key, b"{\"schema_version\":1".to_vec())
            .await
            .expect("put");
        rejected += 1;
    }
    let elapsed = started.elapsed();
    reader.abort();

    let s = status(&bus, &agent).await.expect("status");
    let n = seen.len() as u64;
    let suppressed_in_reports: u64 = seen.iter().map(|r| r.suppressed).sum();
    println!(
        "{FLOOD} bad complaints ({causes:?}) and {} probes: {n} error reports on the bus, \
         {} suppressed, over {elapsed:?}",
        rejected - FLOOD,
        s.suppressed_reports
    );
    // Every rejection is reported or counted, and the reports' counts add up.
    assert_eq!(n + s.suppressed_reports, rejected);
    assert_eq!(suppressed_in_reports, s.suppressed_reports);
    // The reports are bounded by the limiter: by the global cap, and by the per-key buckets
    // of the subscription's (kind, cause) keys, over the time the test took.
    let l = ReportLimits::default();
    let keys = seen
        .iter()
        .map(|r| format!("{:?}", r.cause))
        .collect::<std::collections::BTreeSet<_>>();
    let bound = l
        .global
        .max_over(elapsed)
        .min(keys.len() as u64 * l.per_key.max_over(elapsed));
    assert!(n <= bound, "{n} reports, more than the limiter's {bound}");
    assert!(n < FLOOD / 20, "{n} reports for {FLOOD} bad payloads");
    // Each cause of the flood was reported at least once (in its own bucket), with the
    // field and the offending key.
    for cause in [
        ErrorCause::TooLarge,
        ErrorCause::Malformed,
        ErrorCause::Invalid,
    ] {
        let r = seen
            .iter()
            .find(|r| r.cause == cause)
            .unwrap_or_else(|| panic!("no {cause:?} report"));
        assert!(r.key.as_deref().is_some_and(|k| k.ends_with("/complaint")));
        assert!(r.field.is_some());
    }
    let too_large = seen
        .iter()
        .find(|r| r.cause == ErrorCause::TooLarge)
        .expect("a too-large report");
    assert_eq!(too_large.field.as_deref(), Some("<root>"));
    assert!(too_large.text.contains("not parsed"), "{}", too_large.text);
    assert!(
        seen.iter().any(|r| r.suppressed > 0),
        "a report carried a suppressed count"
    );
}
