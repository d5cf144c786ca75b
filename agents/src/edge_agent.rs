//! The edge agent of one bed: it keeps the latest observation of each session and, when a
//! target arrives (or an observation for a pending target), runs the edge stages and
//! publishes the body, the anatomy and the probe initialization.

use std::collections::BTreeMap;
use std::sync::Arc;

use same_schemas::{
    BedId, BodyObservation, ErrorCause, ErrorReport, GroundedTarget, KeyFilter, MessageKind,
    SCHEMA_VERSION, SessionId, SiteId,
};

use crate::edge_stages::EdgeStages;
use crate::runtime::Bus;

/// Serves the bed `site`/`bed` until `stop` resolves; `ready` is called once it is subscribed.
pub async fn run(
    bus: Bus,
    stages: Arc<EdgeStages>,
    site: SiteId,
    bed: BedId,
    ready: impl FnOnce(),
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let bed_filter = KeyFilter::bed(site, bed);
    let observations = bus
        .subscribe_with_history::<BodyObservation>(
            &bed_filter.clone().of_kind(MessageKind::Observation),
        )
        .await?;
    let targets = bus
        .subscribe_with_history::<GroundedTarget>(&bed_filter.of_kind(MessageKind::Target))
        .await?;
    ready();
    let mut latest: BTreeMap<SessionId, BodyObservation> = BTreeMap::new();
    let mut pending: BTreeMap<SessionId, GroundedTarget> = BTreeMap::new();
    tokio::pin!(stop);
    loop {
        let session = tokio::select! {
            () = &mut stop => break,
            o = observations.recv() => {
                let Some(o) = o else { break };
                let session = o.key.session.clone();
                latest.insert(session.clone(), o.message);
                session
            }
            t = targets.recv() => {
                let Some(t) = t else { break };
                let session = t.key.session.clone();
                pending.insert(session.clone(), t.message);
                session
            }
        };
        let (Some(observation), Some(target)) = (latest.get(&session), pending.get(&session))
        else {
            continue;
        };
        let (observation, target) = (observation.clone(), target.clone());
        pending.remove(&session);
        let (b, s) = (bus.clone(), stages.clone());
        let t = target.clone();
        let outputs = tokio::task::spawn_blocking(move || s.run(&b, &observation, &t)).await?;
        match outputs {
            Ok(out) => {
                bus.publish(&out.body).await?;
                bus.publish(&out.anatomy).await?;
                bus.publish(&out.probe).await?;
            }
            Err(e) => {
                let report = ErrorReport {
                    schema_version: SCHEMA_VERSION,
                    envelope: bus.envelope(
                        target.envelope.route.clone(),
                        [target.envelope.message_id.clone()],
                    ),
                    cause: ErrorCause::Stage,
                    key: None,
                    message_id: Some(target.envelope.message_id.clone()),
                    field: None,
                    stage: Some(e.stage().into()),
                    text: e.to_string(),
                };
                tracing::warn!(session = %session, "edge stages refused: {e}");
                bus.publish(&report).await?;
            }
        }
    }
    Ok(())
}
