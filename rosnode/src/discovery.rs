//! Discovery settings as ROS 2 Jazzy reads them: `ROS_AUTOMATIC_DISCOVERY_RANGE`,
//! the deprecated `ROS_LOCALHOST_ONLY` and `ROS_STATIC_PEERS`, combined as `rcl`
//! does (`rcl/src/rcl/init.c`, `discovery_options.c`, `localhost.c` of rcl 9.2)
//! and applied to the DDS participant as `rmw_cyclonedds_cpp` applies them
//! (`check_create_domain` in its `rmw_node.cpp`).
//!
//! The rules, in `rcl`'s order:
//! 1. `ROS_LOCALHOST_ONLY` unset or empty: no say. A value starting with `1`:
//!    **enabled**, warned as deprecated, and then the range is `LOCALHOST` and
//!    `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_STATIC_PEERS` are ignored (a
//!    second warning says so; neither is read). Any other value: disabled, warned
//!    as deprecated, and the two are used.
//! 2. `ROS_AUTOMATIC_DISCOVERY_RANGE`: unset or empty is `SUBNET`; `OFF`,
//!    `LOCALHOST`, `SUBNET`, `SYSTEM_DEFAULT` exactly (case matters, as in
//!    `rcl`). Another value is an error naming the variable (`rcl` warns and
//!    assumes `LOCALHOST`; a typo in the setting that keeps a robot's traffic
//!    to itself should stop the node, not be guessed at).
//! 3. `ROS_STATIC_PEERS` (`;`-separated, see `msgs::context`) is read unless the
//!    range is `OFF`; with `OFF` a set value is ignored with a warning. An entry
//!    longer than 255 bytes is skipped with a warning (`rcl`'s limit).
//!
//! What each range does to the participant (`rmw_cyclonedds_cpp`):
//! - `SUBNET`: multicast discovery on every interface, plus unicast SPDP to the
//!   static peers.
//! - `LOCALHOST`: multicast off (here: on the loopback interface only), the
//!   participant listens on and announces `127.0.0.1` only, SPDP to this host's
//!   well-known ports and to the static peers. No packet leaves through another
//!   interface unless a static peer is elsewhere.
//! - `OFF`: no multicast, no peers, listeners on ephemeral ports: nobody
//!   discovers the node (`rmw_cyclonedds_cpp` gives the domain a tag of its own).
//! - `SYSTEM_DEFAULT`: the DDS implementation's defaults (RustDDS: as `SUBNET`);
//!   static peers ignored with a warning.

use std::net::IpAddr;

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use thiserror::Error;

/// The range variable.
pub const RANGE_VAR: &str = "ROS_AUTOMATIC_DISCOVERY_RANGE";
/// The deprecated localhost variable.
pub const LOCALHOST_ONLY_VAR: &str = "ROS_LOCALHOST_ONLY";
/// The static peers variable (read by `msgs::context::parse_static_peers`).
pub const STATIC_PEERS_VAR: &str = msgs::context::STATIC_PEERS_VAR;
/// `rcl`'s longest static peer (`RMW_DISCOVERY_OPTIONS_STATIC_PEERS_MAX_LENGTH`
/// 256, with the terminating NUL).
pub const MAX_PEER_LEN: usize = 255;

/// `ROS_AUTOMATIC_DISCOVERY_RANGE`'s values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    /// Discover on the local network (multicast), the default.
    Subnet,
    /// Discover only participants on this host; no traffic leaves it.
    Localhost,
    /// Discover nobody, be discovered by nobody.
    Off,
    /// The DDS implementation's own defaults.
    SystemDefault,
}

impl Range {
    /// The value as written in the variable.
    pub fn as_str(self) -> &'static str {
        match self {
            Range::Subnet => "SUBNET",
            Range::Localhost => "LOCALHOST",
            Range::Off => "OFF",
            Range::SystemDefault => "SYSTEM_DEFAULT",
        }
    }
}

