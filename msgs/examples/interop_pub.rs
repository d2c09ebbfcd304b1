//! A ros2-client publisher for interop tests: publishes the messages it reads on
//! stdin, one JSON value per line, then stays on the network for late joiners.
//!
//! ```text
//! interop_pub --domain 7 --topic /hsmm/model --type hsmm_msgs/HsmmModel \
//!     --qos latched [--wait-subscribers 1] [--linger 30] < values.jsonl
//! ```
//! Output lines: `{"event": "ready"}` once the publisher exists (and, with
//! `--wait-subscribers N`, `N` readers have matched), then
//! `{"event": "published", "index": i, "hex": "..."}` per message (the CDR bytes
//! sent). After the end of stdin it keeps the writer alive for `--linger`
//! seconds, or until SIGTERM. `WouldBlock` (no reader matched yet, or a full send
//! window) is retried for `--timeout` seconds. Run it only inside a private network
//! namespace (`tests/isolated.sh`).

mod common;

use std::io::BufRead;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _};
use clap::Parser;
use common::{emit, qos_by_name, shutdown_signal, to_hex, with_type, WithType};
use msgs::RosMessage;
use ros2_client::{Name, NodeName, NodeOptions, WriteError};
use serde_json::json;

#[derive(Parser, Debug)]
struct Args {
    /// DDS domain id (ROS_DOMAIN_ID).
    #[arg(long)]
    domain: u16,
    /// ROS topic name, e.g. /hsmm/model.
    #[arg(long)]
    topic: String,
    /// Message type, e.g. hsmm_msgs/HsmmModel.
    #[arg(long = "type")]
    type_name: String,
    /// QoS profile: default, latched, humble, sensor, command.
    #[arg(long, default_value = "default")]
    qos: String,
    /// Before publishing, wait until this many readers have matched.
    #[arg(long, default_value_t = 0)]
    wait_subscribers: usize,
    /// Seconds to wait for readers, and to retry a publish that would block.
    #[arg(long, default_value_t = 20.0)]
    timeout: f64,
    /// Seconds to stay alive after the last message (for late joiners).
    #[arg(long, default_value_t = 0.0)]
    linger: f64,
}

struct Publish(Args);

impl WithType for Publish {
    type Output = anyhow::Result<()>;

    fn run<M: RosMessage + Send + 'static>(self) -> anyhow::Result<()> {
        let args = self.0;
        let qos = qos_by_name(&args.qos).ok_or_else(|| anyhow!("unknown QoS {:?}", args.qos))?;
        let timeout = Duration::from_secs_f64(args.timeout);
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let context = msgs::context_for_domain(args.domain)?;
        let mut node = context.new_node(
            NodeName::new("/interop", &format!("pub_{}", std::process::id()))?,
            NodeOptions::new().enable_rosout(false),
        )?;
        let topic = node.create_topic(&Name::parse(&args.topic)?, M::type_name(), &qos)?;
        let publisher = node.create_publisher::<M>(&topic, Some(qos))?;
        runtime.spawn(node.spinner()?.spin());

        // Lines of stdin, read on a thread (tokio's stdin needs a feature we lack).
        let (lines_tx, mut lines) = tokio::sync::mpsc::unbounded_channel::<String>();
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines().map_while(Result::ok) {
                if lines_tx.send(line).is_err() {
                    break;
                }
            }
        });

        let work = async {
            let start = Instant::now();
            while publisher.get_subscription_count(&node) < args.wait_subscribers {
                if start.elapsed() > timeout {
                    bail!(
                        "timed out waiting for {} subscribers",
                        args.wait_subscribers
                    );
                }
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            emit(json!({ "event": "ready" }));
            let mut index = 0;
            while let Some(line) = lines.recv().await {
                if line.trim().is_empty() {
                    continue;
                }
                let mut message: M = serde_json::from_str(&line).context("bad message JSON")?;
                let hex = to_hex(&msgs::to_cdr(&message)?);
                let start = Instant::now();
                loop {
                    match publisher.async_publish(message).await {
                        Ok(()) => break,
                        Err(WriteError::WouldBlock { data }) if start.elapsed() < timeout => {
                            message = data;
                            tokio::time::sleep(Duration::from_millis(10)).await;
                        }
                        Err(e) => bail!("publish failed: {e}"),
                    }
                }
                emit(json!({ "event": "published", "index": index, "hex": hex }));
                index += 1;
            }
            tokio::time::sleep(Duration::from_secs_f64(args.linger)).await;
            anyhow::Ok(())
        };
        let result = runtime.block_on(async {
            tokio::select! {
                r = work => r,
                _ = shutdown_signal() => Ok(()),
            }
        });
        drop(runtime);
        drop(publisher);
        drop(node);
        drop(context);
        result
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let type_name = args.type_name.clone();
    with_type(&type_name, Publish(args))
        .ok_or_else(|| anyhow!("unknown message type {type_name:?}"))?
}
