//! Is this process in a private network namespace where DDS traffic cannot leave the machine?
//!
//! DDS discovery multicasts and unicasts to every interface it is allowed to use. Tests that
//! open participants run only when the process sees no interface but `lo` (as under
//! `unshare -n bash -c 'ip link set lo up; cargo test'`, which `.ci/test` does) and `lo`
//! carries traffic. Otherwise they print why they skip instead of failing or hanging.
//!
//! What flows in: `/proc/self/net/dev` (per network namespace, unlike `/sys/class/net`, which
//! shows the namespace sysfs was mounted in) and a UDP datagram sent to ourselves on 127.0.0.1.
//! What flows out: `Ok(())` or the reason DDS must not (or cannot) run here.

use std::net::{Ipv4Addr, UdpSocket};
use std::time::Duration;

/// The interface names in `/proc/self/net/dev` (the current network namespace).
pub fn interfaces() -> std::io::Result<Vec<String>> {
    let text = std::fs::read_to_string("/proc/self/net/dev")?;
    Ok(parse_net_dev(&text))
}

/// Interface names from the text of `/proc/net/dev` (two header lines, then `name: counters`).
pub fn parse_net_dev(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| l.split_once(':'))
        .map(|(name, _)| name.trim().to_string())
        .filter(|n| !n.is_empty() && !n.contains('|'))
        .collect()
}

/// Why DDS must not (or cannot) run in this process's network namespace.
#[derive(Debug, thiserror::Error)]
pub enum NetnsError {
    /// `/proc/self/net/dev` could not be read.
    #[error("cannot read /proc/self/net/dev: {0}")]
    Unreadable(#[source] std::io::Error),
    /// Interfaces besides `lo`: DDS traffic could leave the machine.
    #[error(
        "not in a private network namespace (interfaces besides lo: {}); run inside \
         `unshare -n bash -c 'ip link set lo up; cargo test ...'`",
        others.join(", ")
    )]
    NotPrivate {
        /// The other interfaces.
        others: Vec<String>,
    },
    /// No `lo` at all.
    #[error("no loopback interface in this network namespace")]
    NoLoopback,
    /// `lo` is there but down (or filtered).
    #[error("loopback does not carry UDP ({0}); run `ip link set lo up` in the namespace")]
    LoopbackDown(#[source] std::io::Error),
}

/// `Ok(())` if this process is in a network namespace whose only interface is a working `lo`;
/// otherwise the reason, phrased for a test's skip message.
pub fn check_private_loopback_netns() -> Result<(), NetnsError> {
    let ifaces = interfaces().map_err(NetnsError::Unreadable)?;
    let others: Vec<String> = ifaces
        .iter()
        .filter(|n| n.as_str() != "lo")
        .cloned()
        .collect();
    if !others.is_empty() {
        return Err(NetnsError::NotPrivate { others });
    }
    if !ifaces.iter().any(|n| n == "lo") {
        return Err(NetnsError::NoLoopback);
    }
    loopback_carries_udp().map_err(NetnsError::LoopbackDown)
}

/// Sends one datagram to ourselves on 127.0.0.1 and waits up to 1 s for it.
fn loopback_carries_udp() -> std::io::Result<()> {
    let sock = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0))?;
    sock.set_read_timeout(Some(Duration::from_secs(1)))?;
    let addr = sock.local_addr()?;
    sock.send_to(b"brule-lo-check", addr)?;
    let mut buf = [0u8; 32];
    let (n, from) = sock.recv_from(&mut buf)?;
    if from == addr && buf.get(..n) == Some(b"brule-lo-check".as_slice()) {
        Ok(())
    } else {
        Err(std::io::Error::other("unexpected datagram on loopback"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn net_dev_names_are_parsed() {
        let text = "Inter-|   Receive                            |  Transmit\n \
                    face |bytes    packets errs drop fifo frame|bytes\n    \
                    lo:    3193      29    0    0\n  eth0: 277378461    7269    0\n";
        assert_eq!(
            parse_net_dev(text),
            vec!["lo".to_string(), "eth0".to_string()]
        );
    }

    #[test]
    fn verdict_agrees_with_the_interface_list() {
        let ifaces = interfaces().unwrap();
        let verdict = check_private_loopback_netns();
        if ifaces.iter().any(|n| n != "lo") {
            let why = verdict.unwrap_err();
            assert!(matches!(why, NetnsError::NotPrivate { .. }), "{why}");
            assert!(
                why.to_string()
                    .contains("not in a private network namespace")
            );
        } else if verdict.is_ok() {
            assert_eq!(ifaces, vec!["lo".to_string()]);
        }
    }
}
