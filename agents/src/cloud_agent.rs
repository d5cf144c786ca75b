//! The cloud agent: complaints in, grounded targets out. It only wires CSG to the bus.

use std::sync::Arc;

use same_cloud::ground::Grounder;
use same_schemas::{
    AssetRef, Complaint, ErrorCause, ErrorReport, GroundedTarget, GroundingMethod, KeyFilter,
    MessageKind, SCHEMA_VERSION, StageLatency,
};

use crate::runtime::Bus;

/// Grounds one complaint into a `GroundedTarget`, or the `ErrorReport` that says why not.
pub fn ground(
    bus: &Bus,
    grounder: &Grounder,
    assets: &[AssetRef],
    complaint: &Complaint,
) -> Result<GroundedTarget, Box<ErrorReport>> {
    let started = std::time::Instant::now();
    let envelope = bus
        .envelope(
            complaint.envelope.route.clone(),
            [complaint.envelope.message_id.clone()],
        )
        .with_assets(assets.iter().cloned());
    match grounder.ground(&complaint.text) {
        Ok(g) => {
            let mut envelope = envelope;
            envelope.latencies.push(StageLatency {
                stage: "csg".into(),
                duration_ns: u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX),
            });
            Ok(GroundedTarget {
                schema_version: SCHEMA_VERSION,
                envelope,
                complaint_id: complaint.complaint_id.clone(),
                complaint_message: complaint.envelope.message_id.clone(),
                primary: g.primary,
                secondary: g.secondary,
                evidence: g.evidence,
                method: GroundingMethod::Retrieval,
                low_confidence: g.low_confidence,
            })
        }
        Err(e) => Err(Box::new(ErrorReport {
            schema_version: SCHEMA_VERSION,
            envelope,
            cause: ErrorCause::Stage,
            key: None,
            message_id: Some(complaint.envelope.message_id.clone()),
            field: Some("text".into()),
            stage: Some("csg".into()),
            text: e.to_string(),
        })),
    }
}

/// Serves complaints until `stop` resolves; `ready` is called once it is subscribed.
pub async fn run(
    bus: Bus,
    grounder: Arc<Grounder>,
    assets: Vec<AssetRef>,
    ready: impl FnOnce(),
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let complaints = bus
        .subscribe::<Complaint>(&KeyFilter::kind(MessageKind::Complaint))
        .await?;
    ready();
    tokio::pin!(stop);
    loop {
        let received = tokio::select! {
            () = &mut stop => break,
            r = complaints.recv() => match r { Some(r) => r, None => break },
        };
        let (b, g, a) = (bus.clone(), grounder.clone(), assets.clone());
        let result =
            tokio::task::spawn_blocking(move || ground(&b, &g, &a, &received.message)).await?;
        match result {
            Ok(target) => bus.publish(&target).await.map(|_| ())?,
            Err(report) => bus.publish(report.as_ref()).await.map(|_| ())?,
        }
    }
    Ok(())
}
