//! The key space (DESIGN.md §2), built in one place.
//!
//! ```
//! let t = protocol::Topics::new("default").unwrap();
//! assert_eq!(t.request("m1").unwrap(), "erosion/default/micro/m1/request");
//! assert!(protocol::topics::matches(&t.all(), &t.response()));
//! ```

use crate::messages::MessageKind;

/// Root of every topic.
pub const ROOT: &str = "erosion";

/// A name (namespace, node or run id) that cannot be one topic chunk.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {what} {name:?}: use 1-64 characters from A-Z a-z 0-9 _ - .")]
pub struct NameError {
    /// What the name is for.
    pub what: &'static str,
    /// The name given.
    pub name: String,
}

/// Checks that `name` is a valid topic chunk.
pub fn check_name(what: &'static str, name: &str) -> Result<(), NameError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(NameError {
            what,
            name: name.to_string(),
        })
    }
}

/// Topic names of one namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    ns: String,
}

impl Topics {
    /// Topics of namespace `ns`.
    pub fn new(ns: &str) -> Result<Self, NameError> {
        check_name("namespace", ns)?;
        Ok(Self { ns: ns.to_string() })
    }

    /// The namespace.
    pub fn ns(&self) -> &str {
        &self.ns
    }

    /// `erosion/<ns>/micro/<node>/request`: closure requests to one node.
    pub fn request(&self, node: &str) -> Result<String, NameError> {
        check_name("node id", node)?;
        Ok(format!("{ROOT}/{}/micro/{node}/request", self.ns))
    }

    /// `erosion/<ns>/micro/<node>/status`: heartbeats of one node.
    pub fn status(&self, node: &str) -> Result<String, NameError> {
        check_name("node id", node)?;
        Ok(format!("{ROOT}/{}/micro/{node}/status", self.ns))
    }

    /// `erosion/<ns>/micro/*/status`: heartbeats of every node.
    pub fn all_status(&self) -> String {
        format!("{ROOT}/{}/micro/*/status", self.ns)
    }

    /// `erosion/<ns>/micro/<node>/alive`: the presence token of one node (zenoh
    /// liveliness; not a topic, so recorders do not see it).
    pub fn alive(&self, node: &str) -> Result<String, NameError> {
        check_name("node id", node)?;
        Ok(format!("{ROOT}/{}/micro/{node}/alive", self.ns))
    }

    /// `erosion/<ns>/micro/*/alive`: presence tokens of every node.
    pub fn all_alive(&self) -> String {
        format!("{ROOT}/{}/micro/*/alive", self.ns)
    }

    /// `erosion/<ns>/macro/<run>/alive`: the presence token of one run's dispatcher
    /// (zenoh liveliness; not a topic). Micro-nodes that see one appear send a heartbeat
    /// at once, so a dispatcher that starts knows every live node within milliseconds
    /// instead of at their next 1 Hz heartbeat.
    pub fn dispatcher_alive(&self, run: &str) -> Result<String, NameError> {
        check_name("run id", run)?;
        Ok(format!("{ROOT}/{}/macro/{run}/alive", self.ns))
    }

    /// `erosion/<ns>/macro/*/alive`: presence tokens of every dispatcher.
    pub fn all_dispatchers_alive(&self) -> String {
        format!("{ROOT}/{}/macro/*/alive", self.ns)
    }

    /// `erosion/<ns>/closure/response`: every closure response.
    pub fn response(&self) -> String {
        format!("{ROOT}/{}/closure/response", self.ns)
    }

    /// `erosion/<ns>/macro/<run>/status`: progress of one run.
    pub fn run_status(&self, run: &str) -> Result<String, NameError> {
        check_name("run id", run)?;
        Ok(format!("{ROOT}/{}/macro/{run}/status", self.ns))
    }

    /// `erosion/<ns>/macro/<run>/impacts`: impact stream of one run.
    pub fn impacts(&self, run: &str) -> Result<String, NameError> {
        check_name("run id", run)?;
        Ok(format!("{ROOT}/{}/macro/{run}/impacts", self.ns))
    }

