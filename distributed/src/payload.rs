//! The prediction payload: a versioned little-endian binary layout, encoded without
//! allocation once the output buffer has grown, and decoded in place (a parsed payload
//! borrows the bytes it came in).
//!
//! ```text
//! offset  size  field
//!      0     4  magic "DNMP"
//!      4     2  format version (1)
//!      6     2  flags (0)
//!      8     8  epoch: the sender's start, ns since 1970 (a restarted sender has a newer one)
//!     16     8  sequence number within the epoch (strictly increasing)
//!     24     8  stamp t0 of node 0 [s], f64
//!     32     8  stage interval dtau [s], f64
//!     40     4  stages N
//!     44     4  states per node nx
//!     48     4  controls per stage nu
//!     52     4  multiplier sections S
//!     56        agent name, agent type name: each u16 length + UTF-8
//!               S sections: coupling key (u16 length + UTF-8), width (u32)
//!               x_0 .. x_N ((N + 1) nx f64), u_0 .. u_{N-1} (N nu f64),
//!               multipliers (N sum(width) f64, stage after stage, sections side by side)
//! ```
//!
//! A payload is accepted only if it parses completely (no byte missing or left over), its
//! numbers are finite, its sizes are within [`Limits`], and it fits what the receiver expects
//! of that sender (type, dimensions, the multiplier sections it needs); otherwise the receiver
//! reports the [`PayloadError`] and keeps what it had.

use std::fmt;

use denmpc::local::Prediction;

/// First bytes of every payload.
pub const MAGIC: [u8; 4] = *b"DNMP";
/// The format version this code writes and reads.
pub const VERSION: u16 = 1;
const HEADER: usize = 56;

/// Upper bounds that keep a hostile header from asking for absurd sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Stages.
    pub stages: u32,
    /// States or controls per node.
    pub dims: u32,
    /// Multiplier sections.
    pub sections: u32,
    /// Whole payload in bytes.
    pub bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            stages: 1000,
            dims: 1000,
            sections: 1000,
            bytes: 16 << 20,
        }
    }
}

/// Why a payload was rejected.
#[derive(Clone, Debug, PartialEq)]
pub enum PayloadError {
    /// Shorter than its header or its declared contents.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        found: usize,
    },
    /// Bytes after the declared contents.
    TrailingBytes(usize),
    /// Not a denmpc prediction.
    BadMagic,
    /// A format version this code does not read.
    UnsupportedVersion(u16),
    /// A size beyond [`Limits`].
    TooLarge(&'static str),
    /// A name is not UTF-8.
    BadName,
    /// A NaN or infinity among the numbers.
    NonFinite(&'static str),
    /// A negative stage interval.
    NegativeInterval,
    /// The sender is not who the receiver expected (name or agent type).
    Mismatch {
        /// Which field.
        what: &'static str,
        /// Expected.
        expected: String,
        /// Found.
        found: String,
    },
    /// Dimensions other than the receiver's coupling needs.
    Dimensions {
        /// Which quantity.
        what: &'static str,
        /// Expected.
        expected: usize,
        /// Found.
        found: usize,
    },
    /// A multiplier section the receiver needs is absent (or of another width).
    MissingSection(String),
    /// Not newer than the last accepted payload of that sender (a replay or a reordering).
    Stale {
        /// Epoch and sequence number received.
        received: (u64, u64),
        /// Epoch and sequence number last accepted.
        last: (u64, u64),
    },
}

impl fmt::Display for PayloadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, found } => {
                write!(f, "truncated: {found} bytes, {needed} needed")
            }
            Self::TrailingBytes(n) => write!(f, "{n} bytes after the payload"),
            Self::BadMagic => f.write_str("not a denmpc prediction (bad magic)"),
            Self::UnsupportedVersion(v) => {
                write!(f, "format version {v}, this receiver reads {VERSION}")
            }
            Self::TooLarge(what) => write!(f, "{what} beyond the limits"),
            Self::BadName => f.write_str("a name is not UTF-8"),
            Self::NonFinite(what) => write!(f, "non-finite {what}"),
            Self::NegativeInterval => f.write_str("negative stage interval"),
            Self::Mismatch {
                what,
                expected,
                found,
            } => write!(f, "{what} `{found}`, expected `{expected}`"),
            Self::Dimensions {
                what,
                expected,
                found,
            } => write!(f, "{what}: {found}, expected {expected}"),
            Self::MissingSection(k) => write!(f, "no multipliers of width needed for `{k}`"),
            Self::Stale { received, last } => write!(
                f,
                "sequence {}.{} not after the last accepted {}.{} (replay or reordering)",
                received.0, received.1, last.0, last.1
            ),
        }
    }
}

