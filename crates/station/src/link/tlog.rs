//! MAVLink telemetry logs (`.tlog`): a recorder and a tolerant reader.
//!
//! Format (what MAVProxy, Mission Planner, QGroundControl and pymavlink use):
//! a sequence of records, each an 8-byte **big-endian** timestamp in
//! microseconds since the Unix epoch followed by one raw MAVLink frame
//! (MAVLink 1 or 2, signed or not). There is no file header.
//!
//! The reader resynchronises after corruption (radio noise recorded by the
//! ground station, a torn write), counts what it skipped, never panics on a
//! truncated file, and refuses an input that holds no tlog record near its
//! start with an error saying what the file looks like instead.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;
use std::time::Duration;

use super::codec::{self, Check, MAX_FRAME_LEN, STX_V1, STX_V2};


// ---------------------------------------------------------------- writer --

/// Records frames into a tlog. Buffered; [`TlogWriter::flush_if_due`] flushes
/// at least once per `flush_every`, [`TlogWriter::finish`] on shutdown.
#[derive(Debug)]
pub struct TlogWriter<W: Write> {
    w: W,
    flush_every: Duration,
    last_flush: Option<Duration>,
    dirty: bool,
    frames: u64,
    bytes: u64,
}

impl TlogWriter<BufWriter<File>> {
    /// Open `path` for recording. An existing file is appended to, never
    /// truncated (tlog records concatenate).
    pub fn create(path: &Path) -> io::Result<Self> {
        let f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| {
                io::Error::new(
                    e.kind(),
                    format!("cannot open tlog {}: {e}", path.display()),
                )
            })?;
        Ok(Self::new(BufWriter::with_capacity(64 * 1024, f)))
    }
}

impl<W: Write> TlogWriter<W> {
    pub fn new(w: W) -> Self {
        Self {
            w,
            flush_every: Duration::from_secs(1),
            last_flush: None,
            dirty: false,
            frames: 0,
            bytes: 0,
        }
    }

    /// Change the periodic flush interval (default 1 s).
    pub fn with_flush_every(mut self, every: Duration) -> Self {
        self.flush_every = every;
        self
    }

    /// Append one record.
    pub fn write_frame(&mut self, t_unix_us: u64, frame: &[u8]) -> io::Result<()> {
        // One write per record: when the device is full, a buffered writer
        // either takes the whole record or none of it, so a failed write
        // never leaves a timestamp without its frame in the file.
        let mut rec = [0u8; 8 + 280];
        let n = 8 + frame.len();
        if n <= rec.len() {
            rec[..8].copy_from_slice(&t_unix_us.to_be_bytes());
            rec[8..n].copy_from_slice(frame);
            self.w.write_all(&rec[..n])?;
        } else {
            self.w.write_all(&[&t_unix_us.to_be_bytes()[..], frame].concat())?;
        }
        self.frames += 1;
        self.bytes += 8 + frame.len() as u64;
        self.dirty = true;
        Ok(())
    }

    /// Flush when `flush_every` has passed since the last flush (`now` is any
    /// monotonic clock). Returns whether it flushed.
    pub fn flush_if_due(&mut self, now: Duration) -> io::Result<bool> {
        let due = match self.last_flush {
            None => true,
            Some(t) => now.saturating_sub(t) >= self.flush_every,
        };
        if due && self.dirty {
            self.flush()?;
            self.last_flush = Some(now);
            return Ok(true);
        }
        if self.last_flush.is_none() {
            self.last_flush = Some(now);
        }
        Ok(false)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.w.flush()?;
        self.dirty = false;
        Ok(())
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Flush and return the inner writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.flush()?;
        Ok(self.w)
    }
}

// -------------------------------------------------------------- rotation --

/// When a recording starts a new file (`--tlog-rotate`, `[mavlink] tlog_rotate`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rotate {
    /// Before a record would take the file past this many bytes.
    Size(u64),
    /// Before a record stamped this long after the file's first record.
    Time(Duration),
}

impl Rotate {
    /// What [`Rotate::parse`] accepts.
    pub const EXPECTED: &'static str = "a size of at least 288 B (100MB, 512KiB, 2GB) or a time of at least 1 s (90s, 30min, 1h, 1d)";

