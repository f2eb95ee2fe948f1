//! Phantom's tagged binary dump, as a generic container (phantom-formats.md §1): the file id,
//! eight typed header blocks of (tag, value) and array blocks of tagged arrays. Reading and
//! writing here know nothing of SPH; `snapshot.rs` maps the engine's state onto it.

use super::fortran::{FileRecords, RecordReader, RecordWriter, Records, pad, read_tags};
use byteorder::{ByteOrder, LittleEndian as LE};
use std::ops::Range;

/// The eight data types of Phantom's header and array blocks, in file order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum DType {
    Int = 0,
    I1 = 1,
    I2 = 2,
    I4 = 3,
    I8 = 4,
    Real = 5,
    R4 = 6,
    R8 = 7,
}

pub const DTYPES: [DType; 8] = [
    DType::Int,
    DType::I1,
    DType::I2,
    DType::I4,
    DType::I8,
    DType::Real,
    DType::R4,
    DType::R8,
];

impl DType {
    /// Bytes per value; the default real is 4 bytes in small dumps.
    pub fn size(self, single: bool) -> usize {
        match self {
            DType::Int | DType::I4 | DType::R4 => 4,
            DType::I1 => 1,
            DType::I2 => 2,
            DType::I8 | DType::R8 => 8,
            DType::Real => {
                if single {
                    4
                } else {
                    8
                }
            }
        }
    }
    pub fn name(self) -> &'static str {
        [
            "int", "int*1", "int*2", "int*4", "int*8", "real", "real*4", "real*8",
        ][self as usize]
    }
}

/// One array of a block. Integers are kept at their width; the default real is kept as f64
/// whatever its width on disk.
#[derive(Clone, Debug, PartialEq)]
pub enum Data {
    Int(Vec<i32>),
    I1(Vec<i8>),
    I2(Vec<i16>),
    I4(Vec<i32>),
    I8(Vec<i64>),
    Real(Vec<f64>),
    R4(Vec<f32>),
    R8(Vec<f64>),
}

impl Data {
    pub fn dtype(&self) -> DType {
        match self {
            Data::Int(_) => DType::Int,
            Data::I1(_) => DType::I1,
            Data::I2(_) => DType::I2,
            Data::I4(_) => DType::I4,
            Data::I8(_) => DType::I8,
            Data::Real(_) => DType::Real,
            Data::R4(_) => DType::R4,
            Data::R8(_) => DType::R8,
        }
    }
    pub fn len(&self) -> usize {
        match self {
            Data::Int(v) | Data::I4(v) => v.len(),
            Data::I1(v) => v.len(),
            Data::I2(v) => v.len(),
            Data::I8(v) => v.len(),
            Data::Real(v) | Data::R8(v) => v.len(),
            Data::R4(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Value `i` as f64 (for summaries and mapping).
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Data::Int(v) | Data::I4(v) => v[i] as f64,
            Data::I1(v) => v[i] as f64,
            Data::I2(v) => v[i] as f64,
            Data::I8(v) => v[i] as f64,
            Data::Real(v) | Data::R8(v) => v[i],
            Data::R4(v) => v[i] as f64,
        }
    }
    pub fn to_f64(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.get(i)).collect()
    }
}

/// A header value: integers in blocks 1–5, reals in 6–8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    I(i64),
    R(f64),
}

/// One array block: `n` particles (or sinks) and their tagged arrays in file order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Block {
    pub n: usize,
    pub arrays: Vec<(String, Data)>,
}

