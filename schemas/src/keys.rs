//! Key expressions: the one place that builds and parses SAMe's Zenoh keys.
//!
//! | key | what |
//! |---|---|
//! | `same/v1/<site>/<bed>/<session>/<kind>` | live messages |
//! | `same/replay/v1/<site>/<bed>/<session>/<kind>` | replayed messages, never read by live agents |
//! | `same/alive/v1/<role>/<agent>` | liveliness tokens |
//! | `same/status/v1/<role>/<agent>` | each agent's status queryable |
//! | `same/ros/<site>/<bed>/probe_poses`, `same/ros/<site>/<bed>/camera/**` | ROS 2 topics through `zenoh-bridge-ros2dds` |
//!
//! The access-control rules (`same deploy`) use the patterns below ([`data_pattern`],
//! [`bed_pattern`], [`liveliness_tree`], [`status_tree`]), which take wildcard chunks (`*`,
//! `name-$*`) where the typed keys take ids.
//!
//! The edge agent also answers queries on the live keys of its bed (`anatomy`, `probe_init`,
//! `body`, `observation`) with its latest state, so a robot that restarts can `get` it.

use std::fmt;

use crate::error::KeyError;
use crate::ids::{AgentId, BedId, SessionId, SiteId};
use crate::kind::MessageKind;
use crate::messages::AgentRole;

/// First chunk of every SAMe key.
pub const ROOT: &str = "same";
/// The key-space version.
pub const VERSION: &str = "v1";

/// Live messages, or their replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Namespace {
    #[default]
    Live,
    /// `same/replay/...`: a replay never drives a live robot.
    Replay,
}

impl Namespace {
    fn prefix(self) -> &'static str {
        match self {
            Namespace::Live => "same/v1",
            Namespace::Replay => "same/replay/v1",
        }
    }
}

/// The key of one message: `same/v1/<site>/<bed>/<session>/<kind>`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct MessageKey {
    pub namespace: Namespace,
    pub site: SiteId,
    pub bed: BedId,
    pub session: SessionId,
    pub kind: MessageKind,
}

impl MessageKey {
    /// A live key.
    pub fn new(site: SiteId, bed: BedId, session: SessionId, kind: MessageKind) -> Self {
        Self {
            namespace: Namespace::Live,
            site,
            bed,
            session,
            kind,
        }
    }

    /// The key of a message's route and kind.
    pub fn for_route(route: &crate::Route, kind: MessageKind) -> Self {
        Self::new(
            route.site.clone(),
            route.bed.clone(),
            route.session.clone(),
            kind,
        )
    }

    /// The same key in another namespace.
    #[must_use]
    pub fn in_namespace(mut self, namespace: Namespace) -> Self {
        self.namespace = namespace;
        self
    }

    /// The same key with another session id (replay `--remap-session`).
    #[must_use]
    pub fn with_session(mut self, session: SessionId) -> Self {
        self.session = session;
        self
    }

    /// Parses a concrete key (no wildcards).
    pub fn parse(key: &str) -> Result<Self, KeyError> {
        let bad = || KeyError::BadKey(key.to_owned());
        let (namespace, rest) = if let Some(rest) = key.strip_prefix("same/v1/") {
            (Namespace::Live, rest)
        } else if let Some(rest) = key.strip_prefix("same/replay/v1/") {
            (Namespace::Replay, rest)
        } else {
            return Err(bad());
        };
        let parts: Vec<&str> = rest.split('/').collect();
        let [site, bed, session, kind] = parts.as_slice() else {
            return Err(bad());
        };
        Ok(Self {
            namespace,
            site: site.parse()?,
            bed: bed.parse()?,
            session: session.parse()?,
            kind: kind.parse()?,
        })
    }
}

impl fmt::Display for MessageKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}/{}/{}/{}/{}",
            self.namespace.prefix(),
            self.site,
            self.bed,
            self.session,
            self.kind
        )
    }
}

/// A selector over message keys: each part `None` is a `*` wildcard.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyFilter {
    pub namespace: Namespace,
    pub site: Option<SiteId>,
    pub bed: Option<BedId>,
    pub session: Option<SessionId>,
    pub kind: Option<MessageKind>,
}

