//! `same triage "COMPLAINT" --site S --bed B`: publishes a complaint for a bed and waits for
//! its grounded target and probe initialization (remote triage's client).

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use same_schemas::{
    AgentId, AgentRole, AnyMessage, BedId, Complaint, ComplaintId, ErrorCause, KeyFilter,
    MessageKind, Route, SCHEMA_VERSION, Sender, SenderRole, SessionId, SiteId,
};

use super::duration::parse_duration;
use crate::runtime::{Bus, ZenohArgs, liveliness};

/// Options of `same triage`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The complaint, as the patient or clinician said it.
    pub text: String,
    /// The site of the bed.
    #[arg(long)]
    pub site: SiteId,
    /// The bed.
    #[arg(long)]
    pub bed: BedId,
    /// The session (default: a new one, `<sender-id>-<random>`: a triage identity owns the
    /// sessions that start with its id, which the deployment's access control enforces).
    #[arg(long)]
    pub session: Option<SessionId>,
    /// How long to wait for the probe initialization: `30s`, `500ms`, `2m`.
    #[arg(long, default_value = "30s", value_parser = parse_duration)]
    pub wait: Duration,
    /// This client's id, stamped as the complaint's sender.
    #[arg(long, default_value = "triage")]
    pub sender_id: AgentId,
    /// Print the target, the probe initialization and any errors as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// What came back for the complaint.
#[derive(Debug, Default, serde::Serialize)]
struct Answer {
    complaint: Option<Complaint>,
    target: Option<same_schemas::GroundedTarget>,
    probe_init: Option<same_schemas::ProbeInitialization>,
    errors: Vec<same_schemas::ErrorReport>,
    timed_out: bool,
}

/// An error that ends the wait: a stage refused, or the agent was busy or out of time.
fn is_terminal(e: &same_schemas::ErrorReport) -> bool {
    e.stage.is_some() || matches!(e.cause, ErrorCause::Busy | ErrorCause::Timeout)
}

pub async fn run(zenoh: &ZenohArgs, args: Args) -> anyhow::Result<ExitCode> {
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-triage"));
    let _token = liveliness::declare(&session, AgentRole::Triage, &args.sender_id).await?;
    let session_id = match args.session {
        Some(s) => s,
        None => SessionId::new(format!("{}-{}", args.sender_id, SessionId::random()))?,
    };
    let route = Route {
        site: args.site,
        bed: args.bed,
        session: session_id,
    };
    // One subscriber per kind read, so that each stays within what the access control
    // grants a triage identity.
    let of_kind = |kind| {
        KeyFilter::bed(route.site.clone(), route.bed.clone())
            .of_session(route.session.clone())
            .of_kind(kind)
    };
    let targets = bus
        .subscribe::<AnyMessage>(&of_kind(MessageKind::Target))
        .await?;
    let probes = bus
        .subscribe::<AnyMessage>(&of_kind(MessageKind::ProbeInit))
        .await?;
    let errors = bus
        .subscribe::<AnyMessage>(&of_kind(MessageKind::Error))
        .await?;
    let complaint = Complaint {
        schema_version: SCHEMA_VERSION,
        envelope: bus.envelope(route.clone(), []),
        complaint_id: ComplaintId::random(),
        text: args.text,
        language: "en".into(),
        sender: Sender {
            role: SenderRole::Triage,
            id: args.sender_id,
        },
    };
    bus.publish(&complaint).await?;
    let mut answer = Answer {
        complaint: Some(complaint),
        ..Answer::default()
    };
    let deadline = tokio::time::Instant::now() + args.wait;
    loop {
        let next = async {
            tokio::select! {
                r = targets.recv() => r,
                r = probes.recv() => r,
                r = errors.recv() => r,
            }
        };
        let Ok(Some(r)) = tokio::time::timeout_at(deadline, next).await else {
            answer.timed_out = true;
            break;
        };
        match r.message {
            AnyMessage::Target(t) => answer.target = Some(*t),
            AnyMessage::ProbeInit(p) => {
                answer.probe_init = Some(*p);
                break;
            }
            AnyMessage::Error(e) => {
                let terminal = is_terminal(&e);
                answer.errors.push(*e);
                if terminal {
                    break;
                }
            }
            _ => {}
        }
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&answer)?)?;
    } else {
        print_answer(&mut out, &route, &answer)?;
    }
    out.flush()?;
    drop(out);
    crate::runtime::close(session).await?;
    Ok(if answer.probe_init.is_some() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Writes the answer for a person; a closed pipe (`| head`) is an error the caller ends on.
fn print_answer(out: &mut impl Write, route: &Route, answer: &Answer) -> std::io::Result<()> {
    writeln!(
        out,
        "session {}/{}/{}",
        route.site, route.bed, route.session
    )?;
    if let Some(t) = &answer.target {
        let locations: Vec<&str> = t
            .primary
            .locations
            .iter()
            .map(|l| l.location.as_str())
            .collect();
        writeln!(
            out,
            "target: {} ({:?}), locations {}, confidence {:.2}{}",
            t.primary.organ.as_str(),
            t.primary.task,
            locations.join(", "),
            t.primary.confidence,
            if t.low_confidence {
                ", low confidence"
            } else {
                ""
            }
        )?;
    }
    if let Some(p) = &answer.probe_init {
        for target in &p.targets {
            writeln!(
                out,
                "probe: {} {}",
                p.organ.as_str(),
                target.location.as_str()
            )?;
            for c in &target.candidates {
                writeln!(
                    out,
                    "  #{} contact {:?} m, score {:.3} (s_align {:.3}, s_skel {:.3})",
                    c.rank, c.contact, c.score, c.s_align, c.s_skel
                )?;
            }
        }
    }
    for e in &answer.errors {
        writeln!(
            out,
            "error ({:?}{}): {}",
            e.cause,
            e.stage
                .as_deref()
                .map(|s| format!(", {s}"))
                .unwrap_or_default(),
            e.text
        )?;
    }
    if answer.timed_out {
        writeln!(out, "no probe initialization before the wait ran out")?;
    }
    Ok(())
}