    /// `100MB`, `512KiB`, `2GB` (B, kB, MB, GB decimal; KiB, MiB, GiB binary)
    /// or `90s`, `30min`, `1h`, `1d` (s, m/min, h, d). The error is
    /// "expected [`Rotate::EXPECTED`], found …".
    pub fn parse(s: &str) -> Result<Self, String> {
        let t = s.trim();
        let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let bad = || format!("expected {}, found {s:?}", Self::EXPECTED);
        let n: f64 = num.parse().map_err(|_| bad())?;
        let size = |m: f64| Rotate::Size((n * m) as u64);
        let time = |m: f64| Rotate::Time(Duration::from_secs_f64(n * m));
        let r = match unit.trim().to_ascii_lowercase().as_str() {
            "b" => size(1.0),
            "kb" => size(1e3),
            "mb" => size(1e6),
            "gb" => size(1e9),
            "kib" => size(1024.0),
            "mib" => size(1024.0 * 1024.0),
            "gib" => size(1024.0 * 1024.0 * 1024.0),
            "s" => time(1.0),
            "m" | "min" => time(60.0),
            "h" => time(3600.0),
            "d" => time(86_400.0),
            _ => return Err(bad()),
        };
        match r {
            // A file must hold at least one record of any size.
            // A file must hold at least one record of any size.
            Rotate::Size(b) if b < 8 + MAX_FRAME_LEN as u64 => Err(bad()),
            Rotate::Time(d) if d < Duration::from_secs(1) => Err(bad()),
            r => Ok(r),
        }
    }
}

impl std::fmt::Display for Rotate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rotate::Size(b) => write!(f, "{b}B"),
            Rotate::Time(d) => write!(f, "{}s", d.as_secs()),
        }
    }
}

/// The name a rotated file gets: `gs.tlog` → `gs.N.tlog` (`gs` → `gs.N`).
pub fn rotated_name(path: &Path, n: u64) -> std::path::PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}.{n}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{n}"),
    };
    path.with_file_name(name)
}

/// The files of a recording at `path`, oldest first: the rotated ones
/// (`gs.1.tlog`, `gs.2.tlog`, …) by number, then `path` itself if it exists.
pub fn recording_files(path: &Path) -> Vec<std::path::PathBuf> {
    let mut rotated: Vec<(u64, std::path::PathBuf)> = Vec::new();
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for e in entries.flatten() {
            let p = e.path();
            let Some(name) = p.file_name().map(|n| n.to_string_lossy().into_owned()) else { continue };
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let ext = path.extension().map(|x| format!(".{}", x.to_string_lossy())).unwrap_or_default();
            let n = name
                .strip_prefix(&format!("{stem}."))
                .and_then(|r| r.strip_suffix(ext.as_str()))
                .and_then(|n| n.parse::<u64>().ok());
            if let Some(n) = n {
                rotated.push((n, p));
            }
        }
    }
    rotated.sort();
    let mut out: Vec<_> = rotated.into_iter().map(|(_, p)| p).collect();
    if path.exists() {
        out.push(path.to_path_buf());
    }
    out
}

/// The GS's recorder: a [`TlogWriter`] on `path` that, with a [`Rotate`],
/// renames the file to the next `gs.N.tlog` and starts a new `path` between
/// two records — never inside one, so every file is a valid tlog and no
/// frame is lost (the rename and the reopen happen before the next record is
/// written; if either fails, recording goes on in the current file).
#[derive(Debug)]
pub struct TlogRecorder {
    path: std::path::PathBuf,
    w: TlogWriter<BufWriter<File>>,
    rotate: Option<Rotate>,
    /// Bytes in the current file and its first record's time.
    file_bytes: u64,
    file_t0_us: Option<u64>,
    next_n: u64,
    frames: u64,
    rotations: u64,
}

impl TlogRecorder {
    /// Open (append to) `path`; rotated files continue after the highest
    /// `gs.N.tlog` already there.
    pub fn create(path: &Path, rotate: Option<Rotate>) -> io::Result<Self> {
        let w = TlogWriter::create(path)?;
        let file_bytes = std::fs::metadata(path).map_or(0, |m| m.len());
        let next_n = recording_files(path)
            .iter()
            .filter(|p| p.as_path() != path)
            .count() as u64
            + 1;
        let mut next_n = next_n;
        while rotated_name(path, next_n).exists() {
            next_n += 1;
        }
        Ok(TlogRecorder { path: path.to_path_buf(), w, rotate, file_bytes, file_t0_us: None, next_n, frames: 0, rotations: 0 })
    }

