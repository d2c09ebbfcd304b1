//! DDS Security the way `rcl` switches it on: the `ROS_SECURITY_*` environment,
//! an SROS2-layout keystore, one enclave per process.
//!
//! - `ROS_SECURITY_ENABLE=true` (exactly `true`, as in `rcl`) turns it on; any other
//!   value or none leaves the node unsecured.
//! - `ROS_SECURITY_STRATEGY=Enforce` (exactly): a missing keystore, enclave or file
//!   is an error and the node does not start; anything else is `Permissive`: a
//!   warning, and the node runs unsecured.
//! - `ROS_SECURITY_KEYSTORE=<dir>`: the keystore; the enclave's files are in
//!   `<dir>/enclaves/<enclave>/`.
//! - The enclave: `ROS_SECURITY_ENCLAVE_OVERRIDE` if set, else `--ros-args
//!   --enclave /path`, else `/` (the keystore's `enclaves/` itself), as in `rcl`.
//!
//! The enclave directory must hold the six files `rmw` reads (the names RustDDS's
//! `with_ros_default_names` reads too): [`ENCLAVE_FILES`]. The private key is not
//! encrypted (as SROS2 makes it). Everything up to the directory and its files is
//! pure and tested here; [`context`] makes the DDS participant.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// The environment variable that turns security on (exactly `true`).
pub const ENABLE_VAR: &str = "ROS_SECURITY_ENABLE";
/// The strategy: `Enforce`, or anything else for permissive.
pub const STRATEGY_VAR: &str = "ROS_SECURITY_STRATEGY";
/// The keystore directory.
pub const KEYSTORE_VAR: &str = "ROS_SECURITY_KEYSTORE";
/// The enclave, overriding `--enclave`.
pub const ENCLAVE_OVERRIDE_VAR: &str = "ROS_SECURITY_ENCLAVE_OVERRIDE";

/// The files of an enclave directory, in the order they are checked.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// What to do when security is on but its files are not all there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Warn and run unsecured.
    Permissive,
}

impl Strategy {
    /// `ROS_SECURITY_STRATEGY` as `rcl` reads it: `Enforce` (exactly) or else
    /// permissive.
    pub fn parse(value: Option<&str>) -> Strategy {
        match value {
            Some("Enforce") => Strategy::Enforce,
            _ => Strategy::Permissive,
        }
    }
}

/// The `ROS_SECURITY_*` variables (and `--enclave`), as read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SecurityEnv {
    /// `ROS_SECURITY_ENABLE`.
    pub enable: Option<String>,
    /// `ROS_SECURITY_STRATEGY`.
    pub strategy: Option<String>,
    /// `ROS_SECURITY_KEYSTORE`.
    pub keystore: Option<String>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// From the process environment (a value that is not Unicode counts as unset).
    pub fn from_env() -> SecurityEnv {
        SecurityEnv::from_lookup(|name| std::env::var(name).ok())
    }

    /// From any lookup of variable names (tests).
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> SecurityEnv {
        SecurityEnv {
            enable: get(ENABLE_VAR),
            strategy: get(STRATEGY_VAR),
            keystore: get(KEYSTORE_VAR),
            enclave_override: get(ENCLAVE_OVERRIDE_VAR),
        }
    }

    /// Whether security is asked for (`ROS_SECURITY_ENABLE=true`).
    pub fn enabled(&self) -> bool {
        self.enable.as_deref() == Some("true")
    }

    /// The strategy ([`Strategy::parse`]).
    pub fn strategy(&self) -> Strategy {
        Strategy::parse(self.strategy.as_deref())
    }

    /// The enclave: the override, else the `--enclave` argument, else `/`.
    pub fn enclave<'a>(&'a self, argument: Option<&'a str>) -> &'a str {
        self.enclave_override
            .as_deref()
            .filter(|e| !e.is_empty())
            .or(argument)
            .unwrap_or("/")
    }
}