impl Block {
    pub fn get(&self, tag: &str) -> Option<&Data> {
        self.arrays.iter().find(|(t, _)| t == tag).map(|(_, d)| d)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Dump {
    /// 100-character file identifier (stored trimmed).
    pub fileid: String,
    /// Small dump: default real is 4 bytes.
    pub single: bool,
    /// Header entries per data type, in file order.
    pub header: [Vec<(String, Value)>; 8],
    /// The particle and sink blocks (one set; a file from several MPI ranks is merged).
    pub blocks: Vec<Block>,
    /// How many MPI ranks' sets of blocks the file held (its header's `nblocks`; 1 for a
    /// file written here).
    pub ranks: usize,
    /// Where only some of the particles were read ([`Dump::read_file`]): which, of how many.
    pub part: Option<Part>,
}

/// The particles a partly read dump holds: entries `range` of the file's `total`, counted
/// in the file's order (ranks' blocks one after the other).
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub range: Range<usize>,
    pub total: usize,
}

impl Dump {
    pub fn new(fileid: &str, single: bool) -> Self {
        Dump {
            fileid: fileid.to_string(),
            single,
            header: Default::default(),
            blocks: Vec::new(),
            ranks: 1,
            part: None,
        }
    }
    pub fn push_int(&mut self, ty: DType, tag: &str, v: i64) {
        self.header[ty as usize].push((tag.to_string(), Value::I(v)));
    }
    pub fn push_real(&mut self, ty: DType, tag: &str, v: f64) {
        self.header[ty as usize].push((tag.to_string(), Value::R(v)));
    }
    /// First header value with this tag, searching the blocks in file order.
    pub fn value(&self, tag: &str) -> Option<Value> {
        self.header
            .iter()
            .flat_map(|b| b.iter())
            .find(|(t, _)| t == tag)
            .map(|(_, v)| *v)
    }
    pub fn int(&self, tag: &str) -> Option<i64> {
        match self.value(tag)? {
            Value::I(i) => Some(i),
            Value::R(r) => Some(r as i64),
        }
    }
    pub fn real(&self, tag: &str) -> Option<f64> {
        match self.value(tag)? {
            Value::I(i) => Some(i as f64),
            Value::R(r) => Some(r),
        }
    }
    /// All values of a repeated tag within its first block (header arrays such as `massoftype`).
    pub fn array(&self, tag: &str) -> Vec<f64> {
        for b in &self.header {
            let v: Vec<f64> = b
                .iter()
                .filter(|(t, _)| t == tag)
                .map(|(_, v)| match v {
                    Value::I(i) => *i as f64,
                    Value::R(r) => *r,
                })
                .collect();
            if !v.is_empty() {
                return v;
            }
        }
        Vec::new()
    }
    pub fn is_full(&self) -> bool {
        self.fileid.starts_with('F')
    }

    /// The file's bytes (phantom-formats.md §1.13).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut v = Vec::new();
        self.write_to(&mut v)
            .expect("writing to memory does not fail");
        v
    }

    /// The file, record by record, to `sink` (a dump is written without its bytes ever being
    /// held whole in memory: at 2×10⁵ particles they would be ~90 bytes per particle more).
    pub fn write_to(&self, sink: &mut dyn std::io::Write) -> std::io::Result<()> {
        self.write_ranks_to(sink, 1)
    }

    /// The file as Phantom's MPI build writes it from `ranks` ranks (each rank's share of the
    /// particles in its own set of blocks, the sinks repeated: `dump_ranks::split`), with the
    /// header's `nblocks` set to `ranks`.
    pub fn write_ranks_to(
        &self,
        sink: &mut dyn std::io::Write,
        ranks: usize,
    ) -> std::io::Result<()> {
        let ranks = ranks.max(1);
        let single = self.single;
        let mut w = RecordWriter::new(sink);
        self.write_header(&mut w, ranks);
        // (one rank: the blocks themselves, not a copy)
        let split = (ranks > 1).then(|| super::dump_ranks::split(&self.blocks, ranks));
        let sets: Vec<&[Block]> = match &split {
            None => vec![&self.blocks],
            Some(s) => s.iter().map(Vec::as_slice).collect(),
        };
        w.i4s(&[(self.blocks.len() * ranks) as i32]);
        for &blocks in &sets {
            for b in blocks {
                block_header(&mut w, b.n, b.arrays.iter().map(|(_, d)| d.dtype()));
            }
            for b in blocks {
                for ty in DTYPES {
                    for (tag, d) in b.arrays.iter().filter(|(_, d)| d.dtype() == ty) {
                        w.tags(&[tag]);
                        match d {
                            Data::Int(v) | Data::I4(v) => w.i4s(v),
                            Data::I1(v) => w.i1s(v),
                            Data::I2(v) => w.i2s(v),
                            Data::I8(v) => w.i8s(v),
                            Data::Real(v) if !single => w.f8s(v),
                            Data::Real(v) => {
                                w.f4s(&v.iter().map(|&x| x as f32).collect::<Vec<_>>())
                            }
                            Data::R4(v) => w.f4s(v),
                            Data::R8(v) => w.f8s(v),
                        }
                    }
                }
            }
        }
        w.finish()
    }