/// The discovery settings of a process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Discovery {
    /// The range in effect.
    pub range: Range,
    /// The static peers in effect (none for `OFF` and `SYSTEM_DEFAULT`).
    pub static_peers: Vec<IpAddr>,
    /// Warnings to log, `rcl`'s and `rmw_cyclonedds_cpp`'s texts.
    pub warnings: Vec<String>,
}

/// A discovery variable that cannot be used; the message names it.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DiscoveryError {
    /// An unknown range.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE={value:?} is not one of SUBNET, LOCALHOST, OFF, \
         SYSTEM_DEFAULT (upper case, as rcl reads it; unset means SUBNET)"
    )]
    UnknownRange {
        /// The value, as given.
        value: String,
    },
    /// A variable that is not valid Unicode.
    #[error("{var} is not valid Unicode")]
    NotUnicode {
        /// The variable.
        var: &'static str,
    },
    /// A static peer that names no host.
    #[error(transparent)]
    StaticPeers(#[from] msgs::context::StaticPeersError),
}

/// A variable's value: `Ok(None)` when unset, an error when not Unicode.
pub type Lookup<'a> = &'a dyn Fn(&'static str) -> Result<Option<String>, DiscoveryError>;

impl Discovery {
    /// The settings from variables read by `get`, host names resolved by
    /// `resolve` (pure: the rules of the module's documentation).
    pub fn from_lookup(
        get: Lookup<'_>,
        resolve: impl Fn(&str) -> Vec<IpAddr>,
    ) -> Result<Self, DiscoveryError> {
        let mut warnings = Vec::new();
        let localhost_only = get(LOCALHOST_ONLY_VAR)?.filter(|v| !v.is_empty());
        if let Some(value) = &localhost_only {
            warnings.push(
                "ROS_LOCALHOST_ONLY is deprecated but still honored if it is enabled. Use \
                 ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS instead."
                    .to_string(),
            );
            if value.starts_with('1') {
                warnings.push(
                    "'localhost_only' is enabled, 'automatic_discovery_range' and \
                     'static_peers' will be ignored."
                        .to_string(),
                );
                return Ok(Self {
                    range: Range::Localhost,
                    static_peers: Vec::new(),
                    warnings,
                });
            }
            warnings.push(
                "'localhost_only' is disabled, 'automatic_discovery_range' and 'static_peers' \
                 will be used."
                    .to_string(),
            );
        }
        let range = match get(RANGE_VAR)?.as_deref() {
            None | Some("") | Some("SUBNET") => Range::Subnet,
            Some("LOCALHOST") => Range::Localhost,
            Some("OFF") => Range::Off,
            Some("SYSTEM_DEFAULT") => Range::SystemDefault,
            Some(other) => {
                return Err(DiscoveryError::UnknownRange {
                    value: other.to_string(),
                })
            }
        };
        let peers_text = get(STATIC_PEERS_VAR)?.unwrap_or_default();
        let mut static_peers = Vec::new();
        if range == Range::Off {
            if !peers_text.trim().trim_matches(';').trim().is_empty() {
                warnings.push(
                    "Note: ROS_AUTOMATIC_DISCOVERY_RANGE is set to OFF, but found static peers \
                     in ROS_STATIC_PEERS. ROS_STATIC_PEERS will be ignored."
                        .to_string(),
                );
            }
        } else {
            for entry in peers_text.split(';') {
                if entry.len() > MAX_PEER_LEN {
                    warnings.push(format!(
                        "Static peer {entry} specified to 'ROS_STATIC_PEERS' is too long \
                         (maximum of {MAX_PEER_LEN}); skipping"
                    ));
                    continue;
                }
                for ip in msgs::context::parse_static_peers(entry, &resolve)? {
                    if !static_peers.contains(&ip) {
                        static_peers.push(ip);
                    }
                }
            }
        }
        if range == Range::SystemDefault && !static_peers.is_empty() {
            warnings.push(format!(
                "{} static peers were specified, but discovery is set to use the RMW \
                 implementation default, so these static peers will be ignored.",
                static_peers.len()
            ));
            static_peers.clear();
        }
        Ok(Self {
            range,
            static_peers,
            warnings,
        })
    }

    /// The settings from the process environment, names resolved by the
    /// system.
    pub fn from_env() -> Result<Self, DiscoveryError> {
        let get = |var: &'static str| match std::env::var(var) {
            Ok(v) => Ok(Some(v)),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => Err(DiscoveryError::NotUnicode { var }),
        };
        Self::from_lookup(&get, |host| {
            use std::net::ToSocketAddrs;
            (host, 0)
                .to_socket_addrs()
                .map(|addrs| addrs.map(|a| a.ip()).collect())
                .unwrap_or_default()
        })
    }

    /// `builder` configured for these settings (see the module's documentation).
    pub fn apply(&self, builder: DomainParticipantBuilder) -> DomainParticipantBuilder {
        match self.range {
            Range::Subnet => builder.static_peers(self.static_peers.iter().copied()),
            Range::Localhost => builder
                .loopback_only()
                .static_peers(self.static_peers.iter().copied()),
            Range::Off => builder.automatic_discovery_off(),
            Range::SystemDefault => builder,
        }
    }
}

