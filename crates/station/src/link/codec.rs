//! MAVLink framing over byte buffers (a UDP datagram, a tlog record).
//!
//! The crate's stream reader (`MavlinkReader`) silently skips bytes it cannot
//! frame, so it cannot tell a CRC error from noise or a truncated frame. Here we
//! find the frame boundaries ourselves and classify every failure, but use the
//! crate for everything protocol-specific: the dialect's CRC_EXTRA table
//! ([`Message::extra_crc`]), the checksum ([`mavlink::calculate_crc`]), payload
//! decoding ([`Message::parse`]), signature checks ([`SigningData`]) and frame
//! encoding ([`mavlink::write_v2_msg_signed`]).
//!
//! A buffer may hold several frames, MAVLink 1 and 2 mixed. [`scan`] yields
//! them in order; bytes that do not form a valid frame are reported as *bad
//! regions*: a run of bytes before any start marker is `Noise`; a failed
//! start marker opens a region classified by that failure, which extends up
//! to the next valid frame, so one corrupted frame is one error, however many
//! spurious start markers it contains. After a failure the scan resumes one
//! byte after the failed start marker, so a real frame hidden behind a
//! corrupted length byte is not lost.

use mavlink::dialects::common::MavMessage;
use mavlink::error::ParserError;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, SigningData};

/// MAVLink 1 start-of-frame marker.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 start-of-frame marker.
pub const STX_V2: u8 = 0xFD;
/// Largest possible frame (MAVLink 2, 255-byte payload, signed).
pub const MAX_FRAME_LEN: usize = 280;
/// MAVLink 2 incompatibility flag: the frame carries a 13-byte signature.
pub const IFLAG_SIGNED: u8 = 0x01;
const SIGNATURE_LEN: usize = 13;
const V1_HEADER: usize = 6; // STX + 5
const V2_HEADER: usize = 10; // STX + 9

/// Why bytes did not form a usable frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FrameError {
    /// Bytes before any start marker (radio noise, another protocol).
    Noise,
    /// A start marker whose frame runs past the end of the buffer.
    Truncated,
    /// Checksum mismatch.
    BadCrc,
    /// Message id not in the dialect: the CRC cannot be checked.
    UnknownMessage,
    /// MAVLink 2 incompatibility flags we do not implement (anything but signing).
    UnsupportedFlags,
}

/// A complete frame found in a buffer. The CRC has been checked unless the
/// message id is unknown to the dialect (see [`Scanned::Unknown`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawFrame<'a> {
    /// The frame's bytes, start marker to checksum (and signature).
    pub bytes: &'a [u8],
    /// Offset of the frame in the scanned buffer.
    pub offset: usize,
    pub version: MavlinkVersion,
    pub msg_id: u32,
    pub sysid: u8,
    pub compid: u8,
    pub seq: u8,
    /// MAVLink 2 signed frame (signature not yet verified).
    pub signed: bool,
}

impl RawFrame<'_> {
    /// The payload bytes.
    pub fn payload(&self) -> &[u8] {
        let start = match self.version {
            MavlinkVersion::V1 => V1_HEADER,
            MavlinkVersion::V2 => V2_HEADER,
        };
        let len = usize::from(self.bytes[1]);
        &self.bytes[start..start + len]
    }

    /// The header as the crate represents it.
    pub fn header(&self) -> MavHeader {
        MavHeader {
            system_id: u32::from(self.sysid),
            component_id: self.compid,
            sequence: self.seq,
        }
    }

    /// Decode the payload with the common dialect.
    pub fn parse(&self) -> Result<MavMessage, ParserError> {
        MavMessage::parse(self.version, self.msg_id, self.payload())
    }

    /// Verify a MAVLink 2 signature with the crate's [`SigningData`] (which also
    /// enforces the per-stream timestamp rules). Unsigned frames and MAVLink 1
    /// frames return `false`.
    pub fn signature_valid(&self, signing: &SigningData) -> bool {
        if !self.signed || self.version != MavlinkVersion::V2 {
            return false;
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        let dst = raw.as_mut_slice();
        if self.bytes.len() > dst.len() {
            return false;
        }
        dst[..self.bytes.len()].copy_from_slice(self.bytes);
        signing.verify_signature(&raw)
    }
}