impl KeyFilter {
    /// Every live message: `same/v1/**`.
    pub fn all() -> Self {
        Self::default()
    }

    /// Every message of one kind: `same/v1/*/*/*/<kind>`.
    pub fn kind(kind: MessageKind) -> Self {
        Self {
            kind: Some(kind),
            ..Self::default()
        }
    }

    /// Every message of one bed: `same/v1/<site>/<bed>/*/*`, narrowed by [`Self::of_kind`].
    pub fn bed(site: SiteId, bed: BedId) -> Self {
        Self {
            site: Some(site),
            bed: Some(bed),
            ..Self::default()
        }
    }

    /// Narrows to one kind.
    #[must_use]
    pub fn of_kind(mut self, kind: MessageKind) -> Self {
        self.kind = Some(kind);
        self
    }

    /// Narrows to one session.
    #[must_use]
    pub fn of_session(mut self, session: SessionId) -> Self {
        self.session = Some(session);
        self
    }

    /// Moves to another namespace.
    #[must_use]
    pub fn in_namespace(mut self, namespace: Namespace) -> Self {
        self.namespace = namespace;
        self
    }

    /// Whether a concrete key matches.
    pub fn matches(&self, key: &MessageKey) -> bool {
        self.namespace == key.namespace
            && self.site.as_ref().is_none_or(|s| *s == key.site)
            && self.bed.as_ref().is_none_or(|b| *b == key.bed)
            && self.session.as_ref().is_none_or(|s| *s == key.session)
            && self.kind.is_none_or(|k| k == key.kind)
    }
}

impl fmt::Display for KeyFilter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.site.is_none()
            && self.bed.is_none()
            && self.session.is_none()
            && self.kind.is_none()
        {
            return write!(f, "{}/**", self.namespace.prefix());
        }
        let part = |o: Option<&str>| o.unwrap_or("*").to_owned();
        write!(
            f,
            "{}/{}/{}/{}/{}",
            self.namespace.prefix(),
            part(self.site.as_ref().map(SiteId::as_str)),
            part(self.bed.as_ref().map(BedId::as_str)),
            part(self.session.as_ref().map(SessionId::as_str)),
            part(self.kind.map(MessageKind::as_str)),
        )
    }
}

/// The liveliness key of an agent: `same/alive/v1/<role>/<agent>`.
pub fn liveliness(role: AgentRole, agent: &AgentId) -> String {
    format!("same/alive/v1/{}/{agent}", role.as_str())
}

/// All liveliness tokens of a role: `same/alive/v1/<role>/*`.
pub fn liveliness_of_role(role: AgentRole) -> String {
    format!("same/alive/v1/{}/*", role.as_str())
}

/// All liveliness tokens: `same/alive/v1/**`.
pub const LIVELINESS_ALL: &str = "same/alive/v1/**";

/// The status queryable of an agent: `same/status/v1/<role>/<agent>`.
pub fn status_queryable(role: AgentRole, agent: &AgentId) -> String {
    format!("same/status/v1/{}/{agent}", role.as_str())
}

/// All status queryables of a role: `same/status/v1/<role>/*`.
pub fn status_of_role(role: AgentRole) -> String {
    format!("same/status/v1/{}/*", role.as_str())
}

/// Parses the agent id out of a liveliness or status key.
pub fn agent_of_key(key: &str) -> Option<(AgentRole, AgentId)> {
    let rest = key
        .strip_prefix("same/alive/v1/")
        .or_else(|| key.strip_prefix("same/status/v1/"))?;
    let (role, agent) = rest.split_once('/')?;
    let role = serde_json::from_value(serde_json::Value::String(role.to_owned())).ok()?;
    Some((role, agent.parse().ok()?))
}

/// Every status queryable: `same/status/v1/**`.
pub const STATUS_ALL: &str = "same/status/v1/**";

/// Every SAMe key, live and replayed: `same/**`.
pub const EVERYTHING: &str = "same/**";

/// Every replayed message: `same/replay/**`.
pub const REPLAY_ALL: &str = "same/replay/**";

/// `key` and every key below it: `<key>/**`.
pub fn below(key: &str) -> String {
    format!("{key}/**")
}

