//! Datagram protocol between the ground station and an array front end (simulator process or hardware).
//! Specification: `docs/frontend-protocol.md`.
//!
//! Binary, little-endian, one message per UDP datagram, 16-byte versioned
//! header. Binary rather than JSON because a block's batch is large (289
//! beams × (u, v) every 10 ms, or 289 × 64 explicit phase codes) and must be
//! encoded, sent and parsed well inside a 10 ms pilot block; floats travel
//! bit-exact. [`decode`] is bounds-checked throughout and never panics: any
//! byte string is either a valid [`Packet`] or a [`DecodeError`]. [`encode`]
//! refuses exactly what [`decode`] would refuse.

use uavbeam_core::vehicle::VehicleKey;

/// `"UBFE"`.
pub const MAGIC: [u8; 4] = *b"UBFE";
/// Protocol version implemented here.
pub const VERSION: u8 = 1;
pub const HEADER_LEN: usize = 16;
/// Largest UDP payload over IPv4.
pub const MAX_DATAGRAM: usize = 65_507;
/// Most beams in one measurement batch.
pub const MAX_BEAMS: usize = 4096;
/// Most array elements for explicit phase codes.
pub const MAX_ELEMENTS: usize = 4096;
/// Longest error message, bytes.
pub const MAX_ERROR_MESSAGE: usize = 1024;

const KIND_MEASURE: u8 = 1;
const KIND_MEASURE_REPLY: u8 = 2;
const KIND_STEER: u8 = 3;
const KIND_STEER_ACK: u8 = 4;
const KIND_ERROR: u8 = 0x7F;

const MODE_IDEAL: u8 = 0;
const MODE_QUANTISED: u8 = 1;
const MODE_CODES: u8 = 2;
const MODE_PER_AXIS: u8 = 3;

const ACK_HAS_GAIN: u8 = 0x01;
const ACK_HAS_SE: u8 = 0x02;

/// How the front end realises a beam.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Phase {
    /// Exact (unquantised) phases of the steering vector (hybrid / digital).
    Ideal,
    /// The steering vector's phases rounded to `bits` bits (analog shifters).
    Quantised { bits: u8 },
    /// Each axis's progressive phases rounded to `bits` bits, the element
    /// phase their sum: w = w_x ⊗ w_y (the pilot codebook's beams).
    PerAxis { bits: u8 },
    /// Explicit per-element phase codes `0..2^bits`, `n_elements` per beam,
    /// beam-major, element order n = ix·ny + iy; the (u, v) are nominal.
    Codes {
        bits: u8,
        n_elements: u16,
        codes: Vec<u8>,
    },
}

/// A beam direction (u, v) in the array frame, as the wire carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Direction {
    pub u: f64,
    pub v: f64,
}

/// Measure a batch of pilot beams.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasureRequest {
    pub vehicle: VehicleKey,
    /// Pilot-block index.
    pub k: u64,
    pub phase: Phase,
    pub beams: Vec<Direction>,
}

/// Magnitudes |r| of a measured batch, in request order.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasureReply {
    pub vehicle: VehicleKey,
    /// Start of the batch measurement, µs since the Unix epoch.
    pub t_meas_us: u64,
    /// How long the batch took, µs.
    pub duration_us: u32,
    pub magnitudes: Vec<f64>,
}

/// Steer the data beam.
#[derive(Debug, Clone, PartialEq)]
pub struct SteerRequest {
    pub vehicle: VehicleKey,
    pub k: u64,
    pub phase: Phase,
    pub beam: Direction,
}

/// The data beam is set; a simulator also reports what it achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerAck {
    pub vehicle: VehicleKey,
    /// When the beam was applied, µs since the Unix epoch.
    pub t_us: u64,
    /// Normalised beamforming gain achieved against the truth.
    pub gain: Option<f64>,
    /// Spectral efficiency achieved, bit/s/Hz.
    pub se: Option<f64>,
}

/// Error codes of an [`ErrorReply`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCode {
    /// The request did not decode.
    Malformed,
    /// The request's protocol version is not supported.
    UnsupportedVersion,
    /// The front end knows no such vehicle.
    UnknownVehicle,
    /// More beams or elements than the front end handles.
    TooLarge,
    /// Not now (e.g. hardware busy); retry next block.
    Busy,
    Internal,
    /// A code from a newer peer.
    Other(u16),
}

