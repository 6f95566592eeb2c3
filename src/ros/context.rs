//! One ROS 2 node on its own DDS participant, restricted to the configured interfaces
//! (127.0.0.1 by default), on the domain from the config or `ROS_DOMAIN_ID`.
//!
//! One participant per node is deliberate: on a host whose only interface is `lo`, two
//! ros2-client nodes sharing one participant never see each other's data (measured; the
//! loopback locators are stripped for the participant's own readers).
//!
//! What flows in: a validated [`RosConfig`]. What flows out: [`RosNode`], which creates typed
//! publishers and subscriptions by topic name and ROS type name.

use std::net::IpAddr;

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::ros2::QosProfile;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Subscription,
};
use serde::Serialize;

use super::RosError;
use super::config::RosConfig;

/// Parses a ROS type name, `pkg/msg/Type` or `pkg/Type`, into ros2-client's form.
pub fn message_type_name(ros_type: &str) -> Result<MessageTypeName, RosError> {
    let parts: Vec<&str> = ros_type.split('/').collect();
    let (pkg, name) = match parts.as_slice() {
        [pkg, "msg", name] | [pkg, name] => (*pkg, *name),
        _ => {
            return Err(RosError::Name {
                name: ros_type.to_string(),
                message: "a message type is `package/msg/Type` or `package/Type`".to_string(),
            });
        }
    };
    if pkg.is_empty() || name.is_empty() {
        return Err(RosError::Name {
            name: ros_type.to_string(),
            message: "empty package or type name".to_string(),
        });
    }
    Ok(MessageTypeName::new(pkg, name))
}

/// Parses a topic name (absolute `/a/b` or relative `a/b`, resolved in the node's namespace).
pub fn topic_name(topic: &str) -> Result<Name, RosError> {
    let err = |e: String| RosError::Name {
        name: topic.to_string(),
        message: e,
    };
    match topic.strip_prefix('/') {
        Some(rest) => match rest.rsplit_once('/') {
            Some((ns, base)) => Name::new(&format!("/{ns}"), base),
            None => Name::new("/", rest),
        },
        None => match topic.rsplit_once('/') {
            Some((ns, base)) => Name::new(ns, base),
            None => Name::new("", topic),
        },
    }
    .map_err(|e| err(format!("{e:?}")))
}

/// A ROS 2 node with its own DDS participant and its spinner task.
pub struct RosNode {
    node: Node,
    domain_id: u16,
    /// The spinner task; it ends by itself when `node` is dropped (ros2-client's `Node`
    /// signals it), so it is neither aborted nor awaited here.
    _spinner: tokio::task::JoinHandle<()>,
}

