//! `same robot --site S --bed B`: the robot-side client. It takes the bed's probe
//! initializations (the latest state by query at start, then live with history), refuses
//! stale, outdated or out-of-workspace poses, "executes" the best remaining pose, publishes
//! its `Outcome`, and can republish the poses as a ROS 2 `PoseArray` for
//! `zenoh-bridge-ros2dds`.

use std::collections::BTreeSet;
use std::io::BufRead as _;
use std::process::ExitCode;
use std::time::Duration;

use same_schemas::{
    AgentId, AgentRole, BedId, KeyFilter, MessageId, MessageKind, ProbeInitialization, SiteId,
    VerdictSource, now_ns,
};

use super::duration::parse_duration;
use crate::robot::{self, RobotPolicy, VerdictRule, Workspace};
use crate::runtime::{Bus, ZenohArgs, liveliness, shutdown};

/// Options of `same robot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The site of the bed.
    #[arg(long)]
    pub site: SiteId,
    /// The bed this robot serves.
    #[arg(long)]
    pub bed: BedId,
    /// This robot's id (default: `robot-<site>-<bed>`).
    #[arg(long)]
    pub agent_id: Option<AgentId>,
    /// Refuse probe initializations older than this: `30s`, `500ms`, `2m`.
    #[arg(long, default_value = "30s", value_parser = parse_duration)]
    pub max_age: Duration,
    /// The reachable box, `xmin,ymin,zmin,xmax,ymax,zmax` metres, in `robot_base` when the
    /// poses carry it, else in `world`. Poses outside are refused.
    #[arg(long)]
    pub workspace: Option<Workspace>,
    /// Where each executed pose's verdict comes from.
    #[arg(long, value_enum, default_value_t = VerdictRule::Alignment)]
    pub verdict: VerdictRule,
    /// Also republish every probe initialization's poses as a ROS 2 `geometry_msgs/PoseArray`
    /// (CDR) on `same/ros/<site>/<bed>/probe_poses`.
    #[arg(long)]
    pub ros: bool,
    /// Exit after handling this many probe initializations (default: run until Ctrl-C).
    #[arg(long)]
    pub count: Option<usize>,
    /// Print one JSON line per handled probe initialization.
    #[arg(long)]
    pub json: bool,
}

pub async fn run(zenoh: &ZenohArgs, args: Args) -> anyhow::Result<ExitCode> {
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-robot"));
    let agent = match args.agent_id.clone() {
        Some(a) => a,
        None => AgentId::new(format!("robot-{}-{}", args.site, args.bed))?,
    };
    let _token = liveliness::declare(&session, AgentRole::Robot, &agent).await?;
    let filter =
        KeyFilter::bed(args.site.clone(), args.bed.clone()).of_kind(MessageKind::ProbeInit);
    let live = bus
        .subscribe_with_history::<ProbeInitialization>(&filter)
        .await?;
    // The latest state, for a robot that starts after the edge published it.
    let latest = bus
        .get::<ProbeInitialization>(&filter.to_string(), Duration::from_secs(2))
        .await?;
    let mut robot = Robot {
        bus: &bus,
        policy: RobotPolicy::new(args.max_age, args.workspace),
        args: &args,
        handled: BTreeSet::new(),
    };
    for r in latest {
        robot.handle(&r.message).await?;
    }
    let stop = shutdown::signal();
    tokio::pin!(stop);
    while args.count.is_none_or(|n| robot.handled.len() < n) {
        let probe = tokio::select! {
            () = &mut stop => break,
            r = live.recv() => match r { Some(r) => r.message, None => break },
        };
        robot.handle(&probe).await?;
    }
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}

struct Robot<'a> {
    bus: &'a Bus,
    policy: RobotPolicy,
    args: &'a Args,
    /// Probe initializations already handled (history and query may both deliver one).
    handled: BTreeSet<MessageId>,
}

impl Robot<'_> {
    async fn handle(&mut self, probe: &ProbeInitialization) -> anyhow::Result<()> {
        if !self.handled.insert(probe.envelope.message_id.clone()) {
            return Ok(());
        }
        if self.args.ros {
            let key = same_schemas::keys::ros_probe_poses(&self.args.site, &self.args.bed);
            let pose_qos = crate::runtime::qos::of_kind(same_schemas::MessageKind::ProbeInit);
            self.bus
                .session()
                .put(key.clone(), robot::pose_array_cdr(probe)?)
                .encoding(zenoh::bytes::Encoding::APPLICATION_CDR)
                .congestion_control(pose_qos.congestion)
                .priority(pose_qos.priority)
                .await
                .map_err(|e| anyhow::anyhow!("put {key}: {e}"))?;
        }
        let line = match self.policy.choose(probe, now_ns()) {
            Err(refusal) => {
                tracing::warn!(probe = %probe.envelope.message_id, "refused: {refusal}");
                serde_json::json!({
                    "probe_init": probe.envelope.message_id,
                    "session": probe.envelope.route.session,
                    "executed": false,
                    "refused": refusal.to_string(),
                })
            }
            Ok(choice) => {
                let (verdict, source) = match robot::scripted_verdict(self.args.verdict, &choice) {
                    Some(v) => (v, VerdictSource::Scripted),
                    None => (ask_operator(probe, &choice).await?, VerdictSource::Operator),
                };
                let outcome = robot::outcome(self.bus, probe, &choice, verdict, source);
                self.bus.publish(&outcome).await?;
                serde_json::json!({
                    "probe_init": probe.envelope.message_id,
                    "session": probe.envelope.route.session,
                    "executed": true,
                    "organ": probe.organ,
                    "location": choice.target.location,
                    "rank": choice.candidate.rank,
                    "pose": choice.pose,
                    "score": choice.candidate.score,
                    "organ_seen": outcome.verdict.organ_seen,
                    "outcome": outcome.envelope.message_id,
                })
            }
        };
        if self.args.json {
            println!("{line}");
        } else {
            print_line(&line);
        }
        Ok(())
    }
}

fn print_line(line: &serde_json::Value) {
    let field = |k: &str| line.get(k).map(ToString::to_string).unwrap_or_default();
    if line.get("executed") == Some(&serde_json::Value::Bool(true)) {
        println!(
            "executed {} {} rank {} score {}: pose {} (organ seen: {})",
            field("organ"),
            field("location"),
            field("rank"),
            field("score"),
            field("pose"),
            field("organ_seen")
        );
    } else {
        println!("refused {}: {}", field("probe_init"), field("refused"));
    }
}

/// Asks the operator, on standard input, whether the organ is in view.
async fn ask_operator(
    probe: &ProbeInitialization,
    choice: &robot::Choice,
) -> anyhow::Result<same_schemas::ViewVerdict> {
    println!(
        "execute {} {} rank {} at {:?}; organ in view? [y/n]",
        probe.organ.as_str(),
        choice.target.location.as_str(),
        choice.candidate.rank,
        choice.pose.pose.position
    );
    let answer = tokio::task::spawn_blocking(|| {
        let mut line = String::new();
        std::io::stdin().lock().read_line(&mut line).map(|_| line)
    })
    .await??;
    Ok(robot::verdict(answer.trim().eq_ignore_ascii_case("y")))
}
