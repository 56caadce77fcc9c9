//! The sweeps file (docs/sweeps.md): a CSV of samples — time, the UAV's fix (ENU or geodetic), optional speed and attitude, every codebook beam's measured power — parsed with the line and column of every error.
use std::collections::BTreeMap;
use uavbeam_core::geodesy::{Geodetic, LocalFrame};

/// One sample: the fix and every beam's measured power (linear).
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// The fix relative to the array's reference element (ENU, m).
    pub pos_enu: [f64; 3],
    pub speed_mps: Option<f64>,
    pub heading_deg: Option<f64>,
    pub pitch_deg: Option<f64>,
    pub roll_deg: Option<f64>,
    /// Measured power of beam k (0-based; `p_{k+1}` in the file), linear.
    pub power: Vec<f64>,
}

/// A parsed sweeps file.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    pub samples: Vec<Sample>,
    pub beams: usize,
    /// Header columns the format does not know (ignored).
    pub ignored_columns: Vec<String>,
    /// Rows skipped (with `skip_bad_rows`), per reason.
    pub skipped: BTreeMap<String, usize>,
}

/// How to read a file.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Sample rate when the file has no `t_s` column (Hz).
    pub rate_hz: Option<f64>,
    /// The array's reference element, for `lat_deg,lon_deg,alt_m` fixes.
    pub site: Option<Geodetic>,
    /// Skip bad rows and count them instead of stopping at the first.
    pub skip_bad_rows: bool,
    /// The codebook's beam count (the power columns must match it).
    pub beams: usize,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FormatError {
    #[error("{file}: {msg}")]
    Header { file: String, msg: String },
    #[error("{file}:{line}:{column}: {msg}")]
    Row { file: String, line: u64, column: usize, msg: String },
    #[error("{file}: {msg}")]
    Io { file: String, msg: String },
}

#[derive(Debug, Clone, Copy)]
enum PosForm {
    Enu([usize; 3]),
    Geo([usize; 3]),
}

#[derive(Debug, Clone)]
struct Layout {
    t: Option<usize>,
    pos: PosForm,
    speed: Option<usize>,
    heading: Option<usize>,
    pitch: Option<usize>,
    roll: Option<usize>,
    power: Vec<usize>,
    db: bool,
    width: usize,
}

fn header_err(file: &str, msg: impl Into<String>) -> FormatError {
    FormatError::Header { file: file.to_string(), msg: msg.into() }
}

/// The power columns of one form (`p_` or `pdb_`): column index per beam,
/// 1…K each exactly once.
fn power_columns(file: &str, names: &[String], prefix: &str) -> Result<Option<Vec<usize>>, FormatError> {
    let mut found: BTreeMap<usize, usize> = BTreeMap::new();
    for (col, name) in names.iter().enumerate() {
        let Some(rest) = name.strip_prefix(prefix) else { continue };
        let Ok(k) = rest.parse::<usize>() else { continue };
        if k == 0 || found.insert(k, col).is_some() {
            return Err(header_err(file, format!("power column {name} is 0 or repeated")));
        }
    }
    if found.is_empty() {
        return Ok(None);
    }
    let k = found.len();
    if found.keys().next_back() != Some(&k) {
        return Err(header_err(file, format!("power columns {prefix}1…{prefix}{k} are not contiguous")));
    }
    Ok(Some(found.into_values().collect()))
}

fn layout(file: &str, names: &[String], opts: &ReadOptions) -> Result<(Layout, Vec<String>), FormatError> {
    let col = |n: &str| names.iter().position(|c| c == n);
    let trio = |a: &str, b: &str, c: &str| -> Result<Option<[usize; 3]>, FormatError> {
        match (col(a), col(b), col(c)) {
            (Some(x), Some(y), Some(z)) => Ok(Some([x, y, z])),
            (None, None, None) => Ok(None),
            _ => Err(header_err(file, format!("a position needs all of {a},{b},{c}"))),
        }
    };
    let pos = match (trio("east_m", "north_m", "up_m")?, trio("lat_deg", "lon_deg", "alt_m")?) {
        (Some(e), None) => PosForm::Enu(e),
        (None, Some(g)) => {
            if opts.site.is_none() {
                return Err(header_err(file, "lat_deg,lon_deg,alt_m fixes need the array's site (--site LAT,LON,ALT)"));
            }
            PosForm::Geo(g)
        }
        (Some(_), Some(_)) => return Err(header_err(file, "both position forms (east_m… and lat_deg…): give one")),
        (None, None) => return Err(header_err(file, "no position: need east_m,north_m,up_m or lat_deg,lon_deg,alt_m")),
    };
    let (power, db) = match (power_columns(file, names, "p_")?, power_columns(file, names, "pdb_")?) {
        (Some(p), None) => (p, false),
        (None, Some(p)) => (p, true),
        (Some(_), Some(_)) => return Err(header_err(file, "both power forms (p_k and pdb_k): give one")),
        (None, None) => return Err(header_err(file, "no power columns (p_1…p_K or pdb_1…pdb_K)")),
    };
    if power.len() != opts.beams {
        return Err(header_err(file, format!("{} power columns, but the codebook has {} beams", power.len(), opts.beams)));
    }
    let t = col("t_s");
    if t.is_none() && opts.rate_hz.is_none() {
        return Err(header_err(file, "no t_s column: give the sample rate (--rate HZ)"));
    }
    let l = Layout {
        t,
        pos,
        speed: col("speed_mps"),
        heading: col("heading_deg"),
        pitch: col("pitch_deg"),
        roll: col("roll_deg"),
        power,
        db,
        width: names.len(),
    };
    let known: Vec<usize> = [l.t, l.speed, l.heading, l.pitch, l.roll]
        .into_iter()
        .flatten()
        .chain(match l.pos {
            PosForm::Enu(c) | PosForm::Geo(c) => c,
        })
        .chain(l.power.iter().copied())
        .collect();
    let ignored = names.iter().enumerate().filter(|(i, _)| !known.contains(i)).map(|(_, n)| n.clone()).collect();
    Ok((l, ignored))
}