/// The live keys of one kind under chunk patterns (`*`, an id, or `name-$*`):
/// `same/v1/<site>/<bed>/<session>/<kind>/**`.
pub fn data_pattern(site: &str, bed: &str, session: &str, kind: MessageKind) -> String {
    format!(
        "{}/{site}/{bed}/{session}/{}/**",
        Namespace::Live.prefix(),
        kind.as_str()
    )
}

/// Every live key of one bed: `same/v1/<site>/<bed>/**` (its latest-state queryable).
pub fn bed_pattern(site: &SiteId, bed: &BedId) -> String {
    format!("{}/{site}/{bed}/**", Namespace::Live.prefix())
}

/// Every liveliness token of a role: `same/alive/v1/<role>/**`.
pub fn liveliness_tree(role: AgentRole) -> String {
    format!("same/alive/v1/{}/**", role.as_str())
}

/// Every status queryable of a role: `same/status/v1/<role>/**`.
pub fn status_tree(role: AgentRole) -> String {
    format!("same/status/v1/{}/**", role.as_str())
}

/// The Zenoh key on which a bed's robot republishes its poses for `zenoh-bridge-ros2dds`:
/// `same/ros/<site>/<bed>/probe_poses`, which the bridge maps to the ROS 2 topic
/// `/same/ros/<site>/<bed>/probe_poses` (type `geometry_msgs/msg/PoseArray`).
///
/// ROS 2 name tokens allow only letters, digits and single underscores and must not start
/// with a digit, so each id is mapped: every other character becomes `_`, repeated `_`
/// collapse, and a leading digit gets an `id` prefix (`bed-1` -> `bed_1`, `7b` -> `id7b`).
pub fn ros_probe_poses(site: &SiteId, bed: &BedId) -> String {
    format!("{}/probe_poses", ros_bed(site, bed))
}

/// `same/ros/<site>/<bed>/camera`, with ids mapped as by [`ros_probe_poses`]: where a bed's
/// ROS 2 camera topics are expected (a bridge with the namespace `/same/ros/<site>/<bed>` maps
/// the driver's `/camera/...` topics under it), and what the deployment's ACL lets the bed's
/// edge agent read (below it: `/**`).
pub fn ros_camera_prefix(site: &SiteId, bed: &BedId) -> String {
    format!("{}/camera", ros_bed(site, bed))
}

fn ros_bed(site: &SiteId, bed: &BedId) -> String {
    format!(
        "same/ros/{}/{}",
        ros_token(site.as_str()),
        ros_token(bed.as_str())
    )
}

fn ros_token(id: &str) -> String {
    let mut out = String::with_capacity(id.len() + 2);
    for c in id.chars() {
        let c = if c.is_ascii_alphanumeric() { c } else { '_' };
        if !(c == '_' && out.ends_with('_')) {
            out.push(c);
        }
    }
    let out = out.trim_matches('_').to_owned();
    match out.chars().next() {
        Some(c) if c.is_ascii_digit() => format!("id{out}"),
        Some(_) => out,
        None => "id".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_tokens_are_valid_ros_names() {
        assert_eq!(ros_token("bed-1"), "bed_1");
        assert_eq!(ros_token("7b"), "id7b");
        assert_eq!(ros_token("a..b"), "a_b");
        assert_eq!(ros_token("demo-site"), "demo_site");
        let (site, bed) = ("site-p".parse().expect("id"), "bed-1".parse().expect("id"));
        assert_eq!(
            ros_probe_poses(&site, &bed),
            "same/ros/site_p/bed_1/probe_poses"
        );
        assert_eq!(
            ros_camera_prefix(&site, &bed),
            "same/ros/site_p/bed_1/camera"
        );
    }

    #[test]
    fn acl_patterns() {
        assert_eq!(
            data_pattern("*", "*", "triage-$*", MessageKind::Target),
            "same/v1/*/*/triage-$*/target/**"
        );
        let (site, bed) = ("s".parse().expect("id"), "b".parse().expect("id"));
        assert_eq!(bed_pattern(&site, &bed), "same/v1/s/b/**");
        assert_eq!(liveliness_tree(AgentRole::Cloud), "same/alive/v1/cloud/**");
        assert_eq!(status_tree(AgentRole::Edge), "same/status/v1/edge/**");
    }
}