    /// This rank's part of a dump whose particles are held across the ranks — the file one
    /// rank would write, on every rank's `sink` but only rank 0's is written to (the others
    /// pass `std::io::sink()`). `self` holds particles `first..` of `total` in its first block
    /// (its header already counting every rank's); `layout` is the particle arrays' tags and
    /// types (the same on every rank, whatever it holds); each array is gathered window by
    /// window of `window` particles through `gather` (collective: every rank's bytes in, their concatenation in rank
    /// order out on rank 0), so no rank ever holds more than a window of another's particles.
    /// Every rank makes the same calls to `gather`, whatever it holds.
    pub fn write_parts(
        &self,
        sink: &mut dyn std::io::Write,
        first: usize,
        total: usize,
        layout: &[(String, DType)],
        window: usize,
        gather: &mut dyn FnMut(Vec<u8>) -> Vec<u8>,
    ) -> std::io::Result<()> {
        let single = self.single;
        let mut w = RecordWriter::new(sink);
        self.write_header(&mut w, 1);
        w.i4s(&[self.blocks.len() as i32]);
        let mine = self.blocks.first().map_or(0, |b| b.n);
        let own = first..first + mine;
        for (k, b) in self.blocks.iter().enumerate() {
            if k == 0 {
                block_header(&mut w, total, layout.iter().map(|(_, t)| *t));
            } else {
                block_header(&mut w, b.n, b.arrays.iter().map(|(_, d)| d.dtype()));
            }
        }
        let particles = self.blocks.first();
        for ty in DTYPES {
            for (tag, _) in layout.iter().filter(|(_, t)| *t == ty) {
                w.tags(&[tag]);
                let size = ty.size(single);
                let data = particles.and_then(|b| b.get(tag));
                w.begin(total * size);
                for lo in (0..total).step_by(window.max(1)) {
                    let win = lo..(lo + window.max(1)).min(total);
                    let part =
                        own.start.clamp(win.start, win.end)..own.end.clamp(win.start, win.end);
                    let local = part.start - first..part.end - first;
                    let bytes = match data {
                        Some(d) if !local.is_empty() => encode(d, local, single),
                        _ => Vec::new(),
                    };
                    w.part(&gather(bytes));
                }
                w.end(total * size);
            }
        }
        for b in self.blocks.iter().skip(1) {
            for ty in DTYPES {
                for (tag, d) in b.arrays.iter().filter(|(_, d)| d.dtype() == ty) {
                    w.tags(&[tag]);
                    let size = ty.size(single);
                    w.begin(b.n * size);
                    w.part(&encode(d, 0..b.n, single));
                    w.end(b.n * size);
                }
            }
        }
        w.finish()
    }