impl ErrorCode {
    fn to_u16(self) -> u16 {
        match self {
            Self::Malformed => 1,
            Self::UnsupportedVersion => 2,
            Self::UnknownVehicle => 3,
            Self::TooLarge => 4,
            Self::Busy => 5,
            Self::Internal => 6,
            Self::Other(c) => c,
        }
    }
    fn from_u16(c: u16) -> Self {
        match c {
            1 => Self::Malformed,
            2 => Self::UnsupportedVersion,
            3 => Self::UnknownVehicle,
            4 => Self::TooLarge,
            5 => Self::Busy,
            6 => Self::Internal,
            c => Self::Other(c),
        }
    }
}

/// A request failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ErrorReply {
    pub code: ErrorCode,
    pub message: String,
}

/// Message bodies.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    Measure(MeasureRequest),
    MeasureReply(MeasureReply),
    Steer(SteerRequest),
    SteerAck(SteerAck),
    Error(ErrorReply),
}

/// One datagram: a request id (echoed by the reply) and a body.
#[derive(Debug, Clone, PartialEq)]
pub struct Packet {
    pub request_id: u32,
    pub body: Body,
}

/// Why a datagram was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("datagram too short: {len} bytes, need {need}")]
    TooShort { len: usize, need: usize },
    #[error("bad magic (not a uavbeam front-end datagram)")]
    BadMagic,
    #[error("unsupported protocol version {0} (this side speaks {VERSION})")]
    UnsupportedVersion(u8),
    #[error("unknown message kind {0}")]
    UnknownKind(u8),
    #[error("body length field says {declared} bytes, datagram carries {actual}")]
    LengthMismatch { declared: usize, actual: usize },
    #[error("invalid {field}: {why}")]
    Invalid { field: &'static str, why: String },
}

/// Why a packet could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    #[error("invalid {field}: {why}")]
    Invalid { field: &'static str, why: String },
    #[error("encoded datagram would be {0} bytes (max {MAX_DATAGRAM})")]
    TooLarge(usize),
}

fn invalid(field: &'static str, why: impl Into<String>) -> DecodeError {
    DecodeError::Invalid {
        field,
        why: why.into(),
    }
}

impl From<DecodeError> for EncodeError {
    fn from(e: DecodeError) -> Self {
        match e {
            DecodeError::Invalid { field, why } => Self::Invalid { field, why },
            other => Self::Invalid {
                field: "packet",
                why: other.to_string(),
            },
        }
    }
}

// ---------------------------------------------------------- validation --

fn check_uv(field: &'static str, b: &Direction) -> Result<(), DecodeError> {
    for (x, name) in [(b.u, "u"), (b.v, "v")] {
        if !x.is_finite() || x.abs() > 1.0 {
            return Err(invalid(
                field,
                format!("{name} = {x} is not a finite value in [-1, 1]"),
            ));
        }
    }
    Ok(())
}

fn check_phase(phase: &Phase, n_beams: usize) -> Result<(), DecodeError> {
    let bits_ok = |bits: u8| (1..=8).contains(&bits);
    match phase {
        Phase::Ideal => Ok(()),
        Phase::Quantised { bits } | Phase::PerAxis { bits } if bits_ok(*bits) => Ok(()),
        Phase::Codes {
            bits,
            n_elements,
            codes,
        } if bits_ok(*bits) => {
            let n = usize::from(*n_elements);
            if n == 0 || n > MAX_ELEMENTS {
                return Err(invalid(
                    "n_elements",
                    format!("{n} not in 1..={MAX_ELEMENTS}"),
                ));
            }
            if codes.len() != n * n_beams {
                return Err(invalid(
                    "phase_codes",
                    format!("{} codes for {n_beams} beams × {n} elements", codes.len()),
                ));
            }
            let limit = 1u16 << bits;
            if let Some(c) = codes.iter().find(|&&c| u16::from(c) >= limit) {
                return Err(invalid("phase_codes", format!("code {c} ≥ 2^{bits}")));
            }
            Ok(())
        }
        Phase::Quantised { bits } | Phase::PerAxis { bits } | Phase::Codes { bits, .. } => {
            Err(invalid("phase_bits", format!("{bits} not in 1..=8")))
        }
    }
}

