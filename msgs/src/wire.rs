//! CDR bytes as they travel in a DDS `DATA` submessage: the 4-byte encapsulation
//! header, then the message in XCDR1 ("plain CDR", little-endian here).
//!
//! This is the serialiser ros2-client publishes with (RustDDS's
//! `CDRSerializerAdapter<_, LittleEndian>`, from the `cdr-encoding` crate) and the
//! decoder its subscriptions use (`deserialize_from_cdr_with_rep_id`), so bytes
//! made here are bytes on the wire. Used by tests and to measure message sizes;
//! nodes just publish.

use ros2_client::dds::rustdds::no_key::SerializerAdapter;
use ros2_client::dds::rustdds::serialization::{
    deserialize_from_cdr_with_rep_id, CDRSerializerAdapter,
};
use ros2_client::dds::rustdds::RepresentationIdentifier;
use serde::de::DeserializeOwned;
use serde::Serialize;
use thiserror::Error;

/// Why bytes could not be made or read.
#[derive(Debug, Error)]
pub enum WireError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("{0} bytes are too short for the 4-byte encapsulation header")]
    TooShort(usize),
    /// An encapsulation other than plain CDR (e.g. XCDR2, which RustDDS cannot read).
    #[error("encapsulation {0:02x?} is not plain CDR (00 00 big-endian or 00 01 little-endian)")]
    UnsupportedEncapsulation([u8; 2]),
    /// The CDR body does not decode as this type.
    #[error("CDR decoding failed: {0}")]
    Cdr(#[from] ros2_client::dds::rustdds::serialization::Error),
    /// Bytes left over after the message, beyond the padding the header declares.
    #[error("{0} bytes left over after the message")]
    TrailingBytes(usize),
}

/// The encapsulation header ros2-client writes: `CDR_LE`, options `00 00`.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Serialises `message` exactly as a ros2-client publisher does (header + body).
pub fn to_cdr<M: Serialize>(message: &M) -> Result<Vec<u8>, WireError> {
    type Adapter<M> = CDRSerializerAdapter<M>;
    let encoding = <Adapter<M> as SerializerAdapter<M>>::output_encoding();
    let body = <Adapter<M> as SerializerAdapter<M>>::to_bytes(message)?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&encoding.to_bytes());
    out.extend_from_slice(&[0, 0]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes header + body as a ros2-client subscription does, and also insists that
/// nothing but the padding declared in the header's options (XCDR1: the low two
/// bits of the second option byte) follows the message.
pub fn from_cdr<M: DeserializeOwned>(bytes: &[u8]) -> Result<M, WireError> {
    if bytes.len() < 4 {
        return Err(WireError::TooShort(bytes.len()));
    }
    let rep_id = [bytes[0], bytes[1]];
    let encoding = RepresentationIdentifier::from_bytes(&rep_id)
        .map_err(|_| WireError::UnsupportedEncapsulation(rep_id))?;
    if encoding != RepresentationIdentifier::CDR_LE && encoding != RepresentationIdentifier::CDR_BE
    {
        return Err(WireError::UnsupportedEncapsulation(rep_id));
    }
    let padding = (bytes[3] & 0x03) as usize;
    let body = &bytes[4..];
    let (message, consumed) = deserialize_from_cdr_with_rep_id::<M>(body, encoding)?;
    let left = body.len() - consumed;
    if left > padding {
        return Err(WireError::TrailingBytes(left - padding));
    }
    Ok(message)
}
