//! `.npz` files (a zip of `.npy` v1.0 arrays, little-endian `<f4`, C order)
//! that `numpy.load` reads, plus a reader for the files written here, and the
//! demo format shared by the course (`demo_{k}_{len}.npz`, CS224R HW2 starter code).
//!
//! The zip is written uncompressed ("stored", method 0) with CRC-32; the
//! reader accepts only stored members (what this module and `np.savez` write).

use anyhow::{bail, ensure, Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// An f32 array in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

fn crc32(bytes: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
            *e = c;
        }
        t
    });
    !bytes.iter().fold(!0u32, |c, &b| t[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8))
}

/// Serialises one array as `.npy` format version 1.0.
pub fn npy_bytes(shape: &[usize], data: &[f32]) -> Vec<u8> {
    assert_eq!(shape.iter().product::<usize>(), data.len(), "shape {shape:?} vs {} values", data.len());
    let dims = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {dims}, }}");
    // magic(6) + version(2) + len(2) + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 4 * data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Parses a `.npy` holding little-endian f32 in C order.
pub fn parse_npy(bytes: &[u8]) -> Result<Array> {
    ensure!(bytes.len() >= 10 && &bytes[..6] == b"\x93NUMPY", "not a .npy array");
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            ensure!(bytes.len() >= 12, "truncated .npy header");
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => bail!(".npy version {v} not supported"),
    };
    ensure!(bytes.len() >= start + hlen, "truncated .npy header");
    let header = std::str::from_utf8(&bytes[start..start + hlen]).context(".npy header is not text")?;
    ensure!(header.contains("'descr': '<f4'"), "only '<f4' arrays are supported, header: {}", header.trim());
    ensure!(header.contains("'fortran_order': False"), "only C-order arrays are supported");
    let s = header.find("'shape': (").context(".npy header has no shape")? + "'shape': (".len();
    let e = s + header[s..].find(')').context("bad .npy shape")?;
    let shape = header[s..e]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<usize>().with_context(|| format!("bad .npy dimension {t:?}")))
        .collect::<Result<Vec<_>>>()?;
    let n: usize = shape.iter().product();
    let body = &bytes[start + hlen..];
    ensure!(body.len() == 4 * n, ".npy body has {} bytes, shape {shape:?} needs {}", body.len(), 4 * n);
    let data = body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Ok(Array { shape, data })
}

/// Writes `name.npy` members into an uncompressed zip at `path`.
pub fn write_npz(path: &Path, arrays: &[(&str, &[usize], &[f32])]) -> Result<()> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, shape, data) in arrays {
        let member = format!("{name}.npy");
        let body = npy_bytes(shape, data);
        let crc = crc32(&body);
        ensure!(body.len() < u32::MAX as usize, "array {name} too large for a zip32 member");
        let offset = out.len() as u32;
        // Local file header: version 2.0, no flags, stored, DOS date 1980-01-01.
        let mut common = Vec::new();
        common.extend_from_slice(&20u16.to_le_bytes()); // version needed
        common.extend_from_slice(&0u16.to_le_bytes()); // flags
        common.extend_from_slice(&0u16.to_le_bytes()); // method: stored
        common.extend_from_slice(&0u16.to_le_bytes()); // time
        common.extend_from_slice(&0x21u16.to_le_bytes()); // date
        common.extend_from_slice(&crc.to_le_bytes());
        common.extend_from_slice(&(body.len() as u32).to_le_bytes());
        common.extend_from_slice(&(body.len() as u32).to_le_bytes());
        common.extend_from_slice(&(member.len() as u16).to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes()); // extra length
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        out.extend_from_slice(&common);
        out.extend_from_slice(member.as_bytes());
        out.extend_from_slice(&body);

        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes()); // version made by
        central.extend_from_slice(&common);
        central.extend_from_slice(&0u16.to_le_bytes()); // comment length
        central.extend_from_slice(&0u16.to_le_bytes()); // disk
        central.extend_from_slice(&0u16.to_le_bytes()); // internal attrs
        central.extend_from_slice(&0u32.to_le_bytes()); // external attrs
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(member.as_bytes());
    }
    let cd_offset = out.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&[0; 4]); // disk numbers
    out.extend_from_slice(&(arrays.len() as u16).to_le_bytes());
    out.extend_from_slice(&(arrays.len() as u16).to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

/// Reads every `.npy` member of an uncompressed `.npz`, keyed by name without `.npy`.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, Array>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let ctx = || format!("{} is not a readable .npz", path.display());
    let u16_at = |i: usize| -> Result<usize> {
        bytes.get(i..i + 2).map(|b| u16::from_le_bytes([b[0], b[1]]) as usize).context("truncated zip")
    };
    let u32_at = |i: usize| -> Result<usize> {
        bytes.get(i..i + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize).context("truncated zip")
    };
    // End of central directory: last 22 bytes when there is no comment.
    let eocd = (0..=bytes.len().saturating_sub(22))
        .rev()
        .find(|&i| bytes[i..i + 4] == 0x0605_4b50u32.to_le_bytes())
        .context("no zip end-of-central-directory record")
        .with_context(ctx)?;
    let entries = u16_at(eocd + 10)?;
    let mut p = u32_at(eocd + 16)?;
    let mut out = BTreeMap::new();
    for _ in 0..entries {
        ensure!(u32_at(p)? == 0x0201_4b50, "{}: bad central directory", path.display());
        let method = u16_at(p + 10)?;
        let crc = u32_at(p + 16)? as u32;
        let csize = u32_at(p + 20)?;
        let nlen = u16_at(p + 28)?;
        let elen = u16_at(p + 30)?;
        let clen = u16_at(p + 32)?;
        let local = u32_at(p + 42)?;
        let name = String::from_utf8_lossy(bytes.get(p + 46..p + 46 + nlen).context("truncated zip")?).into_owned();
        p += 46 + nlen + elen + clen;
        ensure!(
            method == 0,
            "{}: member {name} is compressed (method {method}); only stored members are read",
            path.display()
        );
        ensure!(u32_at(local)? == 0x0403_4b50, "{}: bad local header for {name}", path.display());
        let start = local + 30 + u16_at(local + 26)? + u16_at(local + 28)?;
        let body = bytes.get(start..start + csize).context("truncated zip member").with_context(ctx)?;
        ensure!(crc32(body) == crc, "{}: CRC mismatch in {name}", path.display());
        let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
        let arr = parse_npy(body).with_context(|| format!("{}: member {name}", path.display()))?;
        out.insert(key, arr);
    }
    Ok(out)
}