    /// The magic numbers, the file id and the eight header blocks (`nblocks` = `ranks`).
    fn write_header(&self, w: &mut RecordWriter<'_>, ranks: usize) {
        let single = self.single;
        let mut magic = Vec::with_capacity(24);
        magic.extend_from_slice(&60769i32.to_le_bytes());
        if single {
            magic.extend_from_slice(&60878.0f32.to_le_bytes());
        } else {
            magic.extend_from_slice(&60878.0f64.to_le_bytes());
        }
        for i in [60878i32, 1, 690706] {
            magic.extend_from_slice(&i.to_le_bytes());
        }
        w.record(&magic);
        w.record(&pad(&self.fileid, 100));
        for ty in DTYPES {
            let entries = &self.header[ty as usize];
            w.i4s(&[entries.len() as i32]);
            if entries.is_empty() {
                continue;
            }
            let tags: Vec<&str> = entries.iter().map(|(t, _)| t.as_str()).collect();
            w.tags(&tags);
            let ints = || {
                entries.iter().map(|(t, v)| match v {
                    _ if ty == DType::Int && t == "nblocks" => ranks as i64,
                    Value::I(i) => *i,
                    Value::R(r) => *r as i64,
                })
            };
            let reals = || {
                entries.iter().map(|(_, v)| match v {
                    Value::I(i) => *i as f64,
                    Value::R(r) => *r,
                })
            };
            match ty {
                DType::Int | DType::I4 => w.i4s(&ints().map(|i| i as i32).collect::<Vec<_>>()),
                DType::I1 => w.i1s(&ints().map(|i| i as i8).collect::<Vec<_>>()),
                DType::I2 => w.i2s(&ints().map(|i| i as i16).collect::<Vec<_>>()),
                DType::I8 => w.i8s(&ints().collect::<Vec<_>>()),
                DType::Real if !single => w.f8s(&reals().collect::<Vec<_>>()),
                DType::Real | DType::R4 => w.f4s(&reals().map(|r| r as f32).collect::<Vec<_>>()),
                DType::R8 => w.f8s(&reals().collect::<Vec<_>>()),
            }
        }
    }

    /// Parse a dump from its bytes. Errors are one-line messages without the file name.
    pub fn from_bytes(data: &[u8]) -> Result<Dump, String> {
        let mut r = RecordReader::new(data);
        let mut dump = Self::read_header(&mut r)?;
        dump.read_body(&mut r, None)?;
        Ok(dump)
    }

    /// Read a dump file record by record, never holding its bytes whole; with `want`, only
    /// those particles (in the file's order; clipped to the particles it holds), each array's
    /// other entries passed over unread. Errors are one-line messages without the file name.
    pub fn read_file(path: &std::path::Path, want: Option<Range<usize>>) -> Result<Dump, String> {
        let mut r = FileRecords::open(path).map_err(|e| e.to_string())?;
        let mut dump = Self::read_header(&mut r)?;
        dump.read_body(&mut r, want)?;
        Ok(dump)
    }

    /// The file id and header alone, from the file's first bytes (the header is a few
    /// kilobytes): what a reader needs to know before it commits memory to the arrays.
    pub fn header_from_bytes(prefix: &[u8]) -> Result<Dump, String> {
        Self::read_header(&mut RecordReader::new(prefix))
    }

