//! MetaImage (`.mhd` header + `.raw` data) writing; reading lives in [`super::mhd_read`].
//! Written files use `ElementDataFile` relative to the header, little endian.

use crate::error::{Error, Result};
use std::path::Path;

/// Element types voxframe writes.
pub trait MetElement: bytemuck::Pod {
    const MET: &'static str;
}
impl MetElement for f32 {
    const MET: &'static str = "MET_FLOAT";
}
impl MetElement for u8 {
    const MET: &'static str = "MET_UCHAR";
}
impl MetElement for u16 {
    const MET: &'static str = "MET_USHORT";
}
impl MetElement for u32 {
    const MET: &'static str = "MET_UINT";
}

/// Writes `data` (x fastest) as `path` (.mhd) and its `.raw` beside it.
/// `origin` is the world position of the first voxel's centre (MetaImage `Offset`).
pub fn write<T: MetElement>(
    path: &Path,
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
    data: &[T],
) -> Result<()> {
    let n: usize = dims.iter().product();
    if data.len() != n {
        return Err(Error::Volume(format!(
            "{} values for a {:?} grid",
            data.len(),
            dims
        )));
    }
    let raw = path.with_extension("raw");
    let raw_name = raw
        .file_name()
        .ok_or_else(|| Error::io(path, "not a file name"))?
        .to_string_lossy()
        .to_string();
    let header = format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\nCompressedData = False\n\
         DimSize = {} {} {}\nElementSpacing = {} {} {}\nOffset = {} {} {}\nElementType = {}\nElementDataFile = {}\n",
        dims[0], dims[1], dims[2], spacing[0], spacing[1], spacing[2], origin[0], origin[1], origin[2], T::MET, raw_name
    );
    // Data first, header last: a header never points at missing or stale data.
    crate::io::write_bytes(&raw, bytemuck::cast_slice::<T, u8>(data))?;
    crate::io::write_bytes(path, header.as_bytes())
}