/// A bad row: why, and in which column (1-based).
struct Bad {
    column: usize,
    reason: &'static str,
    msg: String,
}

fn number(rec: &csv::StringRecord, col: usize, name: &str) -> Result<f64, Bad> {
    let s = rec.get(col).unwrap_or("");
    let x: f64 = s.parse().map_err(|_| Bad { column: col + 1, reason: "not a number", msg: format!("{name} = {s:?} is not a number") })?;
    if !x.is_finite() {
        return Err(Bad { column: col + 1, reason: "not finite", msg: format!("{name} = {s} is not finite") });
    }
    Ok(x)
}

fn row(rec: &csv::StringRecord, l: &Layout, frame: Option<&LocalFrame>, index: usize, opts: &ReadOptions) -> Result<Sample, Bad> {
    if rec.len() != l.width {
        return Err(Bad { column: rec.len().min(l.width) + 1, reason: "wrong field count", msg: format!("{} fields, the header has {}", rec.len(), l.width) });
    }
    let t = match l.t {
        Some(c) => number(rec, c, "t_s")?,
        None => index as f64 / opts.rate_hz.unwrap_or(1.0),
    };
    let pos_enu = match (l.pos, frame) {
        (PosForm::Enu(c), _) => [number(rec, c[0], "east_m")?, number(rec, c[1], "north_m")?, number(rec, c[2], "up_m")?],
        (PosForm::Geo(c), Some(f)) => {
            let (lat, lon, alt) = (number(rec, c[0], "lat_deg")?, number(rec, c[1], "lon_deg")?, number(rec, c[2], "alt_m")?);
            let g = Geodetic::new(lat, lon, alt).map_err(|e| Bad { column: c[0] + 1, reason: "bad fix", msg: e.to_string() })?;
            let p = f.try_to_enu(&g).map_err(|e| Bad { column: c[0] + 1, reason: "bad fix", msg: e.to_string() })?;
            [p.x, p.y, p.z]
        }
        (PosForm::Geo(c), None) => return Err(Bad { column: c[0] + 1, reason: "bad fix", msg: "no site".into() }),
    };
    let opt = |c: Option<usize>, name: &str| c.map(|c| number(rec, c, name)).transpose();
    let mut power = Vec::with_capacity(l.power.len());
    for (k, &c) in l.power.iter().enumerate() {
        let name = if l.db { format!("pdb_{}", k + 1) } else { format!("p_{}", k + 1) };
        // −inf dB is a beam that measured nothing (a receiver's log of 0).
        let neg_inf = l.db && rec.get(c).is_some_and(|f| f.eq_ignore_ascii_case("-inf"));
        let x = if neg_inf { f64::NEG_INFINITY } else { number(rec, c, &name)? };
        if !l.db && x < 0.0 {
            return Err(Bad { column: c + 1, reason: "negative power", msg: format!("{name} = {x} is a negative linear power") });
        }
        power.push(if l.db { 10f64.powf(x / 10.0) } else { x });
    }
    Ok(Sample {
        t,
        pos_enu,
        speed_mps: opt(l.speed, "speed_mps")?,
        heading_deg: opt(l.heading, "heading_deg")?,
        pitch_deg: opt(l.pitch, "pitch_deg")?,
        roll_deg: opt(l.roll, "roll_deg")?,
        power,
    })
}

