//! TraCI's typed values: a one-byte type tag followed by the payload (TraCI docs, "Data types").

use super::codec::{DecodeError, Reader, Writer};
use super::constants as c;
use serde::{Deserialize, Serialize};

/// Compound values may nest; SUMO nests at most a few levels, so deeper input is malformed.
pub const MAX_NESTING: usize = 16;

/// A point in network coordinates, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Position2D {
    /// x (towards east), m.
    pub x: f64,
    /// y (towards north), m.
    pub y: f64,
}

/// A point in network coordinates with height, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Position3D {
    /// x (towards east), m.
    pub x: f64,
    /// y (towards north), m.
    pub y: f64,
    /// Height, m.
    pub z: f64,
}

/// A position on a road: edge id, offset along the lane (m) and lane index.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RoadPosition {
    /// Edge ID.
    pub road_id: String,
    /// Distance from the lane's start, m.
    pub pos: f64,
    /// Lane index on the edge (0 = rightmost).
    pub lane_index: u8,
}

/// RGBA, 0–255 each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Color {
    /// Red, 0–255.
    pub r: u8,
    /// Green, 0–255.
    pub g: u8,
    /// Blue, 0–255.
    pub b: u8,
    /// Alpha (opacity), 0–255; 255 is opaque.
    pub a: u8,
}

/// Every TraCI data type SUMO 1.15 sends or accepts.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Geo-coordinates, degrees.
    LonLat {
        /// Longitude, degrees.
        lon: f64,
        /// Latitude, degrees.
        lat: f64,
    },
    /// A point in network coordinates, m (`POSITION_2D`).
    Pos2D(Position2D),
    /// Geo-coordinates with altitude (degrees, degrees, m).
    LonLatAlt {
        /// Longitude, degrees.
        lon: f64,
        /// Latitude, degrees.
        lat: f64,
        /// Altitude, m.
        alt: f64,
    },
    /// A point in network coordinates with height, m (`POSITION_3D`).
    Pos3D(Position3D),
    /// A position on a road: edge, offset along the lane and lane index (`POSITION_ROADMAP`).
    Roadmap(RoadPosition),
    /// Lower-left and upper-right corners.
    BoundingBox {
        /// Lower-left corner, m.
        min: Position2D,
        /// Upper-right corner, m.
        max: Position2D,
    },
    /// A shape's points in network coordinates, m (`TYPE_POLYGON`).
    Polygon(Vec<Position2D>),
    /// An unsigned byte (`TYPE_UBYTE`).
    UByte(u8),
    /// A signed byte (`TYPE_BYTE`).
    Byte(i8),
    /// A 32-bit integer (`TYPE_INTEGER`).
    Int(i32),
    /// A double (`TYPE_DOUBLE`).
    Double(f64),
    /// A string (`TYPE_STRING`), IDs included.
    String(String),
    /// A list of strings (`TYPE_STRINGLIST`), e.g. ID lists.
    StringList(Vec<String>),
    /// Values of mixed types, in order (`TYPE_COMPOUND`): collisions, stop data, setter arguments.
    Compound(Vec<Value>),
    /// A list of doubles (`TYPE_DOUBLELIST`).
    DoubleList(Vec<f64>),
    /// An RGBA colour (`TYPE_COLOR`).
    Color(Color),
}

/// Type tag of the bounding box (TraCI docs list it; the generated mirror of 1.15's header does not).
pub const TYPE_BOUNDINGBOX: u8 = 0x05;

