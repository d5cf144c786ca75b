//! The pipeline chains of a recording, followed through message ids: each complaint, the
//! targets grounded from it, the probe initializations computed for each target (with the
//! observation and anatomy state they came from), and the outcomes the robot reported.
//!
//! Links are the ids the messages carry: `GroundedTarget.complaint_message`, the edge
//! outputs' `envelope.parents` (observation, target), `Outcome.probe_init_message`, and an
//! `ErrorReport`'s `message_id`.

use std::collections::BTreeMap;

use same_schemas::{
    AnatomyState, AnyMessage, BodyObservation, Complaint, ErrorReport, GroundedTarget, MessageId,
    Outcome, ProbeInitialization, SessionId,
};

/// One probe initialization and what it came from and led to.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeChain<'a> {
    pub probe: &'a ProbeInitialization,
    /// The observation its envelope names, when recorded.
    pub observation: Option<&'a BodyObservation>,
    /// The anatomy state computed from the same observation and target, when recorded.
    pub anatomy: Option<&'a AnatomyState>,
    pub outcomes: Vec<&'a Outcome>,
}

/// One grounded target and its probe initializations.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetChain<'a> {
    pub target: &'a GroundedTarget,
    pub probes: Vec<ProbeChain<'a>>,
    /// Errors about the target (the edge stages refused it).
    pub errors: Vec<&'a ErrorReport>,
}

/// One complaint and what became of it.
#[derive(Debug, Clone, PartialEq)]
pub struct ComplaintChain<'a> {
    pub complaint: &'a Complaint,
    pub targets: Vec<TargetChain<'a>>,
    /// Errors about the complaint (CSG refused it, or the cloud was busy).
    pub errors: Vec<&'a ErrorReport>,
}

/// The chains of every session, in the order their complaints were recorded.
pub fn chains(messages: &[AnyMessage]) -> BTreeMap<SessionId, Vec<ComplaintChain<'_>>> {
    let by_id: BTreeMap<&MessageId, &AnyMessage> = messages
        .iter()
        .map(|m| (&m.envelope().message_id, m))
        .collect();
    let mut out: BTreeMap<SessionId, Vec<ComplaintChain<'_>>> = BTreeMap::new();
    for m in messages {
        let AnyMessage::Complaint(complaint) = m else {
            continue;
        };
        let id = &complaint.envelope.message_id;
        let targets = messages
            .iter()
            .filter_map(|m| match m {
                AnyMessage::Target(t) if t.complaint_message == *id => Some(t.as_ref()),
                _ => None,
            })
            .map(|target| TargetChain {
                target,
                probes: probes_of(messages, &by_id, &target.envelope.message_id),
                errors: errors_about(messages, &target.envelope.message_id),
            })
            .collect();
        out.entry(complaint.envelope.route.session.clone())
            .or_default()
            .push(ComplaintChain {
                complaint: complaint.as_ref(),
                targets,
                errors: errors_about(messages, id),
            });
    }
    out
}

/// The errors about the message `id`.
fn errors_about<'a>(messages: &'a [AnyMessage], id: &MessageId) -> Vec<&'a ErrorReport> {
    messages
        .iter()
        .filter_map(|m| match m {
            AnyMessage::Error(e) if e.message_id.as_ref() == Some(id) => Some(e.as_ref()),
            _ => None,
        })
        .collect()
}

/// The probe initializations computed for `target`, with their inputs and outcomes.
fn probes_of<'a>(
    messages: &'a [AnyMessage],
    by_id: &BTreeMap<&MessageId, &'a AnyMessage>,
    target: &MessageId,
) -> Vec<ProbeChain<'a>> {
    messages
        .iter()
        .filter_map(|m| match m {
            AnyMessage::ProbeInit(p) if p.envelope.parents.contains(target) => Some(p.as_ref()),
            _ => None,
        })
        .map(|probe| {
            let observation = probe
                .envelope
                .parents
                .iter()
                .find_map(|p| match by_id.get(p) {
                    Some(AnyMessage::Observation(o)) => Some(o.as_ref()),
                    _ => None,
                });
            let anatomy = messages.iter().find_map(|m| match m {
                AnyMessage::Anatomy(a) if a.envelope.parents == probe.envelope.parents => {
                    Some(a.as_ref())
                }
                _ => None,
            });
            let outcomes = messages
                .iter()
                .filter_map(|m| match m {
                    AnyMessage::Outcome(o) if o.probe_init_message == probe.envelope.message_id => {
                        Some(o.as_ref())
                    }
                    _ => None,
                })
                .collect();
            ProbeChain {
                probe,
                observation,
                anatomy,
                outcomes,
            }
        })
        .collect()
}
