//! Can DDS discovery multicast on the configured interfaces? Start-up time hangs on it.
//!
//! Measured (2026-12-15, tests/ros_interop.rs, Cyclone DDS from PyPI as the peer, inside
//! `unshare -n`): RustDDS creates a multicast sender only on interfaces with the `MULTICAST`
//! flag, and Linux's `lo` has none by default. On such a host our participant announces itself
//! (SPDP) only by unicast, to the standard ports of participant indices 0, 1, 2, ... Cyclone by
//! default takes an ephemeral unicast port (`ParticipantIndex` none), so it never hears us;
//! we find it only when it re-announces on its own, and a peer started before `brule run` then
//! delivered its first data 3.5-5.5 s after our start (9 s after its own). With `lo` multicast
//! on (`ip link set lo multicast on`), or a peer on a well-known port (Cyclone
//! `<Discovery><ParticipantIndex>auto</ParticipantIndex></Discovery>`), the first data came
//! after 0.17-0.2 s, the same as Cyclone to Cyclone (0.18-0.25 s).
//!
//! [`multicast_interfaces`] says which configured addresses sit on a multicast-capable
//! interface; [`crate::ros::RosNode::new`] warns, with the remedy, when none does.
//!
//! What flows in: the configured addresses and the OS interface list. What flows out: the
//! names of the usable interfaces, or the warning text.

use std::net::Ipv4Addr;

/// One configured address and what the OS says about its interface.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NetworkCheck {
    /// The configured address.
    pub address: Ipv4Addr,
    /// The interface holding it (`None`: no interface has this address).
    pub interface: Option<String>,
    /// Whether that interface has the `MULTICAST` flag (and is up).
    pub multicast: bool,
}

/// Checks every configured address against the OS interface list.
pub fn multicast_interfaces(networks: &[Ipv4Addr]) -> Vec<NetworkCheck> {
    let ifaces = netdev::get_interfaces();
    networks
        .iter()
        .map(|&address| {
            let iface = ifaces
                .iter()
                .find(|i| i.ipv4.iter().any(|n| n.addr() == address));
            NetworkCheck {
                address,
                interface: iface.map(|i| i.name.clone()),
                multicast: iface.is_some_and(|i| i.is_multicast() && i.is_up()),
            }
        })
        .collect()
}

/// The warning for a set of checks, or `None` when some configured interface can multicast.
pub fn multicast_warning(checks: &[NetworkCheck]) -> Option<String> {
    if checks.iter().any(|c| c.multicast) {
        return None;
    }
    let list: Vec<String> = checks
        .iter()
        .map(|c| match &c.interface {
            Some(i) => format!("{} on {i}", c.address),
            None => format!("{} (no such interface)", c.address),
        })
        .collect();
    Some(format!(
        "DDS discovery cannot multicast: no configured interface ({}) has the MULTICAST flag, \
         so peers on non-standard ports (Cyclone DDS by default) are found only when they \
         re-announce, seconds later. On this host run `sudo ip link set lo multicast on` (or \
         give the peers fixed participant indices, Cyclone: \
         <Discovery><ParticipantIndex>auto</ParticipantIndex></Discovery>)",
        list.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_warning_names_the_interfaces_and_the_remedy() {
        let lo = NetworkCheck {
            address: Ipv4Addr::LOCALHOST,
            interface: Some("lo".into()),
            multicast: false,
        };
        let w = multicast_warning(std::slice::from_ref(&lo)).unwrap();
        assert!(
            w.contains("127.0.0.1 on lo") && w.contains("ip link set lo multicast on"),
            "{w}"
        );
        let eth = NetworkCheck {
            address: Ipv4Addr::new(192, 168, 1, 5),
            interface: Some("eth0".into()),
            multicast: true,
        };
        assert_eq!(multicast_warning(&[lo, eth]), None);
        let none = NetworkCheck {
            address: Ipv4Addr::new(10, 9, 9, 9),
            interface: None,
            multicast: false,
        };
        assert!(
            multicast_warning(&[none])
                .unwrap()
                .contains("no such interface")
        );
    }

    #[test]
    fn loopback_is_found_by_its_address() {
        let c = multicast_interfaces(&[Ipv4Addr::LOCALHOST]);
        assert_eq!(c.len(), 1);
        assert!(c[0].interface.is_some(), "{c:?}");
    }
}