impl Value {
    /// The type's name, for error messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::LonLat { .. } => "lon/lat position",
            Value::Pos2D(_) => "2D position",
            Value::LonLatAlt { .. } => "lon/lat/alt position",
            Value::Pos3D(_) => "3D position",
            Value::Roadmap(_) => "road position",
            Value::BoundingBox { .. } => "bounding box",
            Value::Polygon(_) => "polygon",
            Value::UByte(_) => "ubyte",
            Value::Byte(_) => "byte",
            Value::Int(_) => "int",
            Value::Double(_) => "double",
            Value::String(_) => "string",
            Value::StringList(_) => "string list",
            Value::Compound(_) => "compound",
            Value::DoubleList(_) => "double list",
            Value::Color(_) => "color",
        }
    }

    /// Reads a tag and its payload.
    pub fn decode(r: &mut Reader<'_>) -> Result<Value, DecodeError> {
        Self::decode_nested(r, 0)
    }

    fn decode_nested(r: &mut Reader<'_>, depth: usize) -> Result<Value, DecodeError> {
        let offset = r.position();
        let tag = r.u8()?;
        Ok(match tag {
            c::POSITION_LON_LAT => Value::LonLat { lon: r.f64()?, lat: r.f64()? },
            c::POSITION_2D => Value::Pos2D(pos2d(r)?),
            c::POSITION_LON_LAT_ALT => Value::LonLatAlt { lon: r.f64()?, lat: r.f64()?, alt: r.f64()? },
            c::POSITION_3D => Value::Pos3D(Position3D { x: r.f64()?, y: r.f64()?, z: r.f64()? }),
            c::POSITION_ROADMAP => {
                Value::Roadmap(RoadPosition { road_id: r.string()?, pos: r.f64()?, lane_index: r.u8()? })
            }
            TYPE_BOUNDINGBOX => Value::BoundingBox { min: pos2d(r)?, max: pos2d(r)? },
            c::TYPE_POLYGON => {
                let n = r.shape_len()?;
                Value::Polygon((0..n).map(|_| pos2d(r)).collect::<Result<_, _>>()?)
            }
            c::TYPE_UBYTE => Value::UByte(r.u8()?),
            c::TYPE_BYTE => Value::Byte(r.i8()?),
            c::TYPE_INTEGER => Value::Int(r.i32()?),
            c::TYPE_DOUBLE => Value::Double(r.f64()?),
            c::TYPE_STRING => Value::String(r.string()?),
            c::TYPE_STRINGLIST => Value::StringList(r.string_list()?),
            c::TYPE_COMPOUND => {
                if depth >= MAX_NESTING {
                    return Err(DecodeError::TooDeep { max: MAX_NESTING });
                }
                let n = r.count(1)?;
                let items = (0..n).map(|_| Self::decode_nested(r, depth + 1)).collect::<Result<_, _>>()?;
                Value::Compound(items)
            }
            c::TYPE_DOUBLELIST => {
                let n = r.count(8)?;
                Value::DoubleList((0..n).map(|_| r.f64()).collect::<Result<_, _>>()?)
            }
            c::TYPE_COLOR => Value::Color(Color { r: r.u8()?, g: r.u8()?, b: r.u8()?, a: r.u8()? }),
            tag => return Err(DecodeError::UnknownType { offset, tag }),
        })
    }

    /// Writes the tag and payload.
    pub fn encode(&self, w: &mut Writer) {
        match self {
            Value::LonLat { lon, lat } => w.u8(c::POSITION_LON_LAT).f64(*lon).f64(*lat),
            Value::Pos2D(p) => w.u8(c::POSITION_2D).f64(p.x).f64(p.y),
            Value::LonLatAlt { lon, lat, alt } => w.u8(c::POSITION_LON_LAT_ALT).f64(*lon).f64(*lat).f64(*alt),
            Value::Pos3D(p) => w.u8(c::POSITION_3D).f64(p.x).f64(p.y).f64(p.z),
            Value::Roadmap(p) => w.u8(c::POSITION_ROADMAP).string(&p.road_id).f64(p.pos).u8(p.lane_index),
            Value::BoundingBox { min, max } => w.u8(TYPE_BOUNDINGBOX).f64(min.x).f64(min.y).f64(max.x).f64(max.y),
            Value::Polygon(points) => {
                w.u8(c::TYPE_POLYGON);
                match u8::try_from(points.len()) {
                    Ok(n) if n > 0 => w.u8(n),
                    _ => w.u8(0).len_i32(points.len()),
                };
                for p in points {
                    w.f64(p.x).f64(p.y);
                }
                w
            }
            Value::UByte(v) => w.u8(c::TYPE_UBYTE).u8(*v),
            Value::Byte(v) => w.u8(c::TYPE_BYTE).i8(*v),
            Value::Int(v) => w.u8(c::TYPE_INTEGER).i32(*v),
            Value::Double(v) => w.u8(c::TYPE_DOUBLE).f64(*v),
            Value::String(v) => w.u8(c::TYPE_STRING).string(v),
            Value::StringList(v) => w.u8(c::TYPE_STRINGLIST).string_list(v),
            Value::Compound(items) => {
                w.u8(c::TYPE_COMPOUND).len_i32(items.len());
                for item in items {
                    item.encode(w);
                }
                w
            }
            Value::DoubleList(v) => {
                w.u8(c::TYPE_DOUBLELIST).len_i32(v.len());
                for x in v {
                    w.f64(*x);
                }
                w
            }
            Value::Color(col) => w.u8(c::TYPE_COLOR).u8(col.r).u8(col.g).u8(col.b).u8(col.a),
        };
    }
}

