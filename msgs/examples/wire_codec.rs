//! CDR codec for conformance tests: JSON lines in, JSON lines out.
//!
//! Each input line is one request:
//! - `{"op": "encode", "type": "sensor_msgs/JointState", "value": {...}}` →
//!   `{"hex": "000100..."}`: the bytes a ros2-client publisher puts on the wire
//!   (encapsulation header + CDR).
//! - `{"op": "decode", "type": "...", "hex": "..."}` → `{"value": {...}}`: what a
//!   ros2-client subscription makes of those bytes.
//!
//! Values are JSON objects with the `.msg` field names. An error is answered with
//! `{"error": "..."}` on the same line, and the codec carries on.
//!
//! ```text
//! echo '{"op":"encode","type":"std_msgs/Bool","value":{"data":true}}' \
//!   | cargo run -p msgs --example wire_codec
//! ```

mod common;

use std::io::{self, BufRead, Write};

use common::{from_hex, to_hex, with_type, WithType};
use msgs::RosMessage;
use serde::Deserialize;
use serde_json::{json, Value};

#[derive(Deserialize)]
#[serde(tag = "op", rename_all = "lowercase", deny_unknown_fields)]
enum Request {
    Encode {
        #[serde(rename = "type")]
        type_name: String,
        value: Value,
    },
    Decode {
        #[serde(rename = "type")]
        type_name: String,
        hex: String,
    },
}

struct Encode(Value);
impl WithType for Encode {
    type Output = Result<Value, String>;
    fn run<M: RosMessage + Send + 'static>(self) -> Self::Output {
        let message: M = serde_json::from_value(self.0).map_err(|e| format!("bad value: {e}"))?;
        let bytes = msgs::to_cdr(&message).map_err(|e| e.to_string())?;
        Ok(json!({ "hex": to_hex(&bytes) }))
    }
}

struct Decode(Vec<u8>);
impl WithType for Decode {
    type Output = Result<Value, String>;
    fn run<M: RosMessage + Send + 'static>(self) -> Self::Output {
        let message: M = msgs::from_cdr(&self.0).map_err(|e| e.to_string())?;
        let value = serde_json::to_value(&message).map_err(|e| e.to_string())?;
        Ok(json!({ "value": value }))
    }
}

fn answer(line: &str) -> Result<Value, String> {
    let request: Request = serde_json::from_str(line).map_err(|e| format!("bad request: {e}"))?;
    let (type_name, result) = match request {
        Request::Encode { type_name, value } => {
            let r = with_type(&type_name, Encode(value));
            (type_name, r)
        }
        Request::Decode { type_name, hex } => {
            let r = with_type(&type_name, Decode(from_hex(&hex)?));
            (type_name, r)
        }
    };
    result.unwrap_or_else(|| Err(format!("unknown message type {type_name:?}")))
}

fn main() -> anyhow::Result<()> {
    let stdin = io::stdin();
    let mut out = io::stdout().lock();
    for line in stdin.lock().lines() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let reply = answer(&line).unwrap_or_else(|e| json!({ "error": e }));
        writeln!(out, "{reply}")?;
        out.flush()?;
    }
    Ok(())
}
