//! The DDS domain: `ROS_DOMAIN_ID`, `ROS_STATIC_PEERS` and a ros2-client `Context`.
//!
//! `ros2_client::Context::new()` always joins domain 0 and reads no environment, so
//! both nodes honour `ROS_DOMAIN_ID` through here, and `ROS_STATIC_PEERS` (Jazzy:
//! hosts to discover by unicast, for networks without multicast).

use std::net::{IpAddr, ToSocketAddrs};

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder};
use ros2_client::Context;
use thiserror::Error;

/// Largest domain id DDS can map to UDP ports (RTPS 2.x port formula
/// `7400 + 250·id + …` stays below 65 536). ROS 2 recommends 0–101 on Linux.
pub const MAX_DOMAIN_ID: u16 = 232;

/// The environment variable ROS 2 reads the domain id from.
pub const DOMAIN_ID_VAR: &str = "ROS_DOMAIN_ID";

/// A `ROS_DOMAIN_ID` that is not a domain id.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DomainIdError {
    /// Not a decimal number.
    #[error(
        "ROS_DOMAIN_ID={value:?} is not a number: set it to an integer 0..=232 (or unset it for 0)"
    )]
    NotANumber {
        /// The variable's value.
        value: String,
    },
    /// A number above [`MAX_DOMAIN_ID`].
    #[error("ROS_DOMAIN_ID={value} is out of range: DDS domain ids are 0..=232")]
    OutOfRange {
        /// The number given.
        value: u64,
    },
    /// Not valid Unicode.
    #[error("ROS_DOMAIN_ID is not valid Unicode: set it to an integer 0..=232")]
    NotUnicode,
}

/// Parses a domain id as ROS 2 does: surrounding whitespace is ignored, the empty
/// string means 0 (as if unset).
pub fn parse_domain_id(value: &str) -> Result<u16, DomainIdError> {
    let trimmed = value.trim();
    if trimmed.is_empty() {
        return Ok(0);
    }
    if !trimmed.bytes().all(|b| b.is_ascii_digit()) {
        return Err(DomainIdError::NotANumber {
            value: value.to_string(),
        });
    }
    match trimmed.parse::<u64>() {
        Ok(id) if id <= MAX_DOMAIN_ID as u64 => Ok(id as u16),
        Ok(id) => Err(DomainIdError::OutOfRange { value: id }),
        // All digits but too long for u64.
        Err(_) => Err(DomainIdError::OutOfRange { value: u64::MAX }),
    }
}

/// The domain id from `ROS_DOMAIN_ID`; 0 when it is unset or empty.
pub fn domain_id_from_env() -> Result<u16, DomainIdError> {
    match std::env::var(DOMAIN_ID_VAR) {
        Ok(value) => parse_domain_id(&value),
        Err(std::env::VarError::NotPresent) => Ok(0),
        Err(std::env::VarError::NotUnicode(_)) => Err(DomainIdError::NotUnicode),
    }
}

/// A ros2-client `Context` (one DDS participant) on `domain_id`, whose readers
/// and writers announce their ROS 2 type hash as Jazzy's do
/// ([`crate::type_hash`]): the participant is made here, told the hashes, then
/// given to ros2-client (`ContextOptions` without security makes the same one).
///
/// The participant also announces itself by unicast to the hosts of
/// `ROS_STATIC_PEERS` ([`static_peers_from_env`]; a malformed value is an error
/// naming the entry).
pub fn context_for_domain(domain_id: u16) -> ros2_client::CreateResult<Context> {
    context_for_participant(participant_builder(domain_id)?.build()?)
}

/// A participant builder on `domain_id` with what the environment asks of every
/// participant: the unicast discovery of `ROS_STATIC_PEERS`
/// ([`static_peers_from_env`]; a malformed value is an error naming the entry).
pub fn participant_builder(domain_id: u16) -> ros2_client::CreateResult<DomainParticipantBuilder> {
    let peers = static_peers_from_env().map_err(|e| ros2_client::CreateError::BadParameter {
        reason: e.to_string(),
    })?;
    Ok(DomainParticipantBuilder::new(domain_id).static_peers(peers))
}

/// A ros2-client `Context` on a participant made elsewhere (e.g. with DDS
/// Security), its endpoints announcing their type hashes as in
/// [`context_for_domain`].
pub fn context_for_participant(
    participant: DomainParticipant,
) -> ros2_client::CreateResult<Context> {
    crate::type_hash::announce_type_hashes(&participant).map_err(|e| {
        ros2_client::CreateError::Internal {
            reason: e.to_string(),
        }
    })?;
    Context::from_domain_participant(participant)
}

/// The environment variable of the hosts to discover by unicast (ROS 2 Jazzy).
pub const STATIC_PEERS_VAR: &str = "ROS_STATIC_PEERS";

