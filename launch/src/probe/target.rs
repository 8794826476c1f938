//! What a probe is asked to attach to, before it attaches: a topic the instance can have, and who
//! publishes it, so that a probe never waits in silence. No IPC here.

/// Why `predator probe` refuses to start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ProbeError {
    /// The topic is neither one of predator's topics nor a service the instance has.
    #[error(
        "`{topic}` is neither a predator topic nor a service of instance `{instance}` \
         (its services: {}; predator's topics: {})",
        list_or_none(services),
        known.join(", ")
    )]
    UnknownTopic {
        /// The topic asked for.
        topic: String,
        /// The instance.
        instance: String,
        /// The instance's services (topics), now.
        services: Vec<String>,
        /// predator's topics ([`predator_messages::topic::ALL`]).
        known: Vec<&'static str>,
    },
    /// The instance has no services at all.
    #[error(
        "instance `{instance}` has no services: {}",
        if *running { "its launcher runs, but no stage has opened a service yet" }
        else { "it is not running (start it with `predator launch CONFIG --name NAME`)" }
    )]
    NoServices {
        /// The instance.
        instance: String,
        /// Whether its launcher runs.
        running: bool,
    },
}

fn list_or_none(items: &[String]) -> String {
    if items.is_empty() {
        "none".to_string()
    } else {
        items.join(", ")
    }
}

/// Checks that `topic` is worth waiting for: a predator topic, or a service the instance has
/// now (an external stage's own). `services` are the instance's topics.
pub fn check_topic(topic: &str, instance: &str, services: &[String]) -> Result<(), ProbeError> {
    if predator_messages::topic::info(topic).is_some() || services.iter().any(|s| s == topic) {
        return Ok(());
    }
    Err(ProbeError::UnknownTopic {
        topic: topic.to_string(),
        instance: instance.to_string(),
        services: services.to_vec(),
        known: predator_messages::topic::ALL
            .iter()
            .map(|t| t.name)
            .collect(),
    })
}

/// What the probe is waiting for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Silence {
    /// The instance's launcher does not run.
    NotRunning,
    /// The service does not exist yet.
    NoService,
    /// The service exists, but nothing publishes on it yet.
    NoPublisher,
}

/// A node of the instance that publishes the topic: its name and stage.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Publisher {
    /// Node name in the launch config.
    pub node: String,
    /// Its stage.
    pub stage: String,
}

/// The line the probe prints once on stderr while it waits: which topic, which instance, why,
/// and who publishes it. `nodes` are the instance's nodes that publish the topic (from its
/// running launch config; `None` when that is not known); `stages` the built-in stages that
/// publish it.
pub fn waiting_note(
    topic: &str,
    instance: &str,
    why: Silence,
    nodes: Option<&[Publisher]>,
    stages: &[&str],
) -> String {
    let why = match why {
        Silence::NotRunning => "the instance is not running",
        Silence::NoService => "no stage has opened it yet",
        Silence::NoPublisher => "nothing publishes on it yet",
    };
    let whom = if topic == predator_messages::topic::NODE_STATS.name {
        "every node publishes it".to_string()
    } else if stages.is_empty() {
        "no built-in stage publishes it".to_string()
    } else {
        match nodes {
            Some([]) => format!(
                "published by the {} stage, which the instance does not run",
                stages.join(" or ")
            ),
            Some(nodes) => {
                let list: Vec<String> = nodes
                    .iter()
                    .map(|p| format!("node `{}` ({} stage)", p.node, p.stage))
                    .collect();
                format!("published by {}", list.join(", "))
            }
            None => format!("published by the {} stage", stages.join(" or ")),
        }
    };
    format!("probe: waiting for `{topic}` of instance `{instance}`: {why}; {whom}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_topic_is_refused_listing_the_instances_services() {
        let services = vec!["dvs/events".to_string(), "my/custom".to_string()];
        let e = check_topic("bogus/topic", "sim", &services).unwrap_err();
        let text = e.to_string();
        for part in [
            "`bogus/topic`",
            "`sim`",
            "dvs/events, my/custom",
            "cnn/output",
        ] {
            assert!(text.contains(part), "no {part} in {text}");
        }
        // A known topic, or an external stage's own service, is worth waiting for.
        check_topic("cnn/output", "sim", &services).unwrap();
        check_topic("my/custom", "sim", &services).unwrap();
        let e = check_topic("x", "sim", &[]).unwrap_err();
        assert!(e.to_string().contains("its services: none"), "{e}");
    }

    #[test]
    fn the_waiting_note_says_what_and_for_whom() {
        let nodes = [Publisher {
            node: "cam".into(),
            stage: "sensor".into(),
        }];
        let note = waiting_note(
            "aps/frames",
            "sim",
            Silence::NoPublisher,
            Some(&nodes),
            &["sensor"],
        );
        assert_eq!(
            note,
            "probe: waiting for `aps/frames` of instance `sim`: nothing publishes on it yet; \
             published by node `cam` (sensor stage)"
        );
        let note = waiting_note(
            "cnn/output",
            "x",
            Silence::NotRunning,
            None,
            &["inferencer", "oracle"],
        );
        assert!(note.contains("not running"), "{note}");
        assert!(note.ends_with("the inferencer or oracle stage"), "{note}");
        let note = waiting_note(
            "cnn/output",
            "x",
            Silence::NoService,
            Some(&[]),
            &["oracle"],
        );
        assert!(
            note.ends_with("oracle stage, which the instance does not run"),
            "{note}"
        );
        let note = waiting_note("runtime/stats", "x", Silence::NoService, None, &[]);
        assert!(note.contains("every node"), "{note}");
    }

    #[test]
    fn no_services_says_whether_the_instance_runs() {
        let stopped = ProbeError::NoServices {
            instance: "gone".into(),
            running: false,
        };
        assert!(stopped.to_string().contains("not running"), "{stopped}");
        let idle = ProbeError::NoServices {
            instance: "idle".into(),
            running: true,
        };
        assert!(idle.to_string().contains("launcher runs"), "{idle}");
    }
}