impl std::error::Error for PayloadError {}

/// Appends one prediction payload to `out` (cleared first; no allocation once its capacity
/// suffices).
pub fn encode(
    name: &str,
    agent_type: &str,
    epoch: u64,
    seq: u64,
    p: &Prediction,
    out: &mut Vec<u8>,
) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&epoch.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&p.stamp().to_le_bytes());
    out.extend_from_slice(&p.dtau().to_le_bytes());
    for v in [p.stages(), p.nx(), p.nu(), p.sections().len()] {
        out.extend_from_slice(&(v as u32).to_le_bytes());
    }
    for s in [name, agent_type] {
        put_str(out, s);
    }
    for s in p.sections() {
        put_str(out, &s.key);
        out.extend_from_slice(&(s.width as u32).to_le_bytes());
    }
    for buf in [p.states(), p.controls(), p.multipliers()] {
        for v in buf {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

fn put_str(out: &mut Vec<u8>, s: &str) {
    let b = &s.as_bytes()[..s.len().min(u16::MAX as usize)];
    out.extend_from_slice(&(b.len() as u16).to_le_bytes());
    out.extend_from_slice(b);
}

/// A parsed payload, borrowing its bytes. Constructed only by [`parse`], so every accessor
/// is within bounds and every number finite.
#[derive(Clone, Copy, Debug)]
pub struct Payload<'a> {
    bytes: &'a [u8],
    /// Sender's name.
    pub name: &'a str,
    /// Sender's agent type name.
    pub agent_type: &'a str,
    /// Sender's epoch.
    pub epoch: u64,
    /// Sequence number.
    pub seq: u64,
    /// Stamp of node 0.
    pub stamp: f64,
    /// Stage interval.
    pub dtau: f64,
    /// Stages.
    pub stages: usize,
    /// States per node.
    pub nx: usize,
    /// Controls per stage.
    pub nu: usize,
    n_sections: usize,
    sections_at: usize,
    values_at: usize,
    nm: usize,
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], PayloadError> {
        let end = self
            .at
            .checked_add(n)
            .ok_or(PayloadError::TooLarge("field"))?;
        let s = self.b.get(self.at..end).ok_or(PayloadError::Truncated {
            needed: end,
            found: self.b.len(),
        })?;
        self.at = end;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16, PayloadError> {
        let s = self.take(2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    fn u32(&mut self) -> Result<u32, PayloadError> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self) -> Result<u64, PayloadError> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, PayloadError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn str(&mut self) -> Result<&'a str, PayloadError> {
        let n = self.u16()? as usize;
        std::str::from_utf8(self.take(n)?).map_err(|_| PayloadError::BadName)
    }
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    f64::from_le_bytes(a)
}

/// Parses and checks a whole payload: header, names, sections, exact length, finite values.
/// Never panics and never allocates.
pub fn parse<'a>(bytes: &'a [u8], limits: &Limits) -> Result<Payload<'a>, PayloadError> {
    if bytes.len() > limits.bytes {
        return Err(PayloadError::TooLarge("payload"));
    }
    if bytes.len() < HEADER {
        return Err(PayloadError::Truncated {
            needed: HEADER,
            found: bytes.len(),
        });
    }
    let mut r = Reader { b: bytes, at: 0 };
    if r.take(4)? != MAGIC {
        return Err(PayloadError::BadMagic);
    }
    let version = r.u16()?;
    if version != VERSION {
        return Err(PayloadError::UnsupportedVersion(version));
    }
    let _flags = r.u16()?;
    let epoch = r.u64()?;
    let seq = r.u64()?;
    let stamp = r.f64()?;
    let dtau = r.f64()?;
    let (stages, nx, nu, ns) = (r.u32()?, r.u32()?, r.u32()?, r.u32()?);
    if stages > limits.stages {
        return Err(PayloadError::TooLarge("stages"));
    }
    if nx > limits.dims || nu > limits.dims {
        return Err(PayloadError::TooLarge("dimensions"));
    }
    if ns > limits.sections {
        return Err(PayloadError::TooLarge("sections"));
    }
    if !stamp.is_finite() {
        return Err(PayloadError::NonFinite("stamp"));
    }
    if !dtau.is_finite() {
        return Err(PayloadError::NonFinite("stage interval"));
    }
    if dtau < 0.0 {
        return Err(PayloadError::NegativeInterval);
    }
    let name = r.str()?;
    let agent_type = r.str()?;
    let sections_at = r.at;
    let mut nm = 0usize;
    for _ in 0..ns {
        r.str()?;
        let w = r.u32()?;
        if w > limits.dims {
            return Err(PayloadError::TooLarge("section width"));
        }
        nm += w as usize;
    }
    let values_at = r.at;
    let (n, nx, nu) = (stages as usize, nx as usize, nu as usize);
    // All factors are bounded by the limits (at most 1000 * 1000 * 1000 per term).
    let count = (n + 1) * nx + n * nu + n * nm;
    let needed = values_at + 8 * count;
    if bytes.len() < needed {
        return Err(PayloadError::Truncated {
            needed,
            found: bytes.len(),
        });
    }
    if bytes.len() > needed {
        return Err(PayloadError::TrailingBytes(bytes.len() - needed));
    }
    let p = Payload {
        bytes,
        name,
        agent_type,
        epoch,
        seq,
        stamp,
        dtau,
        stages: n,
        nx,
        nu,
        n_sections: ns as usize,
        sections_at,
        values_at,
        nm,
    };
    for (k, what) in [(0, "state"), (1, "control"), (2, "multiplier")] {
        if !p.block(k).all(f64::is_finite) {
            return Err(PayloadError::NonFinite(what));
        }
    }
    Ok(p)
}