    fn read_header(r: &mut impl Records) -> Result<Dump, String> {
        if r.at_end() {
            return Err("empty file, not a Phantom dump".into());
        }
        let magic = r
            .record()
            .map_err(|e| format!("not a Phantom dump ({e})"))?;
        let single = match magic.len() {
            24 => false,
            20 => true,
            _ => return Err("not a Phantom dump (first record is not the magic numbers)".into()),
        };
        let i1 = LE::read_i32(&magic);
        let (r1, rest) = if single {
            (LE::read_f32(&magic[4..]) as f64, &magic[8..])
        } else {
            (LE::read_f64(&magic[4..]), &magic[12..])
        };
        let i2 = LE::read_i32(rest);
        let iversion = LE::read_i32(&rest[4..]);
        let i3 = LE::read_i32(&rest[8..]);
        drop(magic);
        if i1 != 60769 || i2 != 60878 || r1 != 60878.0 || i3 != 690706 {
            return Err(
                "not a Phantom dump (magic numbers 60769/60878/690706 not found; big-endian or 8-byte-int files are not supported)"
                    .into(),
            );
        }
        if iversion != 1 {
            return Err(format!(
                "unsupported dump version {iversion} (only tagged format 1)"
            ));
        }
        let fileid = String::from_utf8_lossy(&r.record().map_err(|e| format!("file id: {e}"))?)
            .trim_end()
            .to_string();
        if !fileid.starts_with('F') && !fileid.starts_with('S')
            || fileid.as_bytes().get(1) != Some(&b'T')
        {
            return Err(format!(
                "file id '{}' does not start with FT or ST (untagged dumps are not supported)",
                fileid.chars().take(40).collect::<String>()
            ));
        }
        let mut dump = Dump::new(&fileid, single);
        for ty in DTYPES {
            let what = format!("header block {}", ty.name());
            let n = LE::read_i32(&r.record_of(1, 4, &what)?);
            if n < 0 {
                return Err(format!("{what}: negative count {n}"));
            }
            if n == 0 {
                continue;
            }
            let n = n as usize;
            let tags = read_tags(&r.record_of(n, 16, &what)?);
            let size = ty.size(single);
            let vals = r.record_of(n, size, &what)?;
            for (k, tag) in tags.into_iter().enumerate() {
                let b = &vals[k * size..(k + 1) * size];
                let v = match (ty, size) {
                    (DType::Int | DType::I4, _) => Value::I(LE::read_i32(b) as i64),
                    (DType::I1, _) => Value::I(b[0] as i8 as i64),
                    (DType::I2, _) => Value::I(LE::read_i16(b) as i64),
                    (DType::I8, _) => Value::I(LE::read_i64(b)),
                    (_, 4) => Value::R(LE::read_f32(b) as f64),
                    _ => Value::R(LE::read_f64(b)),
                };
                dump.header[ty as usize].push((tag, v));
            }
        }
        Ok(dump)
    }

    /// The array blocks, after [`Dump::read_header`]; of the particles (block 1 of each rank's
    /// set, one after the other), only `want` where given.
    fn read_body(
        &mut self,
        r: &mut impl Records,
        want: Option<Range<usize>>,
    ) -> Result<(), String> {
        let single = self.single;
        let total = LE::read_i32(&r.record_of(1, 4, "number of array blocks")?);
        if !(0..=1 << 20).contains(&total) {
            return Err(format!("implausible number of array blocks {total}"));
        }
        // an MPI dump: `nblocks` ranks, each with its own block headers and arrays in turn
        let ranks = match self.int("nblocks") {
            None => 1,
            Some(m) if m >= 1 && total as i64 % m == 0 => m as usize,
            Some(m) => {
                return Err(format!(
                    "header nblocks = {m} (MPI ranks) does not divide the {total} array blocks"
                ));
            }
        };
        let nal = total as usize / ranks;
        let mut sets = Vec::with_capacity(ranks);
        // (particles before this rank's set, in the file's order)
        let mut before = 0usize;
        for rank in 0..ranks {
            // "array block k" alone in a one-rank file, as before; with ranks, which rank
            let at = |k: usize| {
                if ranks == 1 {
                    format!("array block {}", k + 1)
                } else {
                    format!("rank {} array block {}", rank + 1, k + 1)
                }
            };
            let mut counts = Vec::new();
            for k in 0..nal {
                let rec = r.record_of(1, 40, &format!("{} header", at(k)))?;
                let n = LE::read_i64(&rec);
                if n < 0 {
                    return Err(format!("{}: negative length {n}", at(k)));
                }
                let mut nums = [0usize; 8];
                for (t, num) in nums.iter_mut().enumerate() {
                    let c = LE::read_i32(&rec[8 + 4 * t..]);
                    if !(0..=1000).contains(&c) {
                        return Err(format!("{}: implausible array count {c}", at(k)));
                    }
                    *num = c as usize;
                }
                // a length with no arrays would be a count nothing backs (and a loop over it)
                if n > 0 && nums.iter().all(|&c| c == 0) {
                    return Err(format!("{}: claims {n} entries but holds no arrays", at(k)));
                }
                counts.push((n as usize, nums));
            }
            let mut blocks = Vec::with_capacity(nal);
            for (k, (n, nums)) in counts.into_iter().enumerate() {
                // this set's particles wanted, in its own numbering
                let take = match (&want, k) {
                    (Some(w), 0) => {
                        let lo = w.start.clamp(before, before + n) - before;
                        lo..w.end.clamp(before + lo, before + n) - before
                    }
                    _ => 0..n,
                };
                if k == 0 {
                    before += n;
                }
                let mut block = Block {
                    n: take.len(),
                    arrays: Vec::new(),
                };
                if n > 0 {
                    for ty in DTYPES {
                        for _ in 0..nums[ty as usize] {
                            let what = at(k);
                            let tag = read_tags(&r.record_of(1, 16, &format!("{what} tag"))?)
                                .pop()
                                .unwrap_or_default();
                            let size = ty.size(single);
                            // the record length is checked against the bytes left before any
                            // allocation, so a header claiming 10¹² particles costs nothing
                            let raw = r.record_part(
                                n,
                                size,
                                take.clone(),
                                &format!("{what} array '{tag}'"),
                            )?;
                            let d = decode(ty, size, &raw);
                            block.arrays.push((tag, d));
                        }
                    }
                }
                blocks.push(block);
            }
            sets.push(blocks);
        }
        self.blocks = if ranks == 1 {
            sets.pop().unwrap_or_default()
        } else {
            super::dump_ranks::merge(sets)?
        };
        self.ranks = ranks;
        if let Some(w) = want {
            let start = w.start.min(before);
            self.part = Some(Part {
                range: start..w.end.clamp(start, before),
                total: before,
            });
        }
        Ok(())
    }
}