    fn due(&self, t_unix_us: u64, len: u64) -> bool {
        match self.rotate {
            None => false,
            Some(Rotate::Size(max)) => self.file_bytes > 0 && self.file_bytes + len > max,
            Some(Rotate::Time(d)) => self.file_t0_us.is_some_and(|t0| t_unix_us.saturating_sub(t0) >= d.as_micros() as u64),
        }
    }

    fn rotate_now(&mut self) -> io::Result<()> {
        self.w.flush()?;
        let to = rotated_name(&self.path, self.next_n);
        std::fs::rename(&self.path, &to).map_err(|e| io::Error::new(e.kind(), format!("cannot rotate tlog {} to {}: {e}", self.path.display(), to.display())))?;
        // Renamed: from here a failure to reopen would lose frames, so fall
        // back to appending to the renamed file.
        match TlogWriter::create(&self.path) {
            Ok(w) => {
                let old = std::mem::replace(&mut self.w, w);
                drop(old.finish());
            }
            Err(e) => {
                if let Ok(back) = TlogWriter::create(&to) {
                    self.w = back;
                }
                return Err(e);
            }
        }
        tracing::info!(closed = %to.display(), frames = self.frames, "tlog rotated");
        self.next_n += 1;
        self.rotations += 1;
        self.file_bytes = 0;
        self.file_t0_us = None;
        Ok(())
    }

    /// Append one record (rotating first when due). A failed rotation is
    /// returned after the record was written to the current file.
    pub fn write_frame(&mut self, t_unix_us: u64, frame: &[u8]) -> io::Result<()> {
        let len = 8 + frame.len() as u64;
        let rotated = if self.due(t_unix_us, len) { self.rotate_now() } else { Ok(()) };
        if let Err(e) = rotated {
            // Keep recording; try again at the next record only after the
            // current file has grown (size) or another period (time).
            self.file_t0_us = Some(t_unix_us);
            self.file_bytes = 0;
            self.w.write_frame(t_unix_us, frame)?;
            self.frames += 1;
            self.file_bytes += len;
            return Err(e);
        }
        self.w.write_frame(t_unix_us, frame)?;
        self.frames += 1;
        self.file_bytes += len;
        self.file_t0_us.get_or_insert(t_unix_us);
        Ok(())
    }

    pub fn flush_if_due(&mut self, now: Duration) -> io::Result<bool> {
        self.w.flush_if_due(now)
    }

    /// Frames recorded, all files together.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Files closed by rotation.
    pub fn rotations(&self) -> u64 {
        self.rotations
    }

    pub fn finish(self) -> io::Result<()> {
        self.w.finish().map(|_| ())
    }
}

// ---------------------------------------------------------------- reader --

/// One message read from a tlog.
#[derive(Debug, Clone)]
pub struct TlogRecord {
    /// Record timestamp, µs since the Unix epoch.
    pub t_us: u64,
    pub header: MavHeader,
    pub version: MavlinkVersion,
    pub msg: MavMessage,
    /// The raw frame.
    pub raw: Vec<u8>,
}

/// What the reader saw (cumulative).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TlogStats {
    /// Records yielded (valid frame, decoded).
    pub messages: u64,
    /// Per message id of the records yielded.
    pub per_msg_id: BTreeMap<u32, u64>,
    /// Frames at a record position whose checksum failed (or whose MAVLink 2
    /// flags are unsupported).
    pub corrupt_frames: u64,
    /// Well-delimited records whose message id the common dialect does not
    /// know (e.g. ArduPilot-specific messages): skipped.
    pub unknown_frames: u64,
    /// CRC-valid frames the dialect could not decode (e.g. bad enum value).
    pub parse_errors: u64,
    /// Bytes skipped while resynchronising (besides skipped whole records).
    pub skipped_bytes: u64,
    /// Times the reader lost record alignment and searched for the next record.
    pub resyncs: u64,
    /// The file ended inside a record (bytes left over).
    pub truncated_tail_bytes: u64,
}

/// Why a tlog could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    #[error("cannot read tlog {path}: {source}")]
    Open {
        path: String,
        #[source]
        source: io::Error,
    },
    #[error("read error in tlog: {0}")]
    Io(#[from] io::Error),
    #[error(
        "not a tlog: no record (8-byte big-endian µs timestamp + MAVLink frame) in the first {searched} bytes{hint}"
    )]
    NotTlog { searched: usize, hint: &'static str },
}