fn check_nonneg(field: &'static str, x: f64) -> Result<(), DecodeError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("{x} is not a finite value ≥ 0")))
    }
}

fn check_body(body: &Body) -> Result<(), DecodeError> {
    match body {
        Body::Measure(m) => {
            if m.beams.is_empty() || m.beams.len() > MAX_BEAMS {
                return Err(invalid(
                    "n_beams",
                    format!("{} not in 1..={MAX_BEAMS}", m.beams.len()),
                ));
            }
            m.beams.iter().try_for_each(|b| check_uv("beam", b))?;
            check_phase(&m.phase, m.beams.len())
        }
        Body::MeasureReply(r) => {
            if r.magnitudes.is_empty() || r.magnitudes.len() > MAX_BEAMS {
                return Err(invalid(
                    "n_beams",
                    format!("{} not in 1..={MAX_BEAMS}", r.magnitudes.len()),
                ));
            }
            r.magnitudes
                .iter()
                .try_for_each(|&x| check_nonneg("magnitude", x))
        }
        Body::Steer(s) => {
            check_uv("beam", &s.beam)?;
            check_phase(&s.phase, 1)
        }
        Body::SteerAck(a) => {
            if let Some(g) = a.gain {
                check_nonneg("gain", g)?;
            }
            if let Some(se) = a.se {
                check_nonneg("se", se)?;
            }
            Ok(())
        }
        Body::Error(e) => {
            if e.message.len() > MAX_ERROR_MESSAGE {
                return Err(invalid(
                    "message",
                    format!("{} bytes > {MAX_ERROR_MESSAGE}", e.message.len()),
                ));
            }
            Ok(())
        }
    }
}

// ------------------------------------------------------------ encoding --

fn phase_header(p: &Phase) -> (u8, u8, u16) {
    match p {
        Phase::Ideal => (MODE_IDEAL, 0, 0),
        Phase::Quantised { bits } => (MODE_QUANTISED, *bits, 0),
        Phase::PerAxis { bits } => (MODE_PER_AXIS, *bits, 0),
        Phase::Codes {
            bits, n_elements, ..
        } => (MODE_CODES, *bits, *n_elements),
    }
}

/// Encode a packet into one datagram.
pub fn encode(p: &Packet) -> Result<Vec<u8>, EncodeError> {
    check_body(&p.body)?;
    let mut b = Vec::with_capacity(256);
    let kind = match &p.body {
        Body::Measure(_) => KIND_MEASURE,
        Body::MeasureReply(_) => KIND_MEASURE_REPLY,
        Body::Steer(_) => KIND_STEER,
        Body::SteerAck(_) => KIND_STEER_ACK,
        Body::Error(_) => KIND_ERROR,
    };
    b.extend_from_slice(&MAGIC);
    b.push(VERSION);
    b.push(kind);
    b.extend_from_slice(&0u16.to_le_bytes());
    b.extend_from_slice(&p.request_id.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes()); // body length, patched below
    match &p.body {
        Body::Measure(m) => {
            let (mode, bits, n_el) = phase_header(&m.phase);
            b.extend_from_slice(&[m.vehicle.sysid, m.vehicle.compid, mode, bits]);
            b.extend_from_slice(&(m.beams.len() as u16).to_le_bytes());
            b.extend_from_slice(&n_el.to_le_bytes());
            b.extend_from_slice(&m.k.to_le_bytes());
            for beam in &m.beams {
                b.extend_from_slice(&beam.u.to_le_bytes());
                b.extend_from_slice(&beam.v.to_le_bytes());
            }
            if let Phase::Codes { codes, .. } = &m.phase {
                b.extend_from_slice(codes);
            }
        }
        Body::MeasureReply(r) => {
            b.extend_from_slice(&[r.vehicle.sysid, r.vehicle.compid]);
            b.extend_from_slice(&(r.magnitudes.len() as u16).to_le_bytes());
            b.extend_from_slice(&r.duration_us.to_le_bytes());
            b.extend_from_slice(&r.t_meas_us.to_le_bytes());
            for m in &r.magnitudes {
                b.extend_from_slice(&m.to_le_bytes());
            }
        }
        Body::Steer(s) => {
            let (mode, bits, n_el) = phase_header(&s.phase);
            b.extend_from_slice(&[s.vehicle.sysid, s.vehicle.compid, mode, bits]);
            b.extend_from_slice(&n_el.to_le_bytes());
            b.extend_from_slice(&0u16.to_le_bytes());
            b.extend_from_slice(&s.k.to_le_bytes());
            b.extend_from_slice(&s.beam.u.to_le_bytes());
            b.extend_from_slice(&s.beam.v.to_le_bytes());
            if let Phase::Codes { codes, .. } = &s.phase {
                b.extend_from_slice(codes);
            }
        }
        Body::SteerAck(a) => {
            let flags = if a.gain.is_some() { ACK_HAS_GAIN } else { 0 }
                | if a.se.is_some() { ACK_HAS_SE } else { 0 };
            b.extend_from_slice(&[a.vehicle.sysid, a.vehicle.compid, flags, 0]);
            b.extend_from_slice(&0u32.to_le_bytes());
            b.extend_from_slice(&a.t_us.to_le_bytes());
            b.extend_from_slice(&a.gain.unwrap_or(0.0).to_le_bytes());
            b.extend_from_slice(&a.se.unwrap_or(0.0).to_le_bytes());
        }
        Body::Error(e) => {
            b.extend_from_slice(&e.code.to_u16().to_le_bytes());
            b.extend_from_slice(&(e.message.len() as u16).to_le_bytes());
            b.extend_from_slice(e.message.as_bytes());
        }
    }
    if b.len() > MAX_DATAGRAM {
        return Err(EncodeError::TooLarge(b.len()));
    }
    let body_len = (b.len() - HEADER_LEN) as u32;
    b[12..16].copy_from_slice(&body_len.to_le_bytes());
    Ok(b)
}

