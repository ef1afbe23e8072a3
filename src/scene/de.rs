//! Validating field deserialisers: a bad value is refused while it is read, so the
//! error carries the key's path and the value's span (hence its line).
//! Used as `#[serde(deserialize_with = "de::x")]`; the `opt_*` twins suit
//! `Option` fields marked `#[serde(default)]`.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

fn check<E: serde::de::Error>(ok: bool, msg: impl FnOnce() -> String) -> Result<(), E> {
    if ok {
        Ok(())
    } else {
        Err(E::custom(msg()))
    }
}

/// A finite number > 0.
pub fn positive<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    check(v.is_finite() && v > 0.0, || {
        format!("must be a finite number > 0, got {v}")
    })?;
    Ok(v)
}

/// A finite number >= 0.
pub fn non_negative<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    check(v.is_finite() && v >= 0.0, || {
        format!("must be a finite number >= 0, got {v}")
    })?;
    Ok(v)
}

/// Young's modulus (Pa): finite and > 0.
pub fn young<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    check(v.is_finite() && v > 0.0, || {
        format!("Young's modulus must be finite and > 0 Pa, got {v}")
    })?;
    Ok(v)
}

/// Poisson's ratio: in the open interval (-1, 0.5).
pub fn poisson<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    check(v.is_finite() && v > -1.0 && v < 0.5, || {
        format!("Poisson's ratio must lie in the open interval (-1, 0.5), got {v}")
    })?;
    Ok(v)
}

/// Density (kg/m³): finite and > 0.
pub fn density<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    check(v.is_finite() && v > 0.0, || {
        format!("density must be finite and > 0 kg/m^3, got {v}")
    })?;
    Ok(v)
}

/// An integer >= 1.
pub fn count<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let v = u32::deserialize(d)?;
    check(v >= 1, || format!("must be an integer >= 1, got {v}"))?;
    Ok(v)
}

/// An integer >= 1 (sizes that may exceed u32).
pub fn count_usize<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let v = u64::deserialize(d)?;
    check(v >= 1, || format!("must be an integer >= 1, got {v}"))?;
    usize::try_from(v).map_err(|_| D::Error::custom(format!("{v} is too large")))
}

/// A segmentation label: integer >= 1 (0 means empty).
pub fn label<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let v = u32::deserialize(d)?;
    check(v >= 1, || {
        "labels are integers >= 1 (0 means empty space)".to_string()
    })?;
    Ok(v)
}

/// A point or vector with finite components.
pub fn finite3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = <[f64; 3]>::deserialize(d)?;
    check(v.iter().all(|x| x.is_finite()), || {
        format!("components must be finite, got {v:?}")
    })?;
    Ok(v)
}

/// A size: three finite components > 0.
pub fn size3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = <[f64; 3]>::deserialize(d)?;
    check(v.iter().all(|x| x.is_finite() && *x > 0.0), || {
        format!("sizes must be finite and > 0, got {v:?}")
    })?;
    Ok(v)
}

/// An axis-aligned box `[[min x, y, z], [max x, y, z]]` with min < max on every axis.
pub fn aabb<'de, D: Deserializer<'de>>(d: D) -> Result<[[f64; 3]; 2], D::Error> {
    let [lo, hi] = <[[f64; 3]; 2]>::deserialize(d)?;
    check(lo.iter().chain(hi.iter()).all(|x| x.is_finite()), || {
        format!("box corners must be finite, got {lo:?} {hi:?}")
    })?;
    check((0..3).all(|a| lo[a] < hi[a]), || {
        format!("box must be [[min], [max]] with min < max on every axis, got {lo:?} {hi:?}")
    })?;
    Ok([lo, hi])
}

macro_rules! optional {
    ($($opt:ident => $f:ident : $t:ty),* $(,)?) => {$(
        #[doc = concat!("`Option` twin of [`", stringify!($f), "`].")]
        pub fn $opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<$t>, D::Error> {
            $f(d).map(Some)
        }
    )*};
}

optional!(
    opt_positive => positive: f64,
    opt_non_negative => non_negative: f64,
    opt_young => young: f64,
    opt_poisson => poisson: f64,
    opt_density => density: f64,
    opt_label => label: u32,
    opt_finite3 => finite3: [f64; 3],
    opt_size3 => size3: [f64; 3],
    opt_aabb => aabb: [[f64; 3]; 2],
);