/// Parse a sweeps file from `input`; `file` names it in errors.
pub fn read<R: std::io::Read>(input: R, file: &str, opts: &ReadOptions) -> Result<Dataset, FormatError> {
    if let Some(r) = opts.rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(header_err(file, format!("sample rate {r} Hz is not positive")));
        }
    }
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(true).trim(csv::Trim::All).from_reader(input);
    let io = |e: csv::Error| FormatError::Io { file: file.to_string(), msg: e.to_string() };
    // A spreadsheet's UTF-8 byte-order mark is not part of the first name.
    let names: Vec<String> = rdr.headers().map_err(io)?.iter().map(|n| n.trim_start_matches('\u{feff}').to_string()).collect();
    let (l, ignored_columns) = layout(file, &names, opts)?;
    let frame = match opts.site {
        Some(s) => Some(LocalFrame::new(s).map_err(|e| header_err(file, format!("site: {e}")))?),
        None => None,
    };
    let mut samples: Vec<Sample> = Vec::new();
    let mut skipped: BTreeMap<String, usize> = BTreeMap::new();
    let mut rec = csv::StringRecord::new();
    let mut index = 0usize;
    loop {
        match rdr.read_record(&mut rec) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(io(e)),
        }
        let line = rec.position().map_or(0, |p| p.line());
        let parsed = row(&rec, &l, frame.as_ref(), index, opts).and_then(|s| match samples.last() {
            Some(prev) if s.t <= prev.t => Err(Bad {
                column: l.t.map_or(1, |c| c + 1),
                reason: "t_s not increasing",
                msg: format!("t_s = {} does not increase (previous {})", s.t, prev.t),
            }),
            _ => Ok(s),
        });
        index += 1;
        match parsed {
            Ok(s) => samples.push(s),
            Err(b) if opts.skip_bad_rows => *skipped.entry(b.reason.to_string()).or_default() += 1,
            Err(b) => return Err(FormatError::Row { file: file.to_string(), line, column: b.column, msg: b.msg }),
        }
    }
    if samples.is_empty() {
        return Err(header_err(file, "no samples"));
    }
    Ok(Dataset { samples, beams: opts.beams, ignored_columns, skipped })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(k: usize) -> ReadOptions {
        ReadOptions { beams: k, ..Default::default() }
    }

    #[test]
    fn enu_and_db_powers() {
        let csv = "t_s,east_m,north_m,up_m,pdb_1,pdb_2,extra\n0.0,1,2,3,0,10,x\n0.1,1,2,3,-10,20,y\n";
        let d = read(csv.as_bytes(), "a.csv", &opts(2)).unwrap();
        assert_eq!(d.samples.len(), 2);
        assert_eq!(d.ignored_columns, vec!["extra".to_string()]);
        assert!((d.samples[0].power[1] - 10.0).abs() < 1e-12);
        assert!((d.samples[1].power[0] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn errors_name_line_and_column() {
        let csv = "t_s,east_m,north_m,up_m,p_1,p_2\n0,1,2,3,1,2\n0.1,1,2,3,NaN,2\n";
        let e = read(csv.as_bytes(), "b.csv", &opts(2)).unwrap_err().to_string();
        assert_eq!(e, "b.csv:3:5: p_1 = NaN is not finite");
        let csv = "t_s,east_m,north_m,up_m,p_1,p_2\n0,1,2,3,1,-2\n";
        let e = read(csv.as_bytes(), "b.csv", &opts(2)).unwrap_err().to_string();
        assert!(e.starts_with("b.csv:2:6: p_2 = -2"), "{e}");
        let csv = "t_s,east_m,north_m,up_m,p_1,p_2\n0,1,2,3,1,2\n0,1,2,3,1,2\n";
        let e = read(csv.as_bytes(), "b.csv", &opts(2)).unwrap_err().to_string();
        assert!(e.starts_with("b.csv:3:1: t_s = 0 does not increase"), "{e}");
        let e = read("east_m,north_m,up_m,p_1\n1,2,3,1\n".as_bytes(), "c.csv", &opts(2)).unwrap_err().to_string();
        assert_eq!(e, "c.csv: 1 power columns, but the codebook has 2 beams");
    }

    #[test]
    fn byte_order_mark_and_minus_infinity_db() {
        let csv = "\u{feff}t_s,east_m,north_m,up_m,pdb_1,pdb_2\n0,1,2,3,-inf,3\n";
        let d = read(csv.as_bytes(), "e.csv", &opts(2)).unwrap();
        assert_eq!(d.samples[0].power[0], 0.0);
        let e = read("t_s,east_m,north_m,up_m,pdb_1,pdb_2\n0,1,2,3,inf,3\n".as_bytes(), "e.csv", &opts(2)).unwrap_err();
        assert_eq!(e.to_string(), "e.csv:2:5: pdb_1 = inf is not finite");
    }

    #[test]
    fn skipping_counts_reasons() {
        let csv = "east_m,north_m,up_m,p_1\n1,2,3,1\n1,2,3,x\n1,2\n1,2,3,4\n";
        let o = ReadOptions { beams: 1, rate_hz: Some(10.0), skip_bad_rows: true, ..Default::default() };
        let d = read(csv.as_bytes(), "d.csv", &o).unwrap();
        assert_eq!(d.samples.len(), 2);
        assert_eq!(d.skipped.get("not a number"), Some(&1));
        assert_eq!(d.skipped.get("wrong field count"), Some(&1));
        // Rows are numbered by their place in the file, skipped ones included.
        assert!((d.samples[1].t - 0.3).abs() < 1e-12);
    }
}