// ------------------------------------------------------------ decoding --

/// Bounds-checked little-endian reader.
struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], DecodeError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.b.len());
        match end {
            Some(end) => {
                let s = &self.b[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(invalid(
                field,
                format!("body ends early (need {n} more bytes)"),
            )),
        }
    }
    fn arr<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], DecodeError> {
        let s = self.take(N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, DecodeError> {
        Ok(self.arr::<1>(field)?[0])
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.arr(field)?))
    }
    fn u32(&mut self, field: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.arr(field)?))
    }
    fn u64(&mut self, field: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.arr(field)?))
    }
    fn f64(&mut self, field: &'static str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.arr(field)?))
    }
    fn zero<const N: usize>(&mut self, field: &'static str) -> Result<(), DecodeError> {
        if self.arr::<N>(field)?.iter().any(|&x| x != 0) {
            return Err(invalid(field, "reserved bytes must be zero"));
        }
        Ok(())
    }
    fn vehicle(&mut self) -> Result<VehicleKey, DecodeError> {
        Ok(VehicleKey {
            sysid: self.u8("sysid")?,
            compid: self.u8("compid")?,
        })
    }
    fn finish(&self) -> Result<(), DecodeError> {
        if self.pos != self.b.len() {
            return Err(invalid(
                "body",
                format!("{} trailing bytes", self.b.len() - self.pos),
            ));
        }
        Ok(())
    }
}

fn phase_from(
    mode: u8,
    bits: u8,
    n_el: u16,
    n_beams: usize,
    r: &mut Reader<'_>,
) -> Result<Phase, DecodeError> {
    match mode {
        MODE_IDEAL if bits == 0 && n_el == 0 => Ok(Phase::Ideal),
        MODE_IDEAL => Err(invalid(
            "phase_bits",
            "must be 0 (and n_elements 0) for ideal phases",
        )),
        MODE_QUANTISED if n_el == 0 => Ok(Phase::Quantised { bits }),
        MODE_QUANTISED => Err(invalid("n_elements", "must be 0 for quantised phases")),
        MODE_PER_AXIS if n_el == 0 => Ok(Phase::PerAxis { bits }),
        MODE_PER_AXIS => Err(invalid("n_elements", "must be 0 for per-axis phases")),
        MODE_CODES => {
            let n = usize::from(n_el)
                .checked_mul(n_beams)
                .filter(|&n| n <= MAX_DATAGRAM)
                .ok_or_else(|| invalid("phase_codes", "too many codes"))?;
            Ok(Phase::Codes {
                bits,
                n_elements: n_el,
                codes: r.take(n, "phase_codes")?.to_vec(),
            })
        }
        m => Err(invalid("phase_mode", format!("unknown mode {m}"))),
    }
}