/// A `ROS_STATIC_PEERS` entry that names no host.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum StaticPeersError {
    /// An entry is neither an IP address nor a host name that resolves.
    #[error(
        "ROS_STATIC_PEERS entry {entry:?} is neither an IP address nor a host name that \
         resolves: write addresses or names separated by ';' (e.g. \"10.0.0.2;robot.local\")"
    )]
    Unresolved {
        /// The entry, as written.
        entry: String,
    },
    /// The variable is not valid Unicode.
    #[error("ROS_STATIC_PEERS is not valid Unicode")]
    NotUnicode,
}

/// Parses `ROS_STATIC_PEERS` as ROS 2 does: entries separated by `;`, surrounding
/// whitespace and empty entries ignored; each an IP address or a host name,
/// resolved by `resolve` (IPv4 first).
pub fn parse_static_peers(
    value: &str,
    resolve: impl Fn(&str) -> Vec<IpAddr>,
) -> Result<Vec<IpAddr>, StaticPeersError> {
    let mut peers = Vec::new();
    for entry in value.split(';').map(str::trim).filter(|e| !e.is_empty()) {
        let ip = match entry.parse::<IpAddr>() {
            Ok(ip) => ip,
            Err(_) => {
                let found = resolve(entry);
                found
                    .iter()
                    .find(|ip| ip.is_ipv4())
                    .or(found.first())
                    .copied()
                    .ok_or_else(|| StaticPeersError::Unresolved {
                        entry: entry.to_string(),
                    })?
            }
        };
        if !peers.contains(&ip) {
            peers.push(ip);
        }
    }
    Ok(peers)
}

/// The hosts of `ROS_STATIC_PEERS` (none when unset), names resolved by the system.
pub fn static_peers_from_env() -> Result<Vec<IpAddr>, StaticPeersError> {
    match std::env::var(STATIC_PEERS_VAR) {
        Ok(value) => parse_static_peers(&value, |host| {
            (host, 0)
                .to_socket_addrs()
                .map(|addrs| addrs.map(|a| a.ip()).collect())
                .unwrap_or_default()
        }),
        Err(std::env::VarError::NotPresent) => Ok(Vec::new()),
        Err(std::env::VarError::NotUnicode(_)) => Err(StaticPeersError::NotUnicode),
    }
}

/// Why [`context_from_env`] failed.
#[derive(Debug, Error)]
pub enum ContextError {
    /// `ROS_DOMAIN_ID` is malformed.
    #[error(transparent)]
    DomainId(#[from] DomainIdError),
    /// The DDS participant could not be created.
    #[error("cannot create the DDS participant on domain {domain_id}: {source}")]
    Create {
        /// The domain asked for.
        domain_id: u16,
        /// The error of `ros2-client`.
        source: ros2_client::CreateError,
    },
}

/// A `Context` on the domain `ROS_DOMAIN_ID` names, and that domain id.
pub fn context_from_env() -> Result<(Context, u16), ContextError> {
    let domain_id = domain_id_from_env()?;
    let context = context_for_domain(domain_id)
        .map_err(|source| ContextError::Create { domain_id, source })?;
    Ok((context, domain_id))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn static_peers_parse_like_ros() {
        let none = |_: &str| Vec::new();
        assert_eq!(parse_static_peers("", none), Ok(vec![]));
        assert_eq!(parse_static_peers(" ; ;", none), Ok(vec![]));
        let ips: Vec<IpAddr> = vec!["10.77.0.2".parse().unwrap(), "fe80::1".parse().unwrap()];
        assert_eq!(
            parse_static_peers(" 10.77.0.2 ;fe80::1;10.77.0.2", none),
            Ok(ips)
        );
        // names resolve, IPv4 first
        let resolve = |h: &str| match h {
            "robot.local" => vec!["fe80::2".parse().unwrap(), "10.0.0.9".parse().unwrap()],
            _ => vec![],
        };
        assert_eq!(
            parse_static_peers("robot.local", resolve),
            Ok(vec!["10.0.0.9".parse::<IpAddr>().unwrap()])
        );
        let err = parse_static_peers("10.0.0.1;no-such-host", resolve).unwrap_err();
        assert_eq!(
            err,
            StaticPeersError::Unresolved {
                entry: "no-such-host".into()
            }
        );
        assert!(err.to_string().contains("\"no-such-host\""));
    }

    #[test]
    fn parses_like_ros() {
        assert_eq!(parse_domain_id(""), Ok(0));
        assert_eq!(parse_domain_id(" 7 "), Ok(7));
        assert_eq!(parse_domain_id("232"), Ok(232));
        assert_eq!(
            parse_domain_id("233"),
            Err(DomainIdError::OutOfRange { value: 233 })
        );
        assert_eq!(
            parse_domain_id("99999999999999999999999"),
            Err(DomainIdError::OutOfRange { value: u64::MAX })
        );
        for bad in ["-1", "seven", "7a", "0x10", "+3"] {
            assert_eq!(
                parse_domain_id(bad),
                Err(DomainIdError::NotANumber {
                    value: bad.to_string()
                }),
                "{bad}"
            );
        }
        let msg = parse_domain_id("x").unwrap_err().to_string();
        assert!(
            msg.contains("ROS_DOMAIN_ID") && msg.contains("0..=232"),
            "{msg}"
        );
    }
}