/// Bytes searched for the first record before declaring the input not a tlog.
pub const SNIFF_LEN: usize = 64 * 1024;
/// Plausible record timestamps: 2000-01-01 .. 2100-01-01 UTC.
const TS_MIN_US: u64 = 946_684_800_000_000;
const TS_MAX_US: u64 = 4_102_444_800_000_000;
/// Lookahead needed to judge one record and the start of the next.
const LOOKAHEAD: usize = 8 + MAX_FRAME_LEN + 9;

fn plausible_ts(b: &[u8]) -> bool {
    b.get(..8)
        .and_then(|s| <[u8; 8]>::try_from(s).ok())
        .map(u64::from_be_bytes)
        .is_some_and(|t| (TS_MIN_US..TS_MAX_US).contains(&t))
}

/// Does a record plausibly start at `b[0]` (timestamp in range and a marker)?
fn plausible_record_start(b: &[u8]) -> bool {
    plausible_ts(b) && matches!(b.get(8), Some(&STX_V1) | Some(&STX_V2))
}

/// Iterator over the messages of a tlog; see the module docs.
pub struct TlogReader<R: Read> {
    src: R,
    buf: Vec<u8>,
    pos: usize,
    eof: bool,
    stats: TlogStats,
    done: bool,
}

impl TlogReader<io::BufReader<File>> {
    /// Open a tlog file.
    pub fn open(path: &Path) -> Result<Self, TlogError> {
        let f = File::open(path).map_err(|source| TlogError::Open {
            path: path.display().to_string(),
            source,
        })?;
        Self::new(io::BufReader::with_capacity(256 * 1024, f))
    }
}

impl<R: Read> TlogReader<R> {
    /// Wrap a reader; fails if the start of the input holds no tlog record.
    /// An empty input is a valid, empty tlog.
    pub fn new(src: R) -> Result<Self, TlogError> {
        let mut r = Self {
            src,
            buf: Vec::with_capacity(2 * SNIFF_LEN),
            pos: 0,
            eof: false,
            stats: TlogStats::default(),
            done: false,
        };
        r.fill(SNIFF_LEN + LOOKAHEAD)?;
        if r.buf.is_empty() {
            return Ok(r);
        }
        let limit = r.buf.len().min(SNIFF_LEN);
        let found = (0..limit).any(|off| r.strict_record_at(off));
        if !found {
            return Err(TlogError::NotTlog {
                searched: limit,
                hint: sniff_hint(&r.buf),
            });
        }
        Ok(r)
    }

    /// Counters so far (final once the iterator is exhausted).
    pub fn stats(&self) -> &TlogStats {
        &self.stats
    }