/// An array block's header record: its length and how many arrays of each type it holds.
fn block_header(w: &mut RecordWriter<'_>, n: usize, types: impl Iterator<Item = DType> + Clone) {
    let mut rec = Vec::with_capacity(40);
    rec.extend_from_slice(&(n as i64).to_le_bytes());
    for ty in DTYPES {
        let c = types.clone().filter(|&t| t == ty).count();
        rec.extend_from_slice(&(c as i32).to_le_bytes());
    }
    w.record(&rec);
}

/// Entries `r` of an array as the file holds them (little-endian; default reals in 4 bytes
/// in a small dump).
fn encode(d: &Data, r: Range<usize>, single: bool) -> Vec<u8> {
    fn le<T: Copy, const B: usize>(v: &[T], f: impl Fn(T) -> [u8; B]) -> Vec<u8> {
        v.iter().flat_map(|&x| f(x)).collect()
    }
    match d {
        Data::Int(v) | Data::I4(v) => le(&v[r], i32::to_le_bytes),
        Data::I1(v) => le(&v[r], i8::to_le_bytes),
        Data::I2(v) => le(&v[r], i16::to_le_bytes),
        Data::I8(v) => le(&v[r], i64::to_le_bytes),
        Data::Real(v) if single => le(&v[r], |x| (x as f32).to_le_bytes()),
        Data::Real(v) | Data::R8(v) => le(&v[r], f64::to_le_bytes),
        Data::R4(v) => le(&v[r], f32::to_le_bytes),
    }
}

fn decode(ty: DType, size: usize, raw: &[u8]) -> Data {
    let c = raw.chunks_exact(size);
    match ty {
        DType::Int => Data::Int(c.map(LE::read_i32).collect()),
        DType::I4 => Data::I4(c.map(LE::read_i32).collect()),
        DType::I1 => Data::I1(raw.iter().map(|&b| b as i8).collect()),
        DType::I2 => Data::I2(c.map(LE::read_i16).collect()),
        DType::I8 => Data::I8(c.map(LE::read_i64).collect()),
        DType::Real if size == 4 => Data::Real(c.map(|b| LE::read_f32(b) as f64).collect()),
        DType::Real => Data::Real(c.map(LE::read_f64).collect()),
        DType::R4 => Data::R4(c.map(LE::read_f32).collect()),
        DType::R8 => Data::R8(c.map(LE::read_f64).collect()),
    }
}