/// Decode one datagram: the header, then the body of its kind.
pub fn decode(d: &[u8]) -> Result<Packet, DecodeError> {
    let (kind, request_id) = decode_header(d)?;
    let mut r = Reader {
        b: &d[HEADER_LEN..],
        pos: 0,
    };
    let body = match kind {
        KIND_MEASURE => decode_measure(&mut r)?,
        KIND_MEASURE_REPLY => decode_measure_reply(&mut r)?,
        KIND_STEER => decode_steer(&mut r)?,
        KIND_STEER_ACK => decode_steer_ack(&mut r)?,
        _ => decode_error(&mut r)?,
    };
    r.finish()?;
    check_body(&body)?;
    Ok(Packet { request_id, body })
}

/// The header's checks: length, magic, version, a known kind, zero flags and
/// the declared body length; its kind and request id.
fn decode_header(d: &[u8]) -> Result<(u8, u32), DecodeError> {
    if d.len() < HEADER_LEN {
        return Err(DecodeError::TooShort {
            len: d.len(),
            need: HEADER_LEN,
        });
    }
    if d[..4] != MAGIC {
        return Err(DecodeError::BadMagic);
    }
    if d[4] != VERSION {
        return Err(DecodeError::UnsupportedVersion(d[4]));
    }
    let kind = d[5];
    if !matches!(
        kind,
        KIND_MEASURE | KIND_MEASURE_REPLY | KIND_STEER | KIND_STEER_ACK | KIND_ERROR
    ) {
        return Err(DecodeError::UnknownKind(kind));
    }
    if d[6] != 0 || d[7] != 0 {
        return Err(invalid("flags", "must be zero in version 1"));
    }
    let request_id = u32::from_le_bytes([d[8], d[9], d[10], d[11]]);
    let declared = u32::from_le_bytes([d[12], d[13], d[14], d[15]]) as usize;
    let actual = d.len() - HEADER_LEN;
    if declared != actual {
        return Err(DecodeError::LengthMismatch { declared, actual });
    }
    Ok((kind, request_id))
}

/// A beam count of a measure request or reply: 1..=MAX_BEAMS.
fn beam_count(n: usize) -> Result<usize, DecodeError> {
    if n == 0 || n > MAX_BEAMS {
        return Err(invalid("n_beams", format!("{n} not in 1..={MAX_BEAMS}")));
    }
    Ok(n)
}

fn decode_direction(r: &mut Reader<'_>) -> Result<Direction, DecodeError> {
    Ok(Direction {
        u: r.f64("beam")?,
        v: r.f64("beam")?,
    })
}

fn decode_measure(r: &mut Reader<'_>) -> Result<Body, DecodeError> {
    let vehicle = r.vehicle()?;
    let (mode, bits) = (r.u8("phase_mode")?, r.u8("phase_bits")?);
    let n_beams = usize::from(r.u16("n_beams")?);
    let n_el = r.u16("n_elements")?;
    let k = r.u64("k")?;
    let n_beams = beam_count(n_beams)?;
    let beams = (0..n_beams).map(|_| decode_direction(r)).collect::<Result<Vec<_>, _>>()?;
    let phase = phase_from(mode, bits, n_el, n_beams, r)?;
    Ok(Body::Measure(MeasureRequest {
        vehicle,
        k,
        phase,
        beams,
    }))
}

fn decode_measure_reply(r: &mut Reader<'_>) -> Result<Body, DecodeError> {
    let vehicle = r.vehicle()?;
    let n = usize::from(r.u16("n_beams")?);
    let duration_us = r.u32("duration_us")?;
    let t_meas_us = r.u64("t_meas_us")?;
    let n = beam_count(n)?;
    let magnitudes = (0..n).map(|_| r.f64("magnitude")).collect::<Result<Vec<_>, _>>()?;
    Ok(Body::MeasureReply(MeasureReply {
        vehicle,
        t_meas_us,
        duration_us,
        magnitudes,
    }))
}