/// One item found by [`scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scanned<'a> {
    /// A frame with a valid checksum and a message id the dialect knows.
    Frame(RawFrame<'a>),
    /// A complete, plausibly delimited frame with an id the dialect does not
    /// know (e.g. an ArduPilot-specific message): its CRC cannot be checked.
    Unknown(RawFrame<'a>),
    /// Bytes `offset..offset+len` that formed no frame, classified by the
    /// first failure in the region.
    Bad {
        error: FrameError,
        offset: usize,
        len: usize,
    },
}

/// Outcome of looking for a frame at the start of a buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check<'a> {
    Valid(RawFrame<'a>),
    Unknown(RawFrame<'a>),
    Invalid(FrameError),
}

/// Is `id` a message of the common dialect?
pub fn is_known_message(id: u32) -> bool {
    MavMessage::default_message_from_id(id).is_some()
}

/// Length of the frame that would start at `buf[0]`, from its header alone.
/// `None` when `buf` does not start with a marker or holds too few header bytes.
pub fn frame_len_from_header(buf: &[u8]) -> Option<usize> {
    match *buf.first()? {
        STX_V1 => Some(V1_HEADER + usize::from(*buf.get(1)?) + 2),
        STX_V2 => {
            let len = usize::from(*buf.get(1)?);
            let sig = if *buf.get(2)? & IFLAG_SIGNED != 0 {
                SIGNATURE_LEN
            } else {
                0
            };
            Some(V2_HEADER + len + 2 + sig)
        }
        _ => None,
    }
}

/// Check for a frame at the very start of `buf` (`offset` is only recorded).
pub fn check_frame(buf: &[u8], offset: usize) -> Check<'_> {
    let Some(&stx) = buf.first() else {
        return Check::Invalid(FrameError::Truncated);
    };
    let (version, header_len) = match stx {
        STX_V1 => (MavlinkVersion::V1, V1_HEADER),
        STX_V2 => (MavlinkVersion::V2, V2_HEADER),
        _ => return Check::Invalid(FrameError::Noise),
    };
    if buf.len() < header_len {
        return Check::Invalid(FrameError::Truncated);
    }
    let payload_len = usize::from(buf[1]);
    let (signed, sig_len) = match version {
        MavlinkVersion::V1 => (false, 0),
        MavlinkVersion::V2 => {
            let flags = buf[2];
            if flags & !IFLAG_SIGNED != 0 {
                return Check::Invalid(FrameError::UnsupportedFlags);
            }
            let signed = flags & IFLAG_SIGNED != 0;
            (signed, if signed { SIGNATURE_LEN } else { 0 })
        }
    };
    let crc_at = header_len + payload_len;
    let total = crc_at + 2 + sig_len;
    if buf.len() < total {
        return Check::Invalid(FrameError::Truncated);
    }
    let (msg_id, seq, sysid, compid) = match version {
        MavlinkVersion::V1 => (u32::from(buf[5]), buf[2], buf[3], buf[4]),
        MavlinkVersion::V2 => (
            u32::from_le_bytes([buf[7], buf[8], buf[9], 0]),
            buf[4],
            buf[5],
            buf[6],
        ),
    };
    let frame = RawFrame {
        bytes: &buf[..total],
        offset,
        version,
        msg_id,
        sysid,
        compid,
        seq,
        signed,
    };
    if !is_known_message(msg_id) {
        return Check::Unknown(frame);
    }
    let expected = u16::from_le_bytes([buf[crc_at], buf[crc_at + 1]]);
    let actual = mavlink::calculate_crc(&buf[1..crc_at], MavMessage::extra_crc(msg_id));
    if actual == expected {
        Check::Valid(frame)
    } else {
        Check::Invalid(FrameError::BadCrc)
    }
}

/// Iterate over the frames and bad regions of one buffer (see the module docs).
pub fn scan(buf: &[u8]) -> Scanner<'_> {
    Scanner {
        buf,
        pos: 0,
        pending: None,
        stashed: None,
    }
}

/// Iterator returned by [`scan`].
pub struct Scanner<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Open bad region: (first failure, start offset).
    pending: Option<(FrameError, usize)>,
    /// A frame found right after a bad region, returned on the next call.
    stashed: Option<Scanned<'a>>,
}

impl<'a> Scanner<'a> {
    fn close_region(&mut self, end: usize) -> Option<Scanned<'a>> {
        self.pending.take().map(|(error, offset)| Scanned::Bad {
            error,
            offset,
            len: end - offset,
        })
    }

    fn emit(&mut self, item: Scanned<'a>, start: usize) -> Option<Scanned<'a>> {
        match self.close_region(start) {
            Some(bad) => {
                self.stashed = Some(item);
                Some(bad)
            }
            None => Some(item),
        }
    }

    /// A start marker at `start` failed with `error`: a preceding noise run
    /// ends here (and is returned); otherwise the failure opens a region or
    /// joins the one already open. Resume one byte further.
    fn fail_at(&mut self, error: FrameError, start: usize) -> Option<Scanned<'a>> {
        let closed = match self.pending {
            Some((FrameError::Noise, _)) => self.close_region(start),
            _ => None,
        };
        if self.pending.is_none() {
            self.pending = Some((error, start));
        }
        self.pos += 1;
        closed
    }

    /// Does a frame ending at `end` end at a plausible boundary (end of the
    /// buffer or another start marker)?
    fn plausible_end(&self, end: usize) -> bool {
        match self.buf.get(end) {
            None => true,
            Some(&b) => b == STX_V1 || b == STX_V2,
        }
    }
}

impl<'a> Iterator for Scanner<'a> {
    type Item = Scanned<'a>;