/// Why the node cannot run secured.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SecurityError {
    /// Security is on but no keystore is given.
    #[error("{ENABLE_VAR}=true but {KEYSTORE_VAR} is not set")]
    NoKeystore,
    /// The enclave name is not absolute or contains `..`.
    #[error("enclave {0:?} is not an absolute name (/name/...) without '..'")]
    BadEnclave(String),
    /// The enclave has no directory in the keystore.
    #[error("enclave {enclave}: directory {} does not exist", dir.display())]
    NoEnclaveDir {
        /// The enclave.
        enclave: String,
        /// Where its directory should be.
        dir: PathBuf,
    },
    /// A file of the enclave is missing.
    #[error("enclave {enclave}: {} is missing", file.display())]
    MissingFile {
        /// The enclave.
        enclave: String,
        /// The missing file.
        file: PathBuf,
    },
    /// Security is on but this build has no DDS Security.
    #[error("{ENABLE_VAR}=true but this build has no DDS Security (the `security` feature)")]
    NotBuilt,
}

/// What the node does about security.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// Unsecured: not asked for.
    Off,
    /// Unsecured although asked for, under the permissive strategy; why.
    Unsecured(SecurityError),
    /// Secured with the files of `dir`.
    Enclave {
        /// The enclave.
        enclave: String,
        /// Its directory.
        dir: PathBuf,
    },
}

/// `<keystore>/enclaves/<enclave>` for an absolute enclave name.
pub fn enclave_dir(keystore: &Path, enclave: &str) -> Result<PathBuf, SecurityError> {
    let bad = || SecurityError::BadEnclave(enclave.to_string());
    let rest = enclave.strip_prefix('/').ok_or_else(bad)?;
    let mut dir = keystore.join("enclaves");
    for part in rest.split('/').filter(|p| !p.is_empty()) {
        if part == "." || part == ".." {
            return Err(bad());
        }
        dir.push(part);
    }
    Ok(dir)
}

/// The first of [`ENCLAVE_FILES`] that `exists` says is not in `dir`.
pub fn missing_file(dir: &Path, exists: impl Fn(&Path) -> bool) -> Option<PathBuf> {
    ENCLAVE_FILES
        .iter()
        .map(|f| dir.join(f))
        .find(|path| !exists(path))
}

/// Decides, from the environment and `--enclave`, with `is_dir`/`exists` telling
/// what is on disk: [`Security::Off`], a secured enclave, or (permissive) unsecured
/// with the reason; an error under `Enforce`.
pub fn resolve(
    env: &SecurityEnv,
    enclave_argument: Option<&str>,
    is_dir: impl Fn(&Path) -> bool,
    exists: impl Fn(&Path) -> bool,
) -> Result<Security, SecurityError> {
    if !env.enabled() {
        return Ok(Security::Off);
    }
    let enclave = env.enclave(enclave_argument).to_string();
    let found = (|| {
        if !cfg!(feature = "security") {
            return Err(SecurityError::NotBuilt);
        }
        let keystore = env
            .keystore
            .as_deref()
            .filter(|k| !k.is_empty())
            .ok_or(SecurityError::NoKeystore)?;
        let dir = enclave_dir(Path::new(keystore), &enclave)?;
        if !is_dir(&dir) {
            return Err(SecurityError::NoEnclaveDir {
                enclave: enclave.clone(),
                dir,
            });
        }
        if let Some(file) = missing_file(&dir, &exists) {
            return Err(SecurityError::MissingFile {
                enclave: enclave.clone(),
                file,
            });
        }
        Ok(dir)
    })();
    match (found, env.strategy()) {
        (Ok(dir), _) => Ok(Security::Enclave { enclave, dir }),
        (Err(e), Strategy::Enforce) => Err(e),
        (Err(e), Strategy::Permissive) => Ok(Security::Unsecured(e)),
    }
}

