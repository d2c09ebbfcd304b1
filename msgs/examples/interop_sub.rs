//! A ros2-client subscriber for interop tests: prints every message it receives as
//! a JSON line, with the CDR bytes it re-encodes to (for bit-exact comparison).
//!
//! ```text
//! interop_sub --domain 7 --topic /robot/joint_states --type sensor_msgs/JointState \
//!     --qos default --count 5 --timeout 20 [--delay 2]
//! ```
//! Output lines: `{"event": "subscribed"}` once the subscription exists,
//! `{"event": "matched"}` once it knows a writer (from then on that writer's
//! samples reach it), `{"event": "message", "value": {...}, "hex": "..."}` per
//! message. Exits 0 after
//! `--count` messages, 3 (after `{"event": "timeout", "received": n}`) if they do
//! not come within `--timeout` seconds of subscribing. Run it only inside a private
//! network namespace (`tests/isolated.sh`).

mod common;

use std::time::Duration;

use anyhow::{anyhow, Context as _};
use clap::Parser;
use common::{emit, qos_by_name, shutdown_signal, to_hex, with_type, WithType};
use msgs::RosMessage;
use ros2_client::{Name, NodeName, NodeOptions};
use serde_json::json;

#[derive(Parser, Debug)]
struct Args {
    /// DDS domain id (ROS_DOMAIN_ID).
    #[arg(long)]
    domain: u16,
    /// ROS topic name, e.g. /robot/joint_states.
    #[arg(long)]
    topic: String,
    /// Message type, e.g. sensor_msgs/JointState.
    #[arg(long = "type")]
    type_name: String,
    /// QoS profile: default, latched, humble, sensor, command.
    #[arg(long, default_value = "default")]
    qos: String,
    /// Exit after this many messages.
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// Give up this many seconds after subscribing.
    #[arg(long, default_value_t = 20.0)]
    timeout: f64,
    /// Wait this many seconds before subscribing (a late joiner).
    #[arg(long, default_value_t = 0.0)]
    delay: f64,
}

struct Subscribe(Args);

impl WithType for Subscribe {
    type Output = anyhow::Result<i32>;

    fn run<M: RosMessage + Send + 'static>(self) -> anyhow::Result<i32> {
        let args = self.0;
        let qos = qos_by_name(&args.qos).ok_or_else(|| anyhow!("unknown QoS {:?}", args.qos))?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let context = msgs::context_for_domain(args.domain)?;
        let mut node = context.new_node(
            NodeName::new("/interop", &format!("sub_{}", std::process::id()))?,
            NodeOptions::new().enable_rosout(false),
        )?;
        let topic = node.create_topic(&Name::parse(&args.topic)?, M::type_name(), &qos)?;
        runtime.spawn(node.spinner()?.spin());

        let code = runtime.block_on(async {
            tokio::time::sleep(Duration::from_secs_f64(args.delay)).await;
            let subscription = node
                .create_subscription::<M>(&topic, Some(qos))
                .context("create_subscription")?;
            emit(json!({ "event": "subscribed" }));
            // This reader has a writer proxy now: what a writer sends from here on
            // reaches it (a writer that matched it first may still be unknown here).
            let matched = async {
                subscription.wait_for_publisher(&node).await;
                emit(json!({ "event": "matched" }));
            };
            let mut received = 0;
            let take_all = async {
                while received < args.count {
                    match subscription.async_take().await {
                        Ok((message, _info)) => {
                            received += 1;
                            emit(json!({
                                "event": "message",
                                "value": serde_json::to_value(&message)?,
                                "hex": to_hex(&msgs::to_cdr(&message)?),
                            }));
                        }
                        Err(e) => emit(json!({ "event": "error", "error": e.to_string() })),
                    }
                }
                anyhow::Ok(())
            };
            let receive = async { tokio::join!(matched, take_all).1 };
            let timeout = tokio::time::sleep(Duration::from_secs_f64(args.timeout));
            tokio::select! {
                r = receive => { r?; Ok(0) }
                _ = timeout => {
                    emit(json!({ "event": "timeout", "received": received }));
                    Ok(3)
                }
                _ = shutdown_signal() => Ok(0),
            }
        });
        // The spinner goes with the runtime, before the node and the context.
        drop(runtime);
        drop(node);
        drop(context);
        code
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let type_name = args.type_name.clone();
    let code = with_type(&type_name, Subscribe(args))
        .ok_or_else(|| anyhow!("unknown message type {type_name:?}"))??;
    std::process::exit(code);
}
