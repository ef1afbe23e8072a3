//! MetaImage (`.mhd`) reading: 2-D or 3-D, one channel, uncompressed, with the data
//! in a separate file (`ElementDataFile` relative to the header) or after the
//! header (`ElementDataFile = LOCAL`). Element types MET_UCHAR, MET_CHAR, MET_USHORT,
//! MET_SHORT, MET_UINT, MET_INT, MET_FLOAT and MET_DOUBLE, either byte order
//! (`BinaryDataByteOrderMSB` / `ElementByteOrderMSB`); `HeaderSize` is honoured
//! (-1: data at the end of the file). Values are returned as f32 (exact for
//! integers up to 2^24). A `TransformMatrix` other than identity is refused:
//! voxframe grids are axis-aligned.
//!
//! `Offset` is the world position of the first voxel's centre, as written by
//! [`super::mhd::write`].
//!
//! ```no_run
//! let img = voxframe::voxel::mhd_read::read(std::path::Path::new("knee.mhd")).unwrap();
//! println!("{:?} voxels of {:?} m, {}", img.dims, img.spacing, img.element);
//! ```

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// A MetaImage read into memory.
#[derive(Clone, Debug, PartialEq)]
pub struct MetaImage {
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub offset: [f64; 3],
    /// Values, x fastest.
    pub data: Vec<f32>,
    /// The `ElementType` as written (e.g. `MET_USHORT`).
    pub element: String,
}

/// Where the data lives.
#[derive(Clone, Debug, PartialEq)]
pub enum DataFile {
    /// After the header, in the same file, starting at this byte.
    Local(usize),
    File(PathBuf),
}

/// The header of a MetaImage, enough to size the grid before reading any data.
#[derive(Clone, Debug, PartialEq)]
pub struct MetaHeader {
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub offset: [f64; 3],
    pub element: String,
    pub msb: bool,
    /// Bytes to skip in the data file (-1: the data is the file's end).
    pub header_size: i64,
    pub data_file: DataFile,
}

impl MetaHeader {
    pub fn voxel_count(&self) -> usize {
        self.dims.iter().product()
    }
    /// Bytes per element.
    pub fn element_size(&self) -> usize {
        element_size(&self.element).unwrap_or(0)
    }
}

fn element_size(t: &str) -> Option<usize> {
    Some(match t {
        "MET_UCHAR" | "MET_CHAR" => 1,
        "MET_USHORT" | "MET_SHORT" => 2,
        "MET_UINT" | "MET_INT" | "MET_FLOAT" => 4,
        "MET_DOUBLE" => 8,
        _ => return None,
    })
}

fn bad(path: &Path, msg: impl std::fmt::Display) -> Error {
    Error::Volume(format!("{}: {msg}", path.display()))
}

fn numbers<T: std::str::FromStr>(path: &Path, key: &str, v: &str) -> Result<Vec<T>> {
    v.split_whitespace()
        .map(|t| {
            t.parse::<T>()
                .map_err(|_| bad(path, format!("{key}: cannot read \"{t}\" as a number")))
        })
        .collect()
}

fn truthy(v: &str) -> bool {
    matches!(v.to_ascii_lowercase().as_str(), "true" | "1" | "yes")
}