fn decode_steer(r: &mut Reader<'_>) -> Result<Body, DecodeError> {
    let vehicle = r.vehicle()?;
    let (mode, bits) = (r.u8("phase_mode")?, r.u8("phase_bits")?);
    let n_el = r.u16("n_elements")?;
    r.zero::<2>("reserved")?;
    let k = r.u64("k")?;
    let beam = decode_direction(r)?;
    let phase = phase_from(mode, bits, n_el, 1, r)?;
    Ok(Body::Steer(SteerRequest {
        vehicle,
        k,
        phase,
        beam,
    }))
}

fn decode_steer_ack(r: &mut Reader<'_>) -> Result<Body, DecodeError> {
    let vehicle = r.vehicle()?;
    let flags = r.u8("ack_flags")?;
    if flags & !(ACK_HAS_GAIN | ACK_HAS_SE) != 0 {
        return Err(invalid("ack_flags", format!("unknown bits {flags:#04x}")));
    }
    r.zero::<1>("reserved")?;
    r.zero::<4>("reserved")?;
    let t_us = r.u64("t_us")?;
    let (gain, se) = (r.f64("gain")?, r.f64("se")?);
    // Absent values are sent as +0.0 (one encoding per message).
    if (flags & ACK_HAS_GAIN == 0 && gain.to_bits() != 0)
        || (flags & ACK_HAS_SE == 0 && se.to_bits() != 0)
    {
        return Err(invalid(
            "ack_flags",
            "a value marked absent must be sent as 0.0",
        ));
    }
    Ok(Body::SteerAck(SteerAck {
        vehicle,
        t_us,
        gain: (flags & ACK_HAS_GAIN != 0).then_some(gain),
        se: (flags & ACK_HAS_SE != 0).then_some(se),
    }))
}

