//! Byte stream → whole MAVLink frames (sans-I/O, for TCP and serial links): bytes in any chunking, each complete frame out as its own buffer, resync on junk, bounded buffer.
//!
//! A datagram is a whole number of frames; a stream is not: a frame may
//! arrive split over reads, and a radio adds noise between frames. The
//! framer holds the bytes of at most one incomplete frame. A candidate start
//! marker whose CRC fails is dropped one byte at a time (as the datagram
//! scanner does), so a frame hidden behind a corrupt length byte is found;
//! a frame of an unknown id counts only when a start marker follows it;
//! the dropped bytes come out as junk regions for [`LinkState`](super::LinkState)
//! to count as it counts a datagram's bad regions.
use super::codec::{self, Check, MAX_FRAME_LEN, STX_V1, STX_V2};

/// One piece of the stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Piece {
    /// A complete frame (CRC-valid, or of a message id the dialect does not
    /// know, so its CRC could not be checked).
    Frame(Vec<u8>),
    /// Bytes that formed no frame, in stream order (noise, a corrupt frame).
    Junk(Vec<u8>),
}

/// The stream framer (see the module docs).
#[derive(Debug, Default)]
pub struct Framer {
    buf: Vec<u8>,
    /// Junk collected in this push (reported before the next frame, at a
    /// frame's length, and at the end of the push).
    junk: Vec<u8>,
}

impl Framer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes held waiting for the rest of a frame (never above [`MAX_FRAME_LEN`]).
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Feed received bytes; returns the frames (and junk) they completed.
    pub fn push(&mut self, data: &[u8]) -> Vec<Piece> {
        let mut out = Vec::new();
        self.buf.extend_from_slice(data);
        let mut pos = 0;
        loop {
            let rest = &self.buf[pos..];
            let skip = rest.iter().position(|&b| b == STX_V1 || b == STX_V2).unwrap_or(rest.len());
            if skip > 0 {
                self.junk.extend_from_slice(&rest[..skip]);
                pos += skip;
                self.flush_junk_if_long(&mut out);
                continue;
            }
            if rest.is_empty() {
                break;
            }
            // A start marker: is the frame complete yet?
            match codec::frame_len_from_header(rest) {
                None => break, // header still incomplete
                Some(len) if rest.len() < len => {
                    // Incomplete frame: wait, unless its header is already
                    // impossible (unsupported flags) — then resync now.
                    if rest[0] == STX_V2 && rest.len() >= 3 && rest[2] & !codec::IFLAG_SIGNED != 0 {
                        self.junk.push(rest[0]);
                        pos += 1;
                        continue;
                    }
                    break;
                }
                Some(_) => {}
            }
            // An id the dialect lacks has no CRC to check: it is a frame only
            // if a start marker follows it (the datagram scanner's rule), or
            // a fake header in noise would swallow the real frames behind it.
            let found = match codec::check_frame(rest, 0) {
                Check::Valid(f) => Some(f.bytes.len()),
                Check::Unknown(f) => match rest.get(f.bytes.len()) {
                    None => break, // wait for the byte that decides
                    Some(&b) if b == STX_V1 || b == STX_V2 => Some(f.bytes.len()),
                    Some(_) => None,
                },
                Check::Invalid(_) => None,
            };
            match found {
                Some(n) => {
                    if !self.junk.is_empty() {
                        out.push(Piece::Junk(std::mem::take(&mut self.junk)));
                    }
                    out.push(Piece::Frame(rest[..n].to_vec()));
                    pos += n;
                }
                None => {
                    // Not a frame here: drop the marker, look again one byte on.
                    self.junk.push(rest[0]);
                    pos += 1;
                    self.flush_junk_if_long(&mut out);
                }
            }
        }
        self.buf.drain(..pos);
        // What precedes the held bytes can no longer become a frame.
        if !self.junk.is_empty() {
            out.push(Piece::Junk(std::mem::take(&mut self.junk)));
        }
        debug_assert!(self.buf.len() <= MAX_FRAME_LEN);
        out
    }

    /// Junk is reported at least once per frame length, so a stream of pure
    /// noise does not hold unbounded memory.
    fn flush_junk_if_long(&mut self, out: &mut Vec<Piece>) {
        if self.junk.len() >= MAX_FRAME_LEN {
            out.push(Piece::Junk(std::mem::take(&mut self.junk)));
        }
    }

    /// The connection ended: the held bytes are scanned as a datagram is
    /// (`codec::scan`: a frame cut short is junk, the frames behind its
    /// start marker are found, an unknown id's frame at the end counts).
    pub fn finish(&mut self) -> Vec<Piece> {
        let held = std::mem::take(&mut self.buf);
        let mut out = Vec::new();
        if !self.junk.is_empty() {
            out.push(Piece::Junk(std::mem::take(&mut self.junk)));
        }
        for item in codec::scan(&held) {
            out.push(match item {
                codec::Scanned::Frame(f) | codec::Scanned::Unknown(f) => Piece::Frame(f.bytes.to_vec()),
                codec::Scanned::Bad { offset, len, .. } => Piece::Junk(held[offset..offset + len].to_vec()),
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_at_most_one_frame() {
        let mut f = Framer::new();
        // A marker claiming a 255-byte payload, then nothing: held, bounded.
        let out = f.push(&[STX_V2, 255, 0, 0, 0]);
        assert!(out.is_empty());
        assert!(f.pending() <= MAX_FRAME_LEN);
        let out = f.push(&vec![0x55; 2000]);
        assert!(f.pending() <= MAX_FRAME_LEN, "{}", f.pending());
        let junk: usize = out.iter().map(|p| match p { Piece::Junk(j) => j.len(), Piece::Frame(_) => 0 }).sum();
        assert!(junk > 1000, "junk reported: {junk}");
    }
}