fn pos2d(r: &mut Reader<'_>) -> Result<Position2D, DecodeError> {
    Ok(Position2D { x: r.f64()?, y: r.f64()? })
}

/// A value had another type than the command promises.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("expected {expected}, got {found}")]
pub struct TypeMismatch {
    /// The type the command promises, e.g. `"double"`.
    pub expected: &'static str,
    /// The type that came (or `"end of compound"`).
    pub found: String,
}

/// Conversion from a decoded [`Value`] into the Rust type a getter returns.
pub trait FromValue: Sized {
    /// The TraCI type's name, for [`TypeMismatch::expected`].
    const EXPECTED: &'static str;
    /// The Rust value, or a [`TypeMismatch`] when `v` has another type.
    fn from_value(v: Value) -> Result<Self, TypeMismatch>;
}

fn mismatch<T: FromValue>(v: &Value) -> TypeMismatch {
    TypeMismatch { expected: T::EXPECTED, found: v.type_name().to_string() }
}

macro_rules! from_value {
    ($t:ty, $name:literal, $($pat:pat => $out:expr),+) => {
        impl FromValue for $t {
            const EXPECTED: &'static str = $name;
            fn from_value(v: Value) -> Result<Self, TypeMismatch> {
                match v {
                    $($pat => Ok($out),)+
                    other => Err(mismatch::<Self>(&other)),
                }
            }
        }
    };
}

from_value!(f64, "double", Value::Double(x) => x);
from_value!(i32, "int", Value::Int(x) => x);
from_value!(u8, "ubyte", Value::UByte(x) => x);
from_value!(i8, "byte", Value::Byte(x) => x);
from_value!(String, "string", Value::String(x) => x);
from_value!(Vec<String>, "string list", Value::StringList(x) => x);
from_value!(Vec<f64>, "double list", Value::DoubleList(x) => x);
from_value!(Position2D, "2D position", Value::Pos2D(p) => p);
from_value!(Position3D, "3D position", Value::Pos3D(p) => p);
from_value!(RoadPosition, "road position", Value::Roadmap(p) => p);
from_value!(Vec<Position2D>, "polygon", Value::Polygon(p) => p);
from_value!(Color, "color", Value::Color(col) => col);
from_value!(Vec<Value>, "compound", Value::Compound(items) => items);

impl FromValue for Value {
    const EXPECTED: &'static str = "any value";
    fn from_value(v: Value) -> Result<Self, TypeMismatch> {
        Ok(v)
    }
}

/// Reads typed fields out of a compound in order (collisions, lane links, ...).
pub struct CompoundReader {
    items: std::vec::IntoIter<Value>,
}

impl CompoundReader {
    /// A reader over the items of a compound; a [`TypeMismatch`] when `v` is not one.
    pub fn new(v: Value) -> Result<Self, TypeMismatch> {
        Ok(Self { items: Vec::<Value>::from_value(v)?.into_iter() })
    }