    fn next(&mut self) -> Option<Scanned<'a>> {
        if let Some(item) = self.stashed.take() {
            return Some(item);
        }
        loop {
            let rest = &self.buf[self.pos..];
            if rest.is_empty() {
                return self.close_region(self.buf.len());
            }
            // Skip to the next start marker; the bytes skipped are noise.
            let skip = rest
                .iter()
                .position(|&b| b == STX_V1 || b == STX_V2)
                .unwrap_or(rest.len());
            if skip > 0 {
                if self.pending.is_none() {
                    self.pending = Some((FrameError::Noise, self.pos));
                }
                self.pos += skip;
                continue;
            }
            let start = self.pos;
            match check_frame(rest, start) {
                Check::Valid(frame) => {
                    self.pos += frame.bytes.len();
                    return self.emit(Scanned::Frame(frame), start);
                }
                Check::Unknown(frame) if self.plausible_end(start + frame.bytes.len()) => {
                    self.pos += frame.bytes.len();
                    return self.emit(Scanned::Unknown(frame), start);
                }
                Check::Unknown(_) => {
                    if let Some(noise) = self.fail_at(FrameError::UnknownMessage, start) {
                        return Some(noise);
                    }
                }
                Check::Invalid(error) => {
                    if let Some(noise) = self.fail_at(error, start) {
                        return Some(noise);
                    }
                }
            }
        }
    }
}

/// Encode `msg` as a MAVLink 2 frame (signed when `signing` is given and set
/// to sign outgoing frames).
pub fn encode_v2(
    header: MavHeader,
    msg: &MavMessage,
    signing: Option<&SigningData>,
) -> Result<Vec<u8>, mavlink::error::MessageWriteError> {
    let mut out = Vec::with_capacity(64);
    mavlink::write_v2_msg_signed(&mut out, header, msg, signing)?;
    Ok(out)
}

/// Encode `msg` as a frame of the given version (MAVLink 1 is for tests and tools).
pub fn encode(
    version: MavlinkVersion,
    header: MavHeader,
    msg: &MavMessage,
) -> Result<Vec<u8>, mavlink::error::MessageWriteError> {
    let mut out = Vec::with_capacity(64);
    mavlink::write_versioned_msg(&mut out, version, header, msg)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{ATTITUDE_DATA, HEARTBEAT_DATA};

    fn hdr(sysid: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(sysid),
            component_id: 1,
            sequence: 7,
        }
    }

    fn att_frame(version: MavlinkVersion) -> Vec<u8> {
        let msg = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 1234,
            roll: 0.1,
            ..Default::default()
        });
        encode(version, hdr(3), &msg).expect("encode")
    }

    #[test]
    fn finds_mixed_frames_in_one_buffer() {
        let mut buf = att_frame(MavlinkVersion::V1);
        buf.extend(att_frame(MavlinkVersion::V2));
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        buf.extend(encode(MavlinkVersion::V2, hdr(4), &hb).expect("encode"));
        let items: Vec<_> = scan(&buf).collect();
        assert_eq!(items.len(), 3, "{items:?}");
        let ids: Vec<u32> = items
            .iter()
            .map(|i| match i {
                Scanned::Frame(f) => f.msg_id,
                other => panic!("unexpected {other:?}"),
            })
            .collect();
        assert_eq!(ids, vec![30, 30, 0]);
    }

    #[test]
    fn corrupted_frame_is_one_bad_region_and_next_frame_survives() {
        let mut bad = att_frame(MavlinkVersion::V2);
        bad[12] ^= 0x55;
        let good = att_frame(MavlinkVersion::V1);
        let mut buf = vec![0x00, 0x11];
        buf.extend(&bad);
        buf.extend(&good);
        let items: Vec<_> = scan(&buf).collect();
        assert_eq!(items.len(), 3, "{items:?}");
        assert!(matches!(
            items[0],
            Scanned::Bad {
                error: FrameError::Noise,
                offset: 0,
                len: 2
            }
        ));
        assert!(
            matches!(items[1], Scanned::Bad { error: FrameError::BadCrc, offset: 2, len } if len == bad.len())
        );
        assert!(matches!(items[2], Scanned::Frame(f) if f.version == MavlinkVersion::V1));
    }

    #[test]
    fn truncated_tail() {
        let f = att_frame(MavlinkVersion::V2);
        let items: Vec<_> = scan(&f[..f.len() - 3]).collect();
        assert_eq!(items.len(), 1);
        assert!(matches!(
            items[0],
            Scanned::Bad {
                error: FrameError::Truncated,
                offset: 0,
                ..
            }
        ));
    }

    #[test]
    fn never_panics_on_prefixes_and_noise() {
        let mut buf = att_frame(MavlinkVersion::V2);
        buf.extend(att_frame(MavlinkVersion::V1));
        for cut in 0..buf.len() {
            let n = scan(&buf[..cut]).count();
            assert!(n <= cut + 1);
        }
        let noise: Vec<u8> = (0..4096u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let total: usize = scan(&noise)
            .map(|i| match i {
                Scanned::Bad { len, .. } => len,
                Scanned::Frame(f) | Scanned::Unknown(f) => f.bytes.len(),
            })
            .sum();
        assert_eq!(total, noise.len(), "every byte is accounted for");
    }
}