/// One demonstration in the course's (DrQ-v2 replay) layout: row 0 is the
/// reset observation with a zero action and reward 0; row t > 0 holds the
/// observation reached by `act[t]` taken at `obs[t − 1]`, the reward of that
/// step and the discount (all 1; the episode is not terminal). A demo of L rows
/// is L − 1 transitions (see [`Demo::transitions`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Demo {
    pub obs: Vec<[f32; 39]>,
    pub act: Vec<[f32; 4]>,
    pub rew: Vec<f32>,
    pub discount: Vec<f32>,
}

impl Demo {
    pub fn len(&self) -> usize {
        self.obs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.obs.is_empty()
    }

    /// The (s, a) pairs of the demo: `(obs[t − 1], act[t])` for t ≥ 1.
    pub fn transitions(&self) -> impl Iterator<Item = ([f32; 39], [f32; 4])> + '_ {
        (1..self.len()).map(|t| (self.obs[t - 1], self.act[t]))
    }
}

/// The (s, a) pairs of a demo (see [`Demo::transitions`]).
pub fn demo_transitions(d: &Demo) -> Vec<([f32; 39], [f32; 4])> {
    d.transitions().collect()
}

/// Writes a demo with keys `observation` (L,39), `action` (L,4),
/// `reward` (L,1), `discount` (L,1), float32.
pub fn save_demo(path: &Path, demo: &Demo) -> Result<()> {
    let l = demo.len();
    ensure!(demo.act.len() == l && demo.rew.len() == l && demo.discount.len() == l, "demo columns differ in length");
    let obs: Vec<f32> = demo.obs.iter().flatten().copied().collect();
    let act: Vec<f32> = demo.act.iter().flatten().copied().collect();
    write_npz(
        path,
        &[
            ("observation", &[l, 39], &obs),
            ("action", &[l, 4], &act),
            ("reward", &[l, 1], &demo.rew),
            ("discount", &[l, 1], &demo.discount),
        ],
    )
}

fn rows<const N: usize>(
    arrays: &BTreeMap<String, Array>,
    key: &str,
    l: Option<usize>,
    path: &Path,
) -> Result<Vec<[f32; N]>> {
    let a = arrays.get(key).with_context(|| format!("{}: no key {key:?}", path.display()))?;
    let ok = a.shape.len() == 2 && a.shape[1] == N && l.is_none_or(|l| a.shape[0] == l);
    ensure!(ok, "{}: {key} has shape {:?}, expected (L, {N})", path.display(), a.shape);
    Ok(a.data.chunks_exact(N).map(|c| std::array::from_fn(|i| c[i])).collect())
}

/// Reads one demo file written by [`save_demo`] (or by the course's code).
pub fn load_demo(path: &Path) -> Result<Demo> {
    let a = read_npz(path)?;
    let obs = rows::<39>(&a, "observation", None, path)?;
    let l = Some(obs.len());
    let act = rows::<4>(&a, "action", l, path)?;
    let rew = rows::<1>(&a, "reward", l, path)?.into_iter().map(|r| r[0]).collect();
    let discount = rows::<1>(&a, "discount", l, path)?.into_iter().map(|r| r[0]).collect();
    Ok(Demo { obs, act, rew, discount })
}

/// Every `*.npz` in `dir`, sorted by file name (demo_0_…, demo_1_…, …
/// in numeric order of k where names follow `demo_{k}_{len}.npz`).
pub fn demo_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading demo directory {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "npz"))
        .collect();
    let key = |p: &PathBuf| {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let k = stem.strip_prefix("demo_").and_then(|r| r.split('_').next()).and_then(|k| k.parse::<u64>().ok());
        (k.unwrap_or(u64::MAX), stem)
    };
    files.sort_by_key(key);
    Ok(files)
}

/// Loads all demos in `dir` (see [`demo_files`] for the order).
pub fn load_demos(dir: &Path) -> Result<Vec<Demo>> {
    let files = demo_files(dir)?;
    ensure!(!files.is_empty(), "no .npz demos in {}", dir.display());
    files.iter().map(|p| load_demo(p)).collect()
}