/// The settings from the environment, their warnings logged once per process
/// (a process may open several participants).
pub fn from_env_logged() -> Result<Discovery, DiscoveryError> {
    static LOGGED: std::sync::Once = std::sync::Once::new();
    let d = Discovery::from_env()?;
    LOGGED.call_once(|| {
        for w in &d.warnings {
            tracing::warn!("{w}");
        }
        tracing::debug!(
            range = d.range.as_str(),
            static_peers = ?d.static_peers,
            "automatic discovery range"
        );
    });
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(vars: &[(&'static str, &str)]) -> Result<Discovery, DiscoveryError> {
        let get = |name: &'static str| {
            Ok(vars
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.to_string()))
        };
        Discovery::from_lookup(&get, |host| match host {
            "robot.local" => vec!["10.0.0.9".parse().unwrap()],
            _ => vec![],
        })
    }

    fn ip(s: &str) -> IpAddr {
        s.parse().unwrap()
    }

    #[test]
    fn range_defaults_to_subnet_and_reads_rcl_spellings() {
        let d = settings(&[]).unwrap();
        assert_eq!((d.range, d.static_peers.len()), (Range::Subnet, 0));
        assert!(d.warnings.is_empty());
        for (value, range) in [
            ("", Range::Subnet),
            ("SUBNET", Range::Subnet),
            ("LOCALHOST", Range::Localhost),
            ("OFF", Range::Off),
            ("SYSTEM_DEFAULT", Range::SystemDefault),
        ] {
            assert_eq!(
                settings(&[(RANGE_VAR, value)]).unwrap().range,
                range,
                "{value}"
            );
        }
    }

    #[test]
    fn unknown_range_is_an_error_naming_the_variable() {
        for bad in ["localhost", "LAN", " OFF", "1"] {
            let e = settings(&[(RANGE_VAR, bad)]).unwrap_err();
            assert_eq!(
                e,
                DiscoveryError::UnknownRange {
                    value: bad.to_string()
                }
            );
            let text = e.to_string();
            assert!(
                text.contains("ROS_AUTOMATIC_DISCOVERY_RANGE") && text.contains("LOCALHOST"),
                "{text}"
            );
        }
    }

    #[test]
    fn localhost_only_enabled_wins_and_ignores_the_rest_with_warnings() {
        // Even a range that would be an error, and peers that do not resolve, are
        // not read (rcl reads neither).
        let d = settings(&[
            (LOCALHOST_ONLY_VAR, "1"),
            (RANGE_VAR, "nonsense"),
            (STATIC_PEERS_VAR, "no-such-host"),
        ])
        .unwrap();
        assert_eq!(d.range, Range::Localhost);
        assert!(d.static_peers.is_empty());
        assert_eq!(d.warnings.len(), 2, "{:?}", d.warnings);
        assert!(d.warnings[0].contains("ROS_LOCALHOST_ONLY is deprecated"));
        assert!(d.warnings[1].contains("will be ignored"));
        // rcl compares the first character only.
        assert_eq!(
            settings(&[(LOCALHOST_ONLY_VAR, "1yes")]).unwrap().range,
            Range::Localhost
        );
    }

    #[test]
    fn localhost_only_disabled_uses_the_rest_with_warnings() {
        let d = settings(&[
            (LOCALHOST_ONLY_VAR, "0"),
            (RANGE_VAR, "OFF"),
            (STATIC_PEERS_VAR, ""),
        ])
        .unwrap();
        assert_eq!(d.range, Range::Off);
        assert_eq!(d.warnings.len(), 2, "{:?}", d.warnings);
        assert!(d.warnings[1].contains("'localhost_only' is disabled"));
        // Empty is "unset": no warning, the range rules.
        let d = settings(&[(LOCALHOST_ONLY_VAR, ""), (RANGE_VAR, "LOCALHOST")]).unwrap();
        assert_eq!((d.range, d.warnings.len()), (Range::Localhost, 0));
        // Disabled still reads an unknown range as an error.
        assert!(settings(&[(LOCALHOST_ONLY_VAR, "0"), (RANGE_VAR, "x")]).is_err());
    }

    #[test]
    fn static_peers_combine_with_subnet_and_localhost() {
        for range in ["SUBNET", "LOCALHOST"] {
            let d = settings(&[
                (RANGE_VAR, range),
                (STATIC_PEERS_VAR, "10.0.0.2; robot.local;10.0.0.2"),
            ])
            .unwrap();
            assert_eq!(
                d.static_peers,
                vec![ip("10.0.0.2"), ip("10.0.0.9")],
                "{range}"
            );
            assert!(d.warnings.is_empty());
        }
        let e = settings(&[(STATIC_PEERS_VAR, "10.0.0.2;no-such-host")]).unwrap_err();
        assert!(e.to_string().contains("no-such-host"), "{e}");
    }

    #[test]
    fn off_reads_no_static_peers_and_system_default_ignores_them() {
        // OFF: not read (a name that does not resolve is no error), a warning.
        let d = settings(&[(RANGE_VAR, "OFF"), (STATIC_PEERS_VAR, "no-such-host")]).unwrap();
        assert_eq!((d.range, d.static_peers.len()), (Range::Off, 0));
        assert_eq!(d.warnings.len(), 1);
        assert!(d.warnings[0].contains("will be ignored"));
        // SYSTEM_DEFAULT: read (errors count), then ignored with rmw's warning.
        let d = settings(&[
            (RANGE_VAR, "SYSTEM_DEFAULT"),
            (STATIC_PEERS_VAR, "10.0.0.2"),
        ])
        .unwrap();
        assert!(d.static_peers.is_empty());
        assert!(d.warnings[0].starts_with("1 static peers were specified"));
        assert!(settings(&[
            (RANGE_VAR, "SYSTEM_DEFAULT"),
            (STATIC_PEERS_VAR, "no-such-host")
        ])
        .is_err());
    }

    #[test]
    fn too_long_static_peer_is_skipped_with_a_warning() {
        let long = "a".repeat(MAX_PEER_LEN + 1);
        let d = settings(&[(STATIC_PEERS_VAR, &format!("{long};10.0.0.2"))]).unwrap();
        assert_eq!(d.static_peers, vec![ip("10.0.0.2")]);
        assert!(d.warnings[0].contains("too long"), "{:?}", d.warnings);
    }
}
