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
//! Against Fast DDS (2026-12-24, `tests/fastdds_interop.rs`, the C++ spot_ros2 stand-in on
//! Debian's libfastrtps 2.9, started 3 s before our node, inside `unshare -n`, 5 runs per cell
//! on the shared 2-core VM), time from creating our node to its first odometry, median / max:
//!
//! | peer | `lo` MULTICAST | jazzy build | humble build |
//! |---|---|---|---|
//! | Fast DDS 2.9 (defaults, UDPv4 on 127.0.0.1) | off | 1.136 / 1.145 s | 1.142 / 1.146 s |
//! | Fast DDS 2.9 | on | 1.148 / 1.155 s | 1.131 / 1.156 s |
//! | Cyclone 11.0.1 (PyPI, `tests/interop/cyclone_peer.py`) | off | 5.708 / 5.755 s | 5.654 / 5.746 s |
//! | Cyclone 11.0.1 | on | 0.180 / 0.232 s | 0.182 / 0.210 s |
//! | Cyclone 11.0.1 with `ParticipantIndex auto` | off | 0.182 / 0.213 s | - |
//!
//! (`tests/interop/measure_discovery.sh` repeats the runs.)
//!
//! Fast DDS takes the well-known unicast discovery port of its participant index, so it hears
//! our unicast SPDP at once and needs no multicast. Its first odometry nevertheless came after
//! ~1.13 s in most runs (0.14-0.23 s in the others): the RustDDS debug log shows Fast DDS's SEDP
//! announcements of its writers arriving a fraction of a millisecond before RustDDS had set up
//! the proxies of Fast DDS's built-in writers (it processes the SPDP in its discovery thread),
//! so they were dropped and came again with Fast DDS's next SEDP heartbeat, about 1 s later.
//! Meanwhile Fast DDS had matched our reader after ~0.1 s. That is inside RustDDS / Fast DDS.
//!
//! What RustDDS 0.15.1 (through ros2-client 0.12) offers to speed this up without multicast:
//! `DomainParticipantBuilder::with_only_networks` and `same_host_loopback` (on: SPDP also goes
//! by unicast to `127.0.0.1` at the ports of participant indices 0-11, `SPDP_LOCALHOST_PEER_COUNT`)
//! and nothing else: no initial-peers list, no choice of participant index (the first free one
//! is taken), and a fixed 10 s SPDP period (`SPDP_PUBLISH_PERIOD`), with a one-shot quick
//! announcement to each newly discovered participant. A multicast sender is made only for an
//! interface with the MULTICAST flag. So a Cyclone peer on an ephemeral port cannot be told we
//! are here: we find it on its next periodic announcement and answer it at once, which made
//! 5.5-5.8 s. The 2-second goal on a default `lo` therefore holds against Fast DDS but not
//! against a default Cyclone; `.ci/test` keeps `ip link set lo multicast on`.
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
         so peers on non-standard ports (Cyclone DDS by default; Fast DDS uses the standard \
         ones) are found only when they re-announce, seconds later (5.7 s measured against \
         Cyclone). On this host run `sudo ip link set lo multicast on` (or \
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
