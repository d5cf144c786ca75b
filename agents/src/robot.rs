//! The robot side's safety policy and its outputs, free of Zenoh: which probe pose of a
//! `ProbeInitialization` may be executed, the `Outcome` that records what happened, and the
//! ROS 2 `geometry_msgs/PoseArray` a ROS robot consumes.
//!
//! A pose is refused when its message is older than the configured age, when a newer probe
//! initialization of the same session has been seen (it was computed from an outdated
//! observation), or when it lies outside the configured workspace.

use std::collections::BTreeMap;
use std::time::Duration;

use same_schemas::cdr::{self, Header, PoseArray, Time};
use same_schemas::{
    Candidate, Frame, FramedPose, ImageQuality, MessageId, Outcome, Pose, ProbeInitialization,
    SCHEMA_VERSION, SessionId, TargetInit, VerdictSource, ViewVerdict,
};

use crate::runtime::Bus;

/// An axis-aligned box the probe tip may reach, metres, in the frame of the poses it checks
/// (`robot_base` when the bed's extrinsic is known, else `world`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    min: [f64; 3],
    max: [f64; 3],
}

impl Workspace {
    /// The box `[min, max]`; every bound finite and `min < max` on each axis.
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Result<Self, String> {
        let ok = (0..3).all(|i| min[i].is_finite() && max[i].is_finite() && min[i] < max[i]);
        if ok {
            Ok(Self { min, max })
        } else {
            Err(format!(
                "a workspace needs finite bounds with min < max on every axis, got {min:?}..{max:?}"
            ))
        }
    }

    /// Whether `p` lies inside the box.
    pub fn contains(&self, p: &[f64; 3]) -> bool {
        (0..3).all(|i| (self.min[i]..=self.max[i]).contains(&p[i]))
    }
}

impl std::str::FromStr for Workspace {
    type Err = String;

    /// `xmin,ymin,zmin,xmax,ymax,zmax` in metres.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("workspace `{s}`: {e}"))?;
        let [x0, y0, z0, x1, y1, z1] = v[..] else {
            return Err(format!(
                "workspace `{s}`: expected xmin,ymin,zmin,xmax,ymax,zmax (6 numbers, metres)"
            ));
        };
        Self::new([x0, y0, z0], [x1, y1, z1])
    }
}

/// What the robot refuses to execute, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    #[error("stale: the probe initialization is {age_s:.1} s old (limit {limit_s:.1} s)")]
    Stale { age_s: f64, limit_s: f64 },
    #[error("outdated: a newer probe initialization ({newer}) of this session was seen")]
    Outdated { newer: MessageId },
    #[error("no candidate lies inside the workspace ({checked} checked)")]
    OutsideWorkspace { checked: usize },
    #[error("the probe initialization has no candidate")]
    NoCandidate,
}

/// The pose chosen for execution.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    pub target: TargetInit,
    pub candidate: Candidate,
    /// The executed pose, in `robot_base` when the candidate has one, else in `world`.
    pub pose: FramedPose,
}

/// The robot's policy: how old a pose may be, and where the probe may go.
#[derive(Debug, Clone)]
pub struct RobotPolicy {
    max_age: Duration,
    workspace: Option<Workspace>,
    /// The newest probe initialization seen per session: publish time (ns) and id.
    newest: BTreeMap<SessionId, (u64, MessageId)>,
}

impl RobotPolicy {
    /// Refuses poses older than `max_age` and, if given, outside `workspace`.
    pub fn new(max_age: Duration, workspace: Option<Workspace>) -> Self {
        Self {
            max_age,
            workspace,
            newest: BTreeMap::new(),
        }
    }

    /// The best executable pose of `probe` at time `now_ns` (ns since the Unix epoch), or why
    /// there is none. Targets are tried in order, candidates by rank.
    pub fn choose(&mut self, probe: &ProbeInitialization, now_ns: u64) -> Result<Choice, Refusal> {
        let published = probe.envelope.publish_time_ns;
        let age = Duration::from_nanos(now_ns.saturating_sub(published));
        if age > self.max_age {
            return Err(Refusal::Stale {
                age_s: age.as_secs_f64(),
                limit_s: self.max_age.as_secs_f64(),
            });
        }
        let session = probe.envelope.route.session.clone();
        match self.newest.get(&session) {
            Some((t, id)) if *t > published => {
                return Err(Refusal::Outdated { newer: id.clone() });
            }
            _ => {
                self.newest
                    .insert(session, (published, probe.envelope.message_id.clone()));
            }
        }
        let mut checked = 0;
        for target in &probe.targets {
            for candidate in &target.candidates {
                checked += 1;
                let pose = match candidate.pose_robot_base {
                    Some(pose) => FramedPose {
                        frame: Frame::RobotBase,
                        pose,
                    },
                    None => FramedPose {
                        frame: Frame::World,
                        pose: candidate.pose,
                    },
                };
                if self
                    .workspace
                    .is_none_or(|w| w.contains(&pose.pose.position))
                {
                    return Ok(Choice {
                        target: target.clone(),
                        candidate: candidate.clone(),
                        pose,
                    });
                }
            }
        }
        if checked == 0 {
            Err(Refusal::NoCandidate)
        } else {
            Err(Refusal::OutsideWorkspace { checked })
        }
    }
}