fn decode_error(r: &mut Reader<'_>) -> Result<Body, DecodeError> {
    let code = ErrorCode::from_u16(r.u16("error_code")?);
    let len = usize::from(r.u16("message_len")?);
    let bytes = r.take(len, "message")?;
    let message = std::str::from_utf8(bytes)
        .map_err(|_| invalid("message", "not UTF-8"))?
        .to_string();
    Ok(Body::Error(ErrorReply { code, message }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const V: VehicleKey = VehicleKey {
        sysid: 1,
        compid: 1,
    };

    fn samples() -> Vec<Packet> {
        let beams: Vec<Direction> = (0..289)
            .map(|i| Direction {
                u: -0.25 + (i % 17) as f64 / 32.0,
                v: 0.1 + (i / 17) as f64 / 64.0,
            })
            .collect();
        vec![
            Packet {
                request_id: 1,
                body: Body::Measure(MeasureRequest {
                    vehicle: V,
                    k: 7,
                    phase: Phase::Quantised { bits: 6 },
                    beams: beams.clone(),
                }),
            },
            Packet {
                request_id: 2,
                body: Body::Measure(MeasureRequest {
                    vehicle: V,
                    k: 8,
                    phase: Phase::Ideal,
                    beams: vec![Direction { u: 0.15, v: 0.0868 }],
                }),
            },
            Packet {
                request_id: 3,
                body: Body::Measure(MeasureRequest {
                    vehicle: V,
                    k: 9,
                    phase: Phase::Codes {
                        bits: 6,
                        n_elements: 64,
                        codes: (0..2 * 64).map(|i| (i % 64) as u8).collect(),
                    },
                    beams: beams[..2].to_vec(),
                }),
            },
            Packet {
                request_id: 1,
                body: Body::MeasureReply(MeasureReply {
                    vehicle: V,
                    t_meas_us: 1_700_000_000_000_001,
                    duration_us: 900,
                    magnitudes: (0..289).map(|i| i as f64 * 0.1).collect(),
                }),
            },
            Packet {
                request_id: 4,
                body: Body::Steer(SteerRequest {
                    vehicle: V,
                    k: 9,
                    phase: Phase::Ideal,
                    beam: Direction {
                        u: 0.1504,
                        v: -0.0868,
                    },
                }),
            },
            Packet {
                request_id: 4,
                body: Body::SteerAck(SteerAck {
                    vehicle: V,
                    t_us: 5,
                    gain: Some(0.97),
                    se: None,
                }),
            },
            Packet {
                request_id: 5,
                body: Body::Error(ErrorReply {
                    code: ErrorCode::UnknownVehicle,
                    message: "no vehicle 1/1".into(),
                }),
            },
        ]
    }

    #[test]
    fn round_trip_and_layout() {
        for p in samples() {
            let d = encode(&p).expect("encode");
            assert_eq!(&d[..4], b"UBFE");
            assert_eq!(d[4], VERSION);
            assert_eq!(
                u32::from_le_bytes([d[12], d[13], d[14], d[15]]) as usize,
                d.len() - HEADER_LEN
            );
            assert_eq!(decode(&d).expect("decode"), p);
        }
        // 289 beams: 16 + 16 + 289 × 16 bytes.
        let d = encode(&samples()[0]).expect("encode");
        assert_eq!(d.len(), 16 + 16 + 289 * 16);
        assert_eq!(&d[16..20], &[1, 1, MODE_QUANTISED, 6]);
    }

    #[test]
    fn refuses_bad_datagrams_with_reasons() {
        let good = encode(&samples()[0]).expect("encode");
        assert!(matches!(
            decode(&good[..10]),
            Err(DecodeError::TooShort { .. })
        ));
        let mut v = good.clone();
        v[4] = 2;
        assert_eq!(decode(&v), Err(DecodeError::UnsupportedVersion(2)));
        let mut v = good.clone();
        v[0] = b'X';
        assert_eq!(decode(&v), Err(DecodeError::BadMagic));
        let mut v = good.clone();
        v[5] = 9;
        assert_eq!(decode(&v), Err(DecodeError::UnknownKind(9)));
        assert!(matches!(
            decode(&good[..good.len() - 1]),
            Err(DecodeError::LengthMismatch { .. })
        ));
        // A NaN beam.
        let mut v = good.clone();
        v[32..40].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(matches!(
            decode(&v),
            Err(DecodeError::Invalid { field: "beam", .. })
        ));
        // Bits out of range.
        let mut v = good.clone();
        v[19] = 9;
        assert!(matches!(
            decode(&v),
            Err(DecodeError::Invalid {
                field: "phase_bits",
                ..
            })
        ));
        // Encode refuses what decode would refuse.
        let bad = Packet {
            request_id: 0,
            body: Body::Measure(MeasureRequest {
                vehicle: V,
                k: 0,
                phase: Phase::Ideal,
                beams: vec![],
            }),
        };
        assert!(matches!(
            encode(&bad),
            Err(EncodeError::Invalid {
                field: "n_beams",
                ..
            })
        ));
        let codes = Packet {
            request_id: 0,
            body: Body::Steer(SteerRequest {
                vehicle: V,
                k: 0,
                phase: Phase::Codes {
                    bits: 2,
                    n_elements: 2,
                    codes: vec![0, 4],
                },
                beam: Direction { u: 0.0, v: 0.0 },
            }),
        };
        assert!(matches!(
            encode(&codes),
            Err(EncodeError::Invalid {
                field: "phase_codes",
                ..
            })
        ));
        let huge = Packet {
            request_id: 0,
            body: Body::Measure(MeasureRequest {
                vehicle: V,
                k: 0,
                phase: Phase::Codes {
                    bits: 6,
                    n_elements: 64,
                    codes: vec![0; 2000 * 64],
                },
                beams: vec![Direction { u: 0.0, v: 0.0 }; 2000],
            }),
        };
        assert!(matches!(encode(&huge), Err(EncodeError::TooLarge(_))));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

        #[test]
        fn garbage_never_panics(d in proptest::collection::vec(any::<u8>(), 0..600)) {
            let _ = decode(&d);
        }

        #[test]
        fn damaged_valid_datagrams_never_panic(i in 0usize..7, flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8), cut in any::<usize>()) {
            let mut d = encode(&samples()[i]).expect("encode");
            for (at, x) in flips {
                let n = d.len();
                d[at % n] ^= x;
            }
            let n = d.len();
            d.truncate(cut % (n + 1));
            if let Ok(p) = decode(&d) {
                // Whatever decodes re-encodes to the same bytes.
                prop_assert_eq!(encode(&p).expect("re-encode"), d);
            }
        }
    }
}