/// [`resolve`] against the process environment and the file system; logs the
/// outcome (a warning when permissive lets the node run unsecured).
pub fn from_env(enclave_argument: Option<&str>) -> Result<Security, SecurityError> {
    let security = resolve(
        &SecurityEnv::from_env(),
        enclave_argument,
        Path::is_dir,
        Path::exists,
    )?;
    match &security {
        Security::Off => {}
        Security::Unsecured(why) => tracing::warn!(
            "{why}; {STRATEGY_VAR} is not Enforce, so this node runs WITHOUT DDS Security"
        ),
        Security::Enclave { enclave, dir } => {
            tracing::info!(enclave = %enclave, dir = %dir.display(), "DDS Security on")
        }
    }
    Ok(security)
}

/// A ros2-client `Context` on `domain_id` (with the ROS 2 type hashes, see
/// `msgs::context`), discovering as `ROS_AUTOMATIC_DISCOVERY_RANGE`,
/// `ROS_LOCALHOST_ONLY` and `ROS_STATIC_PEERS` say ([`crate::discovery`]; a
/// malformed value is an error naming the variable), its `/parameter_events`
/// writer with `rcl`'s QoS ([`crate::logging::parameter_events_qos`]), secured
/// with the enclave's files when `security` says so.
pub fn context(
    domain_id: u16,
    security: &Security,
) -> ros2_client::CreateResult<ros2_client::Context> {
    let discovery = crate::discovery::from_env_logged().map_err(|e| {
        ros2_client::CreateError::BadParameter {
            reason: e.to_string(),
        }
    })?;
    #[allow(unused_mut)]
    let mut builder = discovery.apply(ros2_client::dds::rustdds::DomainParticipantBuilder::new(
        domain_id,
    ));
    #[cfg(feature = "security")]
    if let Security::Enclave { dir, .. } = security {
        use ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles as Files;
        // SROS2 keys are not encrypted: no password.
        builder = builder.builtin_security(Files::with_ros_default_names(dir, String::new()));
    }
    #[cfg(not(feature = "security"))]
    let _ = security;
    let participant = builder.build()?;
    participant.set_writer_qos_for_topic(
        crate::logging::PARAMETER_EVENTS_TOPIC,
        Some(crate::logging::parameter_events_qos()),
    );
    msgs::context::context_for_participant(participant)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn env(vars: &[(&str, &str)]) -> SecurityEnv {
        SecurityEnv::from_lookup(|name| {
            vars.iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.to_string())
        })
    }

    /// A file system holding `dirs` and the files of `files`.
    fn disk<'a>(
        dirs: &'a [&str],
        files: &'a HashSet<PathBuf>,
    ) -> (impl Fn(&Path) -> bool + 'a, impl Fn(&Path) -> bool + 'a) {
        (
            move |p: &Path| dirs.iter().any(|d| Path::new(d) == p),
            move |p: &Path| files.contains(p),
        )
    }

    fn all_files(dir: &str) -> HashSet<PathBuf> {
        ENCLAVE_FILES
            .iter()
            .map(|f| Path::new(dir).join(f))
            .collect()
    }

    #[test]
    fn strategy_is_enforce_only_when_spelled_so() {
        assert_eq!(Strategy::parse(Some("Enforce")), Strategy::Enforce);
        for other in [
            None,
            Some("Permissive"),
            Some("enforce"),
            Some(""),
            Some("x"),
        ] {
            assert_eq!(Strategy::parse(other), Strategy::Permissive, "{other:?}");
        }
    }

    #[test]
    fn enabled_only_by_true() {
        assert!(env(&[(ENABLE_VAR, "true")]).enabled());
        for v in ["TRUE", "1", "yes", ""] {
            assert!(!env(&[(ENABLE_VAR, v)]).enabled(), "{v}");
        }
        let e = env(&[(ENABLE_VAR, "false"), (STRATEGY_VAR, "Enforce")]);
        assert_eq!(resolve(&e, None, |_| false, |_| false), Ok(Security::Off));
    }

    #[test]
    fn enclave_override_then_argument_then_root() {
        let e = env(&[]);
        assert_eq!(e.enclave(None), "/");
        assert_eq!(e.enclave(Some("/hsmm/op")), "/hsmm/op");
        let e = env(&[(ENCLAVE_OVERRIDE_VAR, "/over")]);
        assert_eq!(e.enclave(Some("/hsmm/op")), "/over");
        let e = env(&[(ENCLAVE_OVERRIDE_VAR, "")]);
        assert_eq!(e.enclave(Some("/hsmm/op")), "/hsmm/op");
    }

    #[test]
    fn enclave_paths_under_the_keystore() {
        let ks = Path::new("/ks");
        assert_eq!(enclave_dir(ks, "/").unwrap(), Path::new("/ks/enclaves"));
        assert_eq!(
            enclave_dir(ks, "/hsmm/operator").unwrap(),
            Path::new("/ks/enclaves/hsmm/operator")
        );
        assert_eq!(
            enclave_dir(ks, "/a//b/").unwrap(),
            Path::new("/ks/enclaves/a/b")
        );
        for bad in ["hsmm", "", "/a/../../etc", "/./a"] {
            assert_eq!(
                enclave_dir(ks, bad),
                Err(SecurityError::BadEnclave(bad.into())),
                "{bad}"
            );
        }
    }

    #[test]
    fn a_complete_enclave_is_used() {
        let dir = "/ks/enclaves/hsmm/operator";
        let files = all_files(dir);
        let dirs = [dir];
        let (is_dir, exists) = disk(&dirs, &files);
        let e = env(&[
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, "/ks"),
        ]);
        assert_eq!(
            resolve(&e, Some("/hsmm/operator"), is_dir, exists),
            Ok(Security::Enclave {
                enclave: "/hsmm/operator".into(),
                dir: dir.into()
            })
        );
    }

    #[test]
    fn enforce_names_the_missing_file_permissive_runs_unsecured() {
        let dir = "/ks/enclaves/op";
        for missing in ENCLAVE_FILES {
            let mut files = all_files(dir);
            files.remove(&Path::new(dir).join(missing));
            let expected = SecurityError::MissingFile {
                enclave: "/op".into(),
                file: Path::new(dir).join(missing),
            };
            let msg = expected.to_string();
            assert!(msg.contains(missing) && msg.contains("/op"), "{msg}");
            let mut e = env(&[
                (ENABLE_VAR, "true"),
                (STRATEGY_VAR, "Enforce"),
                (KEYSTORE_VAR, "/ks"),
                (ENCLAVE_OVERRIDE_VAR, "/op"),
            ]);
            let dirs = [dir];
            let (is_dir, exists) = disk(&dirs, &files);
            assert_eq!(resolve(&e, None, &is_dir, &exists), Err(expected.clone()));
            e.strategy = Some("Permissive".into());
            assert_eq!(
                resolve(&e, None, &is_dir, &exists),
                Ok(Security::Unsecured(expected))
            );
        }
    }

    #[test]
    fn enforce_without_keystore_or_enclave_dir() {
        let files = HashSet::new();
        let (is_dir, exists) = disk(&["/ks/enclaves"], &files);
        let e = env(&[(ENABLE_VAR, "true"), (STRATEGY_VAR, "Enforce")]);
        assert_eq!(
            resolve(&e, None, &is_dir, &exists),
            Err(SecurityError::NoKeystore)
        );
        let e = env(&[
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, "/ks"),
        ]);
        let err = resolve(&e, Some("/nope"), &is_dir, &exists).unwrap_err();
        assert_eq!(
            err,
            SecurityError::NoEnclaveDir {
                enclave: "/nope".into(),
                dir: "/ks/enclaves/nope".into()
            }
        );
        assert!(err.to_string().contains("/ks/enclaves/nope"), "{err}");
        // Unset strategy is permissive.
        let e = env(&[(ENABLE_VAR, "true")]);
        assert_eq!(
            resolve(&e, None, &is_dir, &exists),
            Ok(Security::Unsecured(SecurityError::NoKeystore))
        );
    }
}