/// How the robot learns whether a view was usable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VerdictRule {
    /// Scripted: the organ counts as seen when the candidate's `s_align` is at least 0.8 (a
    /// stand-in for a real image check, labelled `scripted` in the outcome).
    Alignment,
    /// Scripted: always seen.
    Seen,
    /// Scripted: never seen.
    NotSeen,
    /// Asked of the operator on standard input.
    Operator,
}

/// The verdict a scripted rule gives for `choice`; `None` for [`VerdictRule::Operator`].
pub fn scripted_verdict(rule: VerdictRule, choice: &Choice) -> Option<ViewVerdict> {
    let seen = match rule {
        VerdictRule::Alignment => choice.candidate.s_align >= 0.8,
        VerdictRule::Seen => true,
        VerdictRule::NotSeen => false,
        VerdictRule::Operator => return None,
    };
    Some(verdict(seen))
}

/// A verdict from whether the organ was seen.
pub fn verdict(seen: bool) -> ViewVerdict {
    ViewVerdict {
        organ_seen: seen,
        anatomy_match: None,
        image_quality: if seen {
            ImageQuality::Adequate
        } else {
            ImageQuality::Poor
        },
    }
}

/// The outcome `y` of executing `choice` of `probe`, for the recordings and the future
/// posterior update.
pub fn outcome(
    bus: &Bus,
    probe: &ProbeInitialization,
    choice: &Choice,
    verdict: ViewVerdict,
    source: VerdictSource,
) -> Outcome {
    Outcome {
        schema_version: SCHEMA_VERSION,
        envelope: bus.envelope(
            probe.envelope.route.clone(),
            [probe.envelope.message_id.clone()],
        ),
        probe_init_message: probe.envelope.message_id.clone(),
        organ: probe.organ,
        location: choice.target.location.clone(),
        candidate_rank: choice.candidate.rank,
        executed_pose: choice.pose,
        contact_force_n: None,
        verdict,
        verdict_source: source,
        ultrasound_frame: None,
    }
}

/// Every candidate pose of `probe`, best first per target, as a ROS 2 `PoseArray` in CDR.
/// The poses are in `robot_base` when every candidate has one (`frame_id: robot_base`), else
/// in `world`.
pub fn pose_array_cdr(probe: &ProbeInitialization) -> Result<Vec<u8>, cdr::CdrError> {
    let candidates: Vec<&Candidate> = probe.targets.iter().flat_map(|t| &t.candidates).collect();
    let in_robot_base =
        !candidates.is_empty() && candidates.iter().all(|c| c.pose_robot_base.is_some());
    let pose = |c: &Candidate| -> Pose {
        match (in_robot_base, c.pose_robot_base) {
            (true, Some(p)) => p,
            _ => c.pose,
        }
    };
    let frame = if in_robot_base {
        Frame::RobotBase
    } else {
        Frame::World
    };
    cdr::encode(&PoseArray {
        header: Header {
            stamp: Time::from_ns(probe.envelope.publish_time_ns),
            frame_id: frame.as_str().to_owned(),
        },
        poses: candidates
            .iter()
            .map(|c| cdr::Pose::from(&pose(c)))
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workspace_parses_and_checks_bounds() {
        let w: Workspace = "-1,-1,0,1,1,2".parse().unwrap();
        assert!(w.contains(&[0.0, 0.0, 1.0]));
        assert!(!w.contains(&[0.0, 0.0, 2.5]));
        assert!("1,2,3".parse::<Workspace>().is_err());
        assert!("0,0,0,0,1,1".parse::<Workspace>().is_err());
        assert!("0,0,0,nan,1,1".parse::<Workspace>().is_err());
    }

    #[test]
    fn stale_outdated_and_out_of_workspace_poses_are_refused() {
        use same_schemas::{MessageKind, examples};
        let same_schemas::AnyMessage::ProbeInit(probe) =
            examples::example(MessageKind::ProbeInit, &examples::route())
        else {
            panic!("the examples hold a probe initialization");
        };
        let t0 = probe.envelope.publish_time_ns;
        let mut policy = RobotPolicy::new(Duration::from_secs(5), None);
        let choice = policy.choose(&probe, t0 + 1_000_000_000).unwrap();
        assert_eq!(choice.candidate.rank, 1);
        assert!(matches!(
            policy.choose(&probe, t0 + 6_000_000_000),
            Err(Refusal::Stale { .. })
        ));
        let mut newer = probe.clone();
        newer.envelope.publish_time_ns = t0 + 2;
        newer.envelope.message_id = MessageId::random();
        policy.choose(&newer, t0 + 3).unwrap();
        assert!(matches!(
            policy.choose(&probe, t0 + 4),
            Err(Refusal::Outdated { .. })
        ));
        let far = Workspace::new([100.0; 3], [101.0; 3]).unwrap();
        let mut fenced = RobotPolicy::new(Duration::from_secs(5), Some(far));
        assert!(matches!(
            fenced.choose(&probe, t0),
            Err(Refusal::OutsideWorkspace { .. })
        ));
    }
}