impl RosNode {
    /// Creates the participant (only `config.networks`, same-host loopback discovery on) and
    /// the node (no rosout, no parameter services), and spawns its spinner on the current
    /// tokio runtime. Fails outside a runtime.
    pub fn new(config: &RosConfig) -> Result<Self, RosError> {
        let domain_id = config.resolve_domain_id()?;
        let handle = tokio::runtime::Handle::try_current().map_err(|_| RosError::NoRuntime)?;
        if let Some(w) = super::discovery::multicast_warning(
            &super::discovery::multicast_interfaces(&config.networks),
        ) {
            tracing::warn!("{w}");
        }
        let networks: Vec<IpAddr> = config.networks.iter().copied().map(IpAddr::V4).collect();
        let participant = DomainParticipantBuilder::new(domain_id)
            .with_only_networks(networks)
            .same_host_loopback(true)
            .build()
            .map_err(|e| RosError::Create {
                what: format!("DDS participant on domain {domain_id}"),
                message: e.to_string(),
            })?;
        let context =
            Context::from_domain_participant(participant).map_err(|e| RosError::Create {
                what: "ROS 2 context".to_string(),
                message: e.to_string(),
            })?;
        let node_name =
            NodeName::new(&config.namespace, &config.node_name).map_err(|e| RosError::Name {
                name: format!("{}/{}", config.namespace, config.node_name),
                message: format!("{e:?}"),
            })?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| RosError::Create {
                what: format!("node {}", config.node_name),
                message: format!("{e:?}"),
            })?;
        let spinner = node.spinner().map_err(|e| RosError::Create {
            what: "node spinner".to_string(),
            message: e.to_string(),
        })?;
        let task = handle.spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::warn!("ROS 2 spinner stopped: {e}");
            }
        });
        Ok(Self {
            node,
            domain_id,
            _spinner: task,
        })
    }

    /// The DDS domain this node lives on.
    pub fn domain_id(&self) -> u16 {
        self.domain_id
    }

    /// The underlying ros2-client node (graph queries, counts).
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// The underlying node, to create service clients and servers ([`super::services`]).
    pub(crate) fn node_mut(&mut self) -> &mut Node {
        &mut self.node
    }

    /// A publisher of `M` (CDR via serde) on `topic` with ROS type `ros_type`
    /// (`pkg/msg/Type`).
    pub fn publisher<M: Serialize>(
        &mut self,
        topic: &str,
        ros_type: &str,
        qos: &QosProfile,
    ) -> Result<Publisher<M>, RosError> {
        let t = self.topic(topic, ros_type, qos)?;
        self.node
            .create_publisher(&t, Some(qos.clone()))
            .map_err(|e| RosError::Create {
                what: format!("publisher on {topic}"),
                message: e.to_string(),
            })
    }

    /// A subscription to `M` on `topic` with ROS type `ros_type`.
    pub fn subscription<M: 'static>(
        &mut self,
        topic: &str,
        ros_type: &str,
        qos: &QosProfile,
    ) -> Result<Subscription<M>, RosError> {
        let t = self.topic(topic, ros_type, qos)?;
        self.node
            .create_subscription(&t, Some(qos.clone()))
            .map_err(|e| RosError::Create {
                what: format!("subscription to {topic}"),
                message: e.to_string(),
            })
    }

    fn topic(
        &self,
        topic: &str,
        ros_type: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
        let name = topic_name(topic)?;
        let ty = message_type_name(ros_type)?;
        self.node
            .create_topic(&name, ty, qos)
            .map_err(|e| RosError::Create {
                what: format!("topic {topic} ({ros_type})"),
                message: e.to_string(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_parse() {
        let t = message_type_name("nav_msgs/msg/Odometry").unwrap();
        assert_eq!(t.dds_msg_type(), "nav_msgs::msg::dds_::Odometry_");
        let t = message_type_name("tf2_msgs/TFMessage").unwrap();
        assert_eq!(t.dds_msg_type(), "tf2_msgs::msg::dds_::TFMessage_");
        assert!(message_type_name("Odometry").is_err());
        assert!(message_type_name("a/b/c/d").is_err());
        assert!(message_type_name("/Odometry").is_err());
    }

    #[test]
    fn topic_names_map_to_dds_names() {
        let node = NodeName::new("/", "brule").unwrap();
        let cases = [
            ("/odom", "rt/odom"),
            ("/cam0/image_raw", "rt/cam0/image_raw"),
            ("/a/b/c", "rt/a/b/c"),
        ];
        for (topic, dds) in cases {
            assert_eq!(topic_name(topic).unwrap().to_dds_name("rt", &node, ""), dds);
        }
        assert!(topic_name("/bad topic").is_err());
    }
}

#[cfg(test)]
mod dds_tests {
    use super::*;
    use futures::StreamExt;
    use std::time::Duration;

    #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Chatter {
        data: String,
    }

    /// Two nodes (two participants) in one process find each other over 127.0.0.1 only.
    #[test]
    fn two_nodes_talk_over_loopback() {
        if !super::super::peers::in_private_netns("two_nodes_talk_over_loopback") {
            return;
        }
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let cfg = RosConfig {
                domain_id: Some(201),
                ..RosConfig::default()
            };
            let qos = QosProfile::publisher_default();
            let mut talker = RosNode::new(&RosConfig {
                node_name: "talker".into(),
                ..cfg.clone()
            })
            .unwrap();
            let mut listener = RosNode::new(&cfg).unwrap();
            assert_eq!(listener.domain_id(), 201);
            let publisher: Publisher<Chatter> = talker
                .publisher("/chatter", "std_msgs/msg/String", &qos)
                .unwrap();
            let sub: Subscription<Chatter> = listener
                .subscription("/chatter", "std_msgs/msg/String", &qos)
                .unwrap();
            let send = async {
                for i in 0..100 {
                    let _ = publisher
                        .async_publish(Chatter {
                            data: format!("hello {i}"),
                        })
                        .await;
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
            };
            let recv = async {
                let stream = sub.async_stream();
                futures::pin_mut!(stream);
                let mut got = Vec::new();
                while got.len() < 5 {
                    match stream.next().await {
                        Some(Ok((m, _))) => got.push(m.data),
                        Some(Err(e)) => panic!("read error {e:?}"),
                        None => break,
                    }
                }
                got
            };
            let got = tokio::time::timeout(Duration::from_secs(10), async {
                tokio::select! { g = recv => g, _ = send => Vec::new() }
            })
            .await
            .expect("no message within 10 s");
            assert_eq!(got.len(), 5, "{got:?}");
            let first: usize = got[0].trim_start_matches("hello ").parse().unwrap();
            for (k, m) in got.iter().enumerate() {
                assert_eq!(m, &format!("hello {}", first + k));
            }
        });
    }
}
