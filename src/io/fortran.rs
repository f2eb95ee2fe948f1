//! Fortran unformatted sequential records: `[i4 len][payload][i4 len]`, little-endian
//! (phantom-formats.md §1.1). The reader works on a byte slice and checks every length against
//! what is left, so a corrupt or hostile file can never make it allocate more than its own size.

use byteorder::{ByteOrder, LittleEndian as LE};

/// Writes a file record by record to a sink, through a buffer of about `SPILL` bytes, so a
/// dump never exists twice in memory (its arrays and its bytes).
pub struct RecordWriter<'a> {
    buf: Vec<u8>,
    sink: &'a mut dyn std::io::Write,
    /// The first write error; later records are dropped and [`finish`](Self::finish) reports it.
    err: Option<std::io::Error>,
}

/// Bytes the writer holds before handing them to its sink.
const SPILL: usize = 1 << 20;

impl<'a> RecordWriter<'a> {
    pub fn new(sink: &'a mut dyn std::io::Write) -> Self {
        RecordWriter {
            buf: Vec::new(),
            sink,
            err: None,
        }
    }
    /// Hand the buffer to the sink once it is large (after a whole record or a large part).
    fn spill(&mut self, at_least: usize) {
        if self.buf.len() >= at_least {
            if self.err.is_none()
                && let Err(e) = self.sink.write_all(&self.buf)
            {
                self.err = Some(e);
            }
            self.buf.clear();
        }
    }
    /// Write what is left; the first error of the whole file, if any.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.spill(0);
        match self.err.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
    /// Start a record whose payload is `len` bytes; the caller must then push exactly `len` bytes
    /// and call [`end`](Self::end).
    fn begin(&mut self, len: usize) {
        self.buf.extend_from_slice(&(len as u32).to_le_bytes());
    }
    fn end(&mut self, len: usize) {
        self.buf.extend_from_slice(&(len as u32).to_le_bytes());
        self.spill(SPILL);
    }
    pub fn record(&mut self, payload: &[u8]) {
        self.begin(payload.len());
        self.buf.extend_from_slice(payload);
        self.end(payload.len());
    }
    pub fn i4s(&mut self, v: &[i32]) {
        self.begin(4 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(4 * v.len());
    }
    pub fn i8s(&mut self, v: &[i64]) {
        self.begin(8 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(8 * v.len());
    }
    pub fn i1s(&mut self, v: &[i8]) {
        self.begin(v.len());
        self.buf.extend(v.iter().map(|&x| x as u8));
        self.end(v.len());
    }
    pub fn i2s(&mut self, v: &[i16]) {
        self.begin(2 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(2 * v.len());
    }
    pub fn f4s(&mut self, v: &[f32]) {
        self.begin(4 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(4 * v.len());
    }
    pub fn f8s(&mut self, v: &[f64]) {
        self.begin(8 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(8 * v.len());
    }
    /// Tags: each exactly 16 bytes, space padded (never NUL).
    pub fn tags<S: AsRef<str>>(&mut self, tags: &[S]) {
        self.begin(16 * tags.len());
        for t in tags {
            self.buf.extend_from_slice(&pad(t.as_ref(), 16));
        }
        self.end(16 * tags.len());
    }
}

/// `s` left-aligned in `n` bytes, space padded, truncated if longer.
pub fn pad(s: &str, n: usize) -> Vec<u8> {
    let mut v: Vec<u8> = s.bytes().take(n).collect();
    v.resize(n, b' ');
    v
}

/// Reads records from a byte slice; every error is a message, never a panic.
pub struct RecordReader<'a> {
    data: &'a [u8],
    pub pos: usize,
}

impl<'a> RecordReader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        RecordReader { data, pos: 0 }
    }
    pub fn at_end(&self) -> bool {
        self.pos >= self.data.len()
    }
    /// The next record's payload.
    pub fn record(&mut self) -> Result<&'a [u8], String> {
        let rest = self.data.len() - self.pos;
        if rest < 4 {
            return Err(format!(
                "truncated: end of file at byte {} where a record was expected",
                self.pos
            ));
        }
        let len = LE::read_i32(&self.data[self.pos..]);
        if len < 0 {
            return Err(format!(
                "record at byte {} is split into sub-records (over 2 GB), which is not supported",
                self.pos
            ));
        }
        let len = len as usize;
        if len + 8 > rest {
            return Err(format!(
                "truncated: record at byte {} claims {} bytes but only {} remain",
                self.pos,
                len,
                rest.saturating_sub(8)
            ));
        }
        let start = self.pos + 4;
        let tail = LE::read_i32(&self.data[start + len..]);
        if tail as i64 != len as i64 {
            return Err(format!(
                "corrupt record at byte {}: leading length {} but trailing {}",
                self.pos, len, tail
            ));
        }
        self.pos = start + len + 4;
        Ok(&self.data[start..start + len])
    }
    /// A record that must hold exactly `n` values of `size` bytes.
    pub fn record_of(&mut self, n: usize, size: usize, what: &str) -> Result<&'a [u8], String> {
        let at = self.pos;
        let r = self.record()?;
        if r.len() != n.saturating_mul(size) {
            return Err(format!(
                "record at byte {at} ({what}) has {} bytes, expected {} × {size}",
                r.len(),
                n
            ));
        }
        Ok(r)
    }
}

pub fn read_tags(payload: &[u8]) -> Vec<String> {
    payload
        .chunks_exact(16)
        .map(|c| String::from_utf8_lossy(c).trim_end().to_string())
        .collect()
}
