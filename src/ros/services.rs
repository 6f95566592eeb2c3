//! A robot driver's one-shot actions as ROS 2 services (`std_srvs/srv/Trigger`): the calls
//! `brule run` makes to prepare a Spot (spot_ros2's `claim`, `power_on`, `stand`) and to hand
//! it back (`sit`, `release`), and the server side the hardware-in-the-loop simulator offers
//! in the driver's place.
//!
//! What flows in: service names (relative ones resolve in the node's namespace, as the
//! driver's do: `claim` under `/spot` is `/spot/claim`), the wire mapping of the peer's RMW
//! ([`ServiceWireMapping`]) and a timeout. What flows out: the driver's answer, or an error
//! that names the service and says whether it was missing, silent or refused.

use std::time::Duration;

use ros2_client::{Client, Server, ServiceTypeName};

use super::RosError;
use super::config::ServiceWireMapping;
use super::context::{RosNode, topic_name};
use crate::msgs::std_srvs::{TRIGGER_TYPE, TriggerRequest, TriggerResponse};

/// Why a service call did not succeed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServiceError {
    /// No server matched within the timeout (the driver is not running, on another domain
    /// or namespace, or speaks another RMW wire mapping).
    #[error(
        "service {service}: no server found within {waited_s} s (is the driver running, with \
         this namespace and ROS_DOMAIN_ID?)"
    )]
    NotAvailable {
        /// The service name as configured.
        service: String,
        /// How long we waited, s.
        waited_s: f64,
    },
    /// A server exists but sent no answer within the timeout.
    #[error("service {service}: no answer within {waited_s} s")]
    NoAnswer {
        /// The service name.
        service: String,
        /// How long we waited, s.
        waited_s: f64,
    },
    /// The driver answered `success: false`.
    #[error("service {service} refused: {message}")]
    Refused {
        /// The service name.
        service: String,
        /// The driver's message.
        message: String,
    },
    /// The request could not be sent or the answer not read.
    #[error("service {service}: {message}")]
    Transport {
        /// The service name.
        service: String,
        /// The middleware's message.
        message: String,
    },
}

/// QoS of both service topics: ROS 2's service default (reliable, volatile, keep last 10).
fn service_qos() -> ros2_client::ros2::QosProfile {
    use ros2_client::qos::{Durability, History, WhenFull};
    ros2_client::ros2::QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

fn trigger_type() -> ServiceTypeName {
    ServiceTypeName::new(TRIGGER_TYPE.0, TRIGGER_TYPE.1)
}

/// Creates one end (`what`: "client" or "server") of the Trigger service `service`: the name
/// resolved as a topic is (relative names in the node's namespace), the type, ROS's service
/// QoS both ways, and errors that name the end and the service.
fn trigger_endpoint<T, E: std::fmt::Display>(
    node: &mut RosNode,
    service: &str,
    mapping: ServiceWireMapping,
    what: &str,
    create: impl FnOnce(
        &mut ros2_client::Node,
        ros2_client::ServiceMapping,
        &ros2_client::Name,
        &ServiceTypeName,
        ros2_client::ros2::QosProfile,
        ros2_client::ros2::QosProfile,
    ) -> Result<T, E>,
) -> Result<T, RosError> {
    let name = topic_name(service)?;
    create(
        node.node_mut(),
        mapping.to_ros2_client(),
        &name,
        &trigger_type(),
        service_qos(),
        service_qos(),
    )
    .map_err(|e| RosError::Create {
        what: format!("{what} of service {service}"),
        message: e.to_string(),
    })
}

/// A client of one `std_srvs/srv/Trigger` service.
pub struct TriggerClient {
    service: String,
    client: Client<TriggerRequest, TriggerResponse>,
}

impl TriggerClient {
    /// A client of `service` on `node` with the peer's wire mapping.
    pub fn new(
        node: &mut RosNode,
        service: &str,
        mapping: ServiceWireMapping,
    ) -> Result<Self, RosError> {
        let client = trigger_endpoint(node, service, mapping, "client", |n, m, name, t, q, r| {
            n.create_client::<TriggerRequest, TriggerResponse>(m, name, t, q, r)
        })?;
        Ok(Self {
            service: service.to_string(),
            client,
        })
    }

    /// The service name as configured.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Waits for a server (within `timeout`), calls the service and waits for its answer
    /// (within `timeout` again). `Ok` carries the driver's message when it succeeded.
    pub async fn call(&self, node: &RosNode, timeout: Duration) -> Result<String, ServiceError> {
        let waited_s = timeout.as_secs_f64();
        tokio::time::timeout(timeout, self.client.wait_for_service(node.node()))
            .await
            .map_err(|_| ServiceError::NotAvailable {
                service: self.service.clone(),
                waited_s,
            })?;
        // A server that matched a moment ago may not have matched our request writer yet:
        // reliable delivery repairs it once it has, so the answer still comes.
        let answer = tokio::time::timeout(
            timeout,
            self.client.async_call_service(TriggerRequest::default()),
        )
        .await
        .map_err(|_| ServiceError::NoAnswer {
            service: self.service.clone(),
            waited_s,
        })?
        .map_err(|e| ServiceError::Transport {
            service: self.service.clone(),
            message: format!("{e:?}"),
        })?;
        if answer.success {
            Ok(answer.message)
        } else {
            Err(ServiceError::Refused {
                service: self.service.clone(),
                message: answer.message,
            })
        }
    }
}

/// The server of one `std_srvs/srv/Trigger` service.
pub struct TriggerServer {
    service: String,
    server: Server<TriggerRequest, TriggerResponse>,
}

impl TriggerServer {
    /// A server of `service` on `node` with the given wire mapping.
    pub fn new(
        node: &mut RosNode,
        service: &str,
        mapping: ServiceWireMapping,
    ) -> Result<Self, RosError> {
        let server = trigger_endpoint(node, service, mapping, "server", |n, m, name, t, q, r| {
            n.create_server::<TriggerRequest, TriggerResponse>(m, name, t, q, r)
        })?;
        Ok(Self {
            service: service.to_string(),
            server,
        })
    }

    /// Answers requests with `handle` until the node goes away.
    pub async fn serve(self, mut handle: impl FnMut() -> TriggerResponse) {
        loop {
            match self.server.async_receive_request().await {
                Ok((id, _req)) => {
                    let response = handle();
                    if let Err(e) = self.server.async_send_response(id, response).await {
                        tracing::warn!("service {}: cannot answer: {e:?}", self.service);
                    }
                }
                Err(e) => {
                    tracing::warn!("service {}: {e:?}", self.service);
                    return;
                }
            }
        }
    }
}