impl<'a> Payload<'a> {
    /// Multiplier entries per stage (all sections).
    pub fn nm(&self) -> usize {
        self.nm
    }

    /// The sections: `(key, column offset, width)`.
    pub fn sections(&self) -> impl Iterator<Item = (&'a str, usize, usize)> + 'a {
        let mut r = Reader {
            b: self.bytes,
            at: self.sections_at,
        };
        let mut offset = 0;
        (0..self.n_sections).map_while(move |_| {
            let key = r.str().ok()?;
            let w = r.u32().ok()? as usize;
            let s = (key, offset, w);
            offset += w;
            Some(s)
        })
    }

    fn block(&self, k: usize) -> impl Iterator<Item = f64> + 'a {
        let (n, nx, nu) = (self.stages, self.nx, self.nu);
        let (start, len) = match k {
            0 => (0, (n + 1) * nx),
            1 => ((n + 1) * nx, n * nu),
            _ => ((n + 1) * nx + n * nu, n * self.nm),
        };
        let (b, at) = (self.bytes, self.values_at + 8 * start);
        (0..len).map(move |i| f64_at(b, at + 8 * i))
    }

    /// Total payload size in bytes.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Never true for a parsed payload (it has a header).
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Checks that this payload fits `target` (the receiver's prediction of this sender:
    /// states, controls, stages, and every section it lists present with its width) and
    /// copies it in. On an error `target` is unchanged. Does not allocate.
    pub fn write_into(&self, target: &mut Prediction) -> Result<(), PayloadError> {
        for (what, expected, found) in [
            ("states per node", target.nx(), self.nx),
            ("controls per stage", target.nu(), self.nu),
            ("stages", target.stages(), self.stages),
        ] {
            if expected != found {
                return Err(PayloadError::Dimensions {
                    what,
                    expected,
                    found,
                });
            }
        }
        for s in target.sections() {
            if !self.sections().any(|(k, _, w)| k == s.key && w == s.width) {
                return Err(PayloadError::MissingSection(s.key.clone()));
            }
        }
        let nm_t = target.nm();
        let (x, u, _) = target.buffers_mut();
        for (d, v) in x.iter_mut().zip(self.block(0)) {
            *d = v;
        }
        for (d, v) in u.iter_mut().zip(self.block(1)) {
            *d = v;
        }
        self.copy_multipliers(target, nm_t);
        target.commit(self.stamp, self.dtau);
        Ok(())
    }

    fn copy_multipliers(&self, target: &mut Prediction, nm_t: usize) {
        let n = self.stages;
        let base = self.values_at + 8 * ((n + 1) * self.nx + n * self.nu);
        // Sections are few: look each one up per call (no allocation).
        let count = target.sections().len();
        for k in 0..count {
            let (key_off, width) = {
                let s = &target.sections()[k];
                (s.offset, s.width)
            };
            let theirs = {
                let key = &target.sections()[k].key;
                self.sections().find(|(kk, _, w)| kk == key && *w == width)
            };
            let Some((_, col, _)) = theirs else { continue };
            let (_, _, m) = target.buffers_mut();
            for l in 0..n {
                for c in 0..width {
                    m[l * nm_t + key_off + c] =
                        f64_at(self.bytes, base + 8 * (l * self.nm + col + c));
                }
            }
        }
    }
}