    /// `erosion/<ns>/**`: every topic of the namespace.
    pub fn all(&self) -> String {
        format!("{ROOT}/{}/**", self.ns)
    }
}

/// The message kind a topic carries, from its last chunks; `None` for a foreign topic.
pub fn kind_of(topic: &str) -> Option<MessageKind> {
    let c: Vec<&str> = topic.split('/').collect();
    match c.as_slice() {
        [ROOT, _, "micro", _, "request"] => Some(MessageKind::ClosureRequest),
        [ROOT, _, "micro", _, "status"] => Some(MessageKind::NodeStatus),
        [ROOT, _, "closure", "response"] => Some(MessageKind::ClosureResponse),
        [ROOT, _, "macro", _, "status"] => Some(MessageKind::RunStatus),
        [ROOT, _, "macro", _, "impacts"] => Some(MessageKind::ImpactBatch),
        _ => None,
    }
}

/// Key-expression matching as zenoh does it: `*` matches one chunk, `**` any number
/// (including none); chunks are separated by `/`.
pub fn matches(pattern: &str, topic: &str) -> bool {
    let p: Vec<&str> = pattern.split('/').collect();
    let t: Vec<&str> = topic.split('/').collect();
    match_chunks(&p, &t)
}

fn match_chunks(p: &[&str], t: &[&str]) -> bool {
    match (p.first(), t.first()) {
        (None, None) => true,
        (Some(&"**"), _) => match_chunks(&p[1..], t) || (!t.is_empty() && match_chunks(p, &t[1..])),
        (Some(pc), Some(tc)) => (*pc == "*" || pc == tc) && match_chunks(&p[1..], &t[1..]),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_are_exactly_the_design_key_space() {
        let t = Topics::new("lab").unwrap();
        assert_eq!(t.request("n1").unwrap(), "erosion/lab/micro/n1/request");
        assert_eq!(t.status("n1").unwrap(), "erosion/lab/micro/n1/status");
        assert_eq!(t.response(), "erosion/lab/closure/response");
        assert_eq!(t.run_status("r").unwrap(), "erosion/lab/macro/r/status");
        assert_eq!(t.impacts("r").unwrap(), "erosion/lab/macro/r/impacts");
        assert_eq!(kind_of(&t.response()), Some(MessageKind::ClosureResponse));
        assert_eq!(
            kind_of(&t.request("x").unwrap()),
            Some(MessageKind::ClosureRequest)
        );
        assert_eq!(kind_of("erosion/lab/other"), None);
        // Presence tokens are not topics: no message kind, so recorders ignore them.
        assert_eq!(t.alive("n1").unwrap(), "erosion/lab/micro/n1/alive");
        assert_eq!(
            t.dispatcher_alive("r").unwrap(),
            "erosion/lab/macro/r/alive"
        );
        assert!(matches(
            &t.all_dispatchers_alive(),
            "erosion/lab/macro/r/alive"
        ));
        assert_eq!(kind_of(&t.dispatcher_alive("r").unwrap()), None);
    }

    #[test]
    fn bad_names_are_refused() {
        assert!(Topics::new("").is_err());
        assert!(Topics::new("a/b").is_err());
        assert!(Topics::new("*").is_err());
        assert!(Topics::new("ok-1.x_2").is_ok());
    }

    #[test]
    fn wildcards_match_like_zenoh() {
        assert!(matches("erosion/a/**", "erosion/a/micro/n/status"));
        assert!(matches(
            "erosion/a/micro/*/status",
            "erosion/a/micro/n/status"
        ));
        assert!(!matches(
            "erosion/a/micro/*/status",
            "erosion/a/micro/n/request"
        ));
        assert!(!matches("erosion/a/**", "erosion/b/closure/response"));
        assert!(matches("**", "x/y"));
        assert!(matches("erosion/**/response", "erosion/a/closure/response"));
    }
}