    /// Ensure at least `n` bytes from `pos` are buffered, unless at EOF.
    fn fill(&mut self, n: usize) -> io::Result<()> {
        if self.buf.len() - self.pos >= n || self.eof {
            return Ok(());
        }
        if self.pos > 0 {
            self.buf.drain(..self.pos);
            self.pos = 0;
        }
        let mut chunk = [0u8; 64 * 1024];
        while self.buf.len() < n && !self.eof {
            match self.src.read(&mut chunk) {
                Ok(0) => self.eof = true,
                Ok(k) => self.buf.extend_from_slice(&chunk[..k]),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    fn avail(&self) -> &[u8] {
        &self.buf[self.pos..]
    }

    /// A record at `off` (relative to `pos`) with a plausible timestamp and a
    /// CRC-valid frame of a known message.
    fn strict_record_at(&self, off: usize) -> bool {
        let b = &self.avail()[off..];
        plausible_ts(b) && matches!(codec::check_frame(&b[8..], 0), Check::Valid(_))
    }

    /// Skip forward from `pos + 1` to the next strictly valid record (or the
    /// end). Returns the number of bytes skipped.
    fn resync(&mut self) -> io::Result<u64> {
        self.stats.resyncs += 1;
        self.seek_next_record()
    }

    /// [`Self::resync`] without counting a resync.
    fn seek_next_record(&mut self) -> io::Result<u64> {
        let mut skipped = 0u64;
        self.pos += 1;
        skipped += 1;
        loop {
            self.fill(LOOKAHEAD)?;
            if self.avail().len() < 8 + 8 {
                // Not even a minimal record left.
                let rest = self.avail().len() as u64;
                self.pos = self.buf.len();
                return Ok(skipped + rest);
            }
            if plausible_record_start(self.avail()) && self.strict_record_at(0) {
                return Ok(skipped);
            }
            self.pos += 1;
            skipped += 1;
        }
    }

    fn next_record(&mut self) -> Result<Option<TlogRecord>, TlogError> {
        loop {
            self.fill(LOOKAHEAD)?;
            let avail = self.avail();
            if avail.is_empty() {
                return Ok(None);
            }
            if avail.len() < 9 {
                self.stats.truncated_tail_bytes += avail.len() as u64;
                self.pos = self.buf.len();
                return Ok(None);
            }
            if !plausible_ts(avail) {
                // Not at a record boundary: noise, or a torn record.
                let skipped = self.resync()?;
                self.stats.skipped_bytes += skipped;
                continue;
            }
            let t_us = u64::from_be_bytes(avail[..8].try_into().unwrap_or([0; 8]));
            let frame_buf = &avail[8..];
            match codec::check_frame(frame_buf, 0) {
                Check::Valid(f) => {
                    let len = 8 + f.bytes.len();
                    let parsed = f.parse();
                    let (header, version, raw) = (f.header(), f.version, f.bytes.to_vec());
                    let msg_id = f.msg_id;
                    self.pos += len;
                    match parsed {
                        Ok(msg) => {
                            self.stats.messages += 1;
                            *self.stats.per_msg_id.entry(msg_id).or_insert(0) += 1;
                            return Ok(Some(TlogRecord {
                                t_us,
                                header,
                                version,
                                msg,
                                raw,
                            }));
                        }
                        Err(e) => {
                            tracing::debug!(msg_id, error = %e, "undecodable frame in tlog");
                            self.stats.parse_errors += 1;
                        }
                    }
                }
                Check::Unknown(f) => {
                    let len = 8 + f.bytes.len();
                    let next = &avail[len..];
                    if next.is_empty() || plausible_record_start(next) {
                        self.stats.unknown_frames += 1;
                        self.pos += len;
                    } else {
                        // Record-shaped but not delimited: a corrupted frame.
                        self.stats.corrupt_frames += 1;
                        let skipped = self.resync()?;
                        self.stats.skipped_bytes += skipped;
                    }
                }
                Check::Invalid(codec::FrameError::Truncated) if self.eof => {
                    // Possibly a record torn by the end of the file; anything
                    // valid after it (a corrupted length byte) is still found.
                    let before = self.avail().len() as u64;
                    let skipped = self.seek_next_record()?;
                    if self.avail().is_empty() {
                        self.stats.truncated_tail_bytes += before;
                    } else {
                        self.stats.resyncs += 1;
                        self.stats.corrupt_frames += 1;
                        self.stats.skipped_bytes += skipped;
                    }
                }
                Check::Invalid(err) => {
                    let framed = matches!(
                        err,
                        codec::FrameError::BadCrc | codec::FrameError::UnsupportedFlags
                    );
                    let next_start = codec::frame_len_from_header(frame_buf).map(|l| 8 + l);
                    let aligned = next_start.is_some_and(|n| {
                        avail
                            .get(n..)
                            .is_some_and(|next| next.is_empty() || plausible_record_start(next))
                    });
                    if framed {
                        self.stats.corrupt_frames += 1;
                    }
                    match (framed && aligned, next_start) {
                        // A corrupt frame inside an intact record: skip the record.
                        (true, Some(n)) => self.pos += n,
                        _ => {
                            let skipped = self.resync()?;
                            self.stats.skipped_bytes += skipped;
                        }
                    }
                }
            }
        }
    }
}

impl<R: Read> Iterator for TlogReader<R> {
    type Item = Result<TlogRecord, TlogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_record() {
            Ok(Some(r)) => Some(Ok(r)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

fn sniff_hint(b: &[u8]) -> &'static str {
    if b.starts_with(&[0xA3, 0x95]) {
        return " (it looks like an ArduPilot DataFlash .bin log)";
    }
    if matches!(codec::check_frame(b, 0), Check::Valid(_)) {
        return " (it looks like a raw MAVLink stream without timestamps)";
    }
    let head = &b[..b.len().min(512)];
    if head
        .iter()
        .all(|&c| c.is_ascii_graphic() || c.is_ascii_whitespace())
    {
        return " (it looks like a text file)";
    }
    ""
}