    /// The next item as a `T`; a [`TypeMismatch`] when it has another type or the compound has ended.
    // Not `Iterator::next`: every call names the type it reads (`r.next::<f64>()?`), which an
    // iterator's one `Item` type cannot.
    #[allow(clippy::should_implement_trait)]
    pub fn next<T: FromValue>(&mut self) -> Result<T, TypeMismatch> {
        let v = self.items.next().ok_or(TypeMismatch { expected: T::EXPECTED, found: "end of compound".into() })?;
        T::from_value(v)
    }

    /// SUMO sends booleans inside compounds as ubyte (or byte) 0/1.
    pub fn next_bool(&mut self) -> Result<bool, TypeMismatch> {
        match self.items.next() {
            Some(Value::UByte(b)) => Ok(b != 0),
            Some(Value::Byte(b)) => Ok(b != 0),
            Some(other) => Err(TypeMismatch { expected: "bool byte", found: other.type_name().into() }),
            None => Err(TypeMismatch { expected: "bool byte", found: "end of compound".into() }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn one_of_each() -> Vec<Value> {
        let p = Position2D { x: 1.5, y: -2.25 };
        vec![
            Value::LonLat { lon: 13.4, lat: 52.5 },
            Value::Pos2D(p),
            Value::LonLatAlt { lon: 1.0, lat: 2.0, alt: 3.0 },
            Value::Pos3D(Position3D { x: 1.0, y: 2.0, z: 3.0 }),
            Value::Roadmap(RoadPosition { road_id: "edge_0".into(), pos: 12.5, lane_index: 1 }),
            Value::BoundingBox { min: p, max: Position2D { x: 9.0, y: 9.0 } },
            Value::Polygon(vec![p; 3]),
            Value::Polygon(vec![p; 300]),
            Value::Polygon(vec![]),
            Value::UByte(255),
            Value::Byte(-7),
            Value::Int(-1_073_741_824),
            Value::Double(f64::MIN_POSITIVE),
            Value::String("ä-vehicle".into()),
            Value::StringList(vec!["a".into(), String::new(), "c".into()]),
            Value::Compound(vec![Value::Int(2), Value::Compound(vec![Value::String("x".into())])]),
            Value::DoubleList(vec![0.5, -1.0]),
            Value::Color(Color { r: 255, g: 0, b: 128, a: 7 }),
        ]
    }

    #[test]
    fn every_type_round_trips() {
        for v in one_of_each() {
            let mut w = Writer::new();
            v.encode(&mut w);
            let bytes = w.into_bytes();
            let mut r = Reader::new(&bytes);
            assert_eq!(Value::decode(&mut r).unwrap(), v);
            assert!(r.is_empty(), "{v:?} left bytes");
        }
    }

    #[test]
    fn known_encodings_are_byte_exact() {
        let mut w = Writer::new();
        Value::Double(1.0).encode(&mut w);
        Value::String("ab".into()).encode(&mut w);
        Value::Color(Color { r: 1, g: 2, b: 3, a: 4 }).encode(&mut w);
        Value::Int(258).encode(&mut w);
        assert_eq!(
            w.as_bytes(),
            [0x0b, 0x3f, 0xf0, 0, 0, 0, 0, 0, 0, 0x0c, 0, 0, 0, 2, b'a', b'b', 0x11, 1, 2, 3, 4, 0x09, 0, 0, 1, 2]
        );
    }

    #[test]
    fn nesting_is_bounded() {
        let mut bytes = Vec::new();
        for _ in 0..100 {
            bytes.extend_from_slice(&[c::TYPE_COMPOUND, 0, 0, 0, 1]);
        }
        bytes.extend_from_slice(&[c::TYPE_UBYTE, 0]);
        assert_eq!(Value::decode(&mut Reader::new(&bytes)), Err(DecodeError::TooDeep { max: MAX_NESTING }));
    }

    #[test]
    fn from_value_reports_the_mismatch() {
        let err = f64::from_value(Value::String("x".into())).unwrap_err();
        assert_eq!(err.to_string(), "expected double, got string");
    }
}