/// Reads only the header of `path`.
pub fn read_header(path: &Path) -> Result<MetaHeader> {
    use std::io::Read;
    // Headers are small; with LOCAL data the file may be large, so read its start only.
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(1 << 20).read_to_end(&mut bytes))
        .map_err(|e| Error::io(path, e))?;
    parse_header(path, &bytes)
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<MetaHeader> {
    let mut ndims: Option<usize> = None;
    let mut dims: Option<Vec<usize>> = None;
    let mut spacing: Option<Vec<f64>> = None;
    let mut offset: Option<Vec<f64>> = None;
    let mut element: Option<String> = None;
    let mut msb = false;
    let mut header_size = 0i64;
    let mut data_file: Option<DataFile> = None;
    let mut pos = 0usize;
    while pos < bytes.len() && data_file.is_none() {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |i| pos + i + 1);
        let line = String::from_utf8_lossy(&bytes[pos..end]);
        pos = end;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((k, v)) = line.split_once('=') else {
            return Err(bad(
                path,
                format!("not a MetaImage header line: \"{line}\""),
            ));
        };
        let (k, v) = (k.trim(), v.trim());
        match k.to_ascii_lowercase().as_str() {
            "ndims" => {
                let n: Vec<usize> = numbers(path, k, v)?;
                ndims = n.first().copied();
            }
            "dimsize" => dims = Some(numbers(path, k, v)?),
            "elementspacing" => spacing = Some(numbers(path, k, v)?),
            "elementsize" if spacing.is_none() => spacing = Some(numbers(path, k, v)?),
            "offset" | "origin" | "position" => offset = Some(numbers(path, k, v)?),
            "elementtype" => element = Some(v.to_ascii_uppercase()),
            "binarydatabyteordermsb" | "elementbyteordermsb" => msb = truthy(v),
            "compresseddata" if truthy(v) => {
                return Err(bad(path, "compressed MetaImage data is not supported"))
            }
            "binarydata" if !truthy(v) => {
                return Err(bad(path, "ASCII MetaImage data is not supported"))
            }
            "elementnumberofchannels" if v != "1" => {
                return Err(bad(
                    path,
                    format!("{v} channels per voxel: only 1 is supported"),
                ))
            }
            "headersize" => {
                header_size = v
                    .parse()
                    .map_err(|_| bad(path, format!("HeaderSize: bad value \"{v}\"")))?
            }
            "transformmatrix" | "rotation" | "orientation" => {
                let m: Vec<f64> = numbers(path, k, v)?;
                let n = (m.len() as f64).sqrt() as usize;
                let identity = n * n == m.len()
                    && (0..m.len())
                        .all(|i| (m[i] - f64::from(u8::from(i % (n + 1) == 0))).abs() < 1e-9);
                if !identity {
                    return Err(bad(
                        path,
                        "rotated images (TransformMatrix not identity) are not supported",
                    ));
                }
            }
            "elementdatafile" => {
                data_file = Some(if v.eq_ignore_ascii_case("LOCAL") {
                    DataFile::Local(pos)
                } else if v.eq_ignore_ascii_case("LIST") || v.contains('%') || v.contains(' ') {
                    return Err(bad(
                        path,
                        format!("ElementDataFile = {v}: only one data file or LOCAL is supported"),
                    ));
                } else {
                    let p = Path::new(v);
                    DataFile::File(if p.is_absolute() {
                        p.to_path_buf()
                    } else {
                        path.parent().unwrap_or(Path::new(".")).join(p)
                    })
                });
            }
            _ => {}
        }
    }
    let data_file = data_file.ok_or_else(|| bad(path, "no ElementDataFile in the header"))?;
    let dims = dims.ok_or_else(|| bad(path, "no DimSize in the header"))?;
    let nd = ndims.unwrap_or(dims.len());
    if !(2..=3).contains(&nd) {
        return Err(bad(
            path,
            format!("NDims = {nd}: only 2-D and 3-D images are supported"),
        ));
    }
    if dims.len() != nd {
        return Err(bad(
            path,
            format!("DimSize has {} values for NDims = {nd}", dims.len()),
        ));
    }
    if dims.contains(&0) {
        return Err(bad(path, format!("DimSize {dims:?} has a zero size")));
    }
    let fill = |v: Option<Vec<f64>>, key: &str, default: f64| -> Result<[f64; 3]> {
        let v = v.unwrap_or_else(|| vec![default; nd]);
        if v.len() != nd {
            return Err(bad(
                path,
                format!("{key} has {} values for NDims = {nd}", v.len()),
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(bad(path, format!("{key} {v:?} is not finite")));
        }
        Ok([v[0], v[1], if nd == 3 { v[2] } else { v[0] }])
    };
    let spacing = fill(spacing, "ElementSpacing", 1.0)?;
    if spacing.iter().any(|&s| s <= 0.0) {
        return Err(bad(path, format!("ElementSpacing {spacing:?} must be > 0")));
    }
    let mut offset = fill(offset, "Offset", 0.0)?;
    if nd == 2 {
        offset[2] = 0.0;
    }
    let element = element.ok_or_else(|| bad(path, "no ElementType in the header"))?;
    if element_size(&element).is_none() {
        return Err(bad(path, format!(
            "ElementType {element} is not supported (use MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT or MET_DOUBLE)"
        )));
    }
    let dims = [dims[0], dims[1], if nd == 3 { dims[2] } else { 1 }];
    dims.iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| bad(path, format!("DimSize {dims:?} is too large")))?;
    Ok(MetaHeader {
        dims,
        spacing,
        offset,
        element,
        msb,
        header_size,
        data_file,
    })
}

/// Reads a MetaImage. Errors name the file: missing data file, truncated data,
/// data larger than DimSize says (dims mismatch), unsupported types.
pub fn read(path: &Path) -> Result<MetaImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let h = parse_header(path, &bytes)?;
    let n = h.voxel_count();
    let es = h.element_size();
    let need = n
        .checked_mul(es)
        .ok_or_else(|| bad(path, "image too large"))?;
    let describe = || format!("DimSize {:?} of {} needs {need} bytes", h.dims, h.element);
    let (data_path, raw): (PathBuf, Vec<u8>) = match &h.data_file {
        DataFile::Local(at) => (path.to_path_buf(), bytes[*at..].to_vec()),
        DataFile::File(p) => {
            let len = std::fs::metadata(p).map_err(|e| Error::io(p, e))?.len();
            // Check the size before reading, so a wrong header cannot allocate wildly.
            let want = (need as u64).saturating_add(h.header_size.max(0) as u64);
            if len < want {
                return Err(bad(
                    p,
                    format!(
                        "truncated: has {len} bytes, {} (+ HeaderSize {})",
                        describe(),
                        h.header_size.max(0)
                    ),
                ));
            }
            (p.clone(), std::fs::read(p).map_err(|e| Error::io(p, e))?)
        }
    };
    let body: &[u8] = if h.header_size < 0 {
        if raw.len() < need {
            return Err(bad(
                &data_path,
                format!("truncated: has {} bytes, {}", raw.len(), describe()),
            ));
        }
        &raw[raw.len() - need..]
    } else {
        let skip = (h.header_size as usize).min(raw.len());
        let body = &raw[skip..];
        if body.len() < need {
            return Err(bad(
                &data_path,
                format!("truncated: has {} data bytes, {}", body.len(), describe()),
            ));
        }
        if body.len() > need {
            return Err(bad(
                &data_path,
                format!(
                    "has {} data bytes but {}: DimSize does not match the data",
                    body.len(),
                    describe()
                ),
            ));
        }
        body
    };
    let data = decode(body, &h.element, h.msb, n);
    Ok(MetaImage {
        dims: h.dims,
        spacing: h.spacing,
        offset: h.offset,
        data,
        element: h.element,
    })
}

fn decode(b: &[u8], element: &str, msb: bool, n: usize) -> Vec<f32> {
    macro_rules! conv {
        ($t:ty, $w:expr) => {
            (0..n)
                .map(|i| {
                    let mut a = [0u8; $w];
                    a.copy_from_slice(&b[i * $w..(i + 1) * $w]);
                    (if msb {
                        <$t>::from_be_bytes(a)
                    } else {
                        <$t>::from_le_bytes(a)
                    }) as f32
                })
                .collect()
        };
    }
    match element {
        "MET_UCHAR" => b[..n].iter().map(|&v| v as f32).collect(),
        "MET_CHAR" => b[..n].iter().map(|&v| v as i8 as f32).collect(),
        "MET_USHORT" => conv!(u16, 2),
        "MET_SHORT" => conv!(i16, 2),
        "MET_UINT" => conv!(u32, 4),
        "MET_INT" => conv!(i32, 4),
        "MET_FLOAT" => conv!(f32, 4),
        _ => conv!(f64, 8),
    }
}
