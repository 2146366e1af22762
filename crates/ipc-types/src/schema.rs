//! Self-description of every message: field names, element types, byte offsets and units.
//!
//! Generic tools (`tail`, the recorder) decode any topic through these schemas instead of a
//! hand-written match per type. The [`message!`](crate::message) macro builds a struct and its
//! schema from one field list, taking offsets from `offset_of!` and element types from the Rust
//! field types, so the two cannot drift apart.

use serde_json::{Map, Number, Value};

/// An MCAP channel of a message's exact bytes (the recorder writes one per topic; replay and
/// the live view's replay read them), its schema named by the iceoryx2 type name.
pub const RAW_ENCODING: &str = "seeing_eye.raw";
/// That schema's encoding: the layout (field names, types, offsets, units) as JSON.
pub const LAYOUT_ENCODING: &str = "seeing_eye.layout";

/// A primitive element type, little endian on the wire (all targets we run on are).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    U8,
    U16,
    U32,
    U64,
    I8,
    I16,
    I32,
    I64,
    F32,
    F64,
}

impl Scalar {
    pub const fn size(self) -> usize {
        match self {
            Scalar::U8 | Scalar::I8 => 1,
            Scalar::U16 | Scalar::I16 => 2,
            Scalar::U32 | Scalar::I32 | Scalar::F32 => 4,
            Scalar::U64 | Scalar::I64 | Scalar::F64 => 8,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            Scalar::U8 => "u8",
            Scalar::U16 => "u16",
            Scalar::U32 => "u32",
            Scalar::U64 => "u64",
            Scalar::I8 => "i8",
            Scalar::I16 => "i16",
            Scalar::I32 => "i32",
            Scalar::I64 => "i64",
            Scalar::F32 => "f32",
            Scalar::F64 => "f64",
        }
    }

    fn read(self, b: &[u8]) -> Value {
        fn arr<const N: usize>(b: &[u8]) -> [u8; N] {
            let mut a = [0u8; N];
            a.copy_from_slice(&b[..N]);
            a
        }
        match self {
            Scalar::U8 => Value::from(b[0]),
            Scalar::U16 => Value::from(u16::from_le_bytes(arr(b))),
            Scalar::U32 => Value::from(u32::from_le_bytes(arr(b))),
            Scalar::U64 => Value::from(u64::from_le_bytes(arr(b))),
            Scalar::I8 => Value::from(b[0] as i8),
            Scalar::I16 => Value::from(i16::from_le_bytes(arr(b))),
            Scalar::I32 => Value::from(i32::from_le_bytes(arr(b))),
            Scalar::I64 => Value::from(i64::from_le_bytes(arr(b))),
            // JSON has no NaN or infinity; a null says "not a finite number" without lying.
            Scalar::F32 => float_value(f32::from_le_bytes(arr(b)) as f64),
            Scalar::F64 => float_value(f64::from_le_bytes(arr(b))),
        }
    }

    fn write(self, v: &Value, out: &mut [u8]) -> Result<(), String> {
        macro_rules! int {
            ($t:ty, $get:ident) => {{
                let x = v
                    .$get()
                    .ok_or_else(|| format!("expected an integer, got {v}"))?;
                let x = <$t>::try_from(x)
                    .map_err(|_| format!("{x} out of range for {}", self.name()))?;
                out[..self.size()].copy_from_slice(&x.to_le_bytes());
            }};
        }
        match self {
            Scalar::U8 => int!(u8, as_u64),
            Scalar::U16 => int!(u16, as_u64),
            Scalar::U32 => int!(u32, as_u64),
            Scalar::U64 => int!(u64, as_u64),
            Scalar::I8 => int!(i8, as_i64),
            Scalar::I16 => int!(i16, as_i64),
            Scalar::I32 => int!(i32, as_i64),
            Scalar::I64 => int!(i64, as_i64),
            Scalar::F32 => {
                let x = v
                    .as_f64()
                    .ok_or_else(|| format!("expected a number, got {v}"))?
                    as f32;
                out[..4].copy_from_slice(&x.to_le_bytes());
            }
            Scalar::F64 => {
                let x = v
                    .as_f64()
                    .ok_or_else(|| format!("expected a number, got {v}"))?;
                out[..8].copy_from_slice(&x.to_le_bytes());
            }
        }
        Ok(())
    }
}

fn float_value(x: f64) -> Value {
    Number::from_f64(x)
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

/// What one field holds.
#[derive(Debug, Clone, Copy)]
pub enum FieldKind {
    /// `count` consecutive scalars (count 1: a plain scalar).
    Scalar(Scalar),
    /// A NUL-padded UTF-8 string of `count` bytes ([`FixedStr`](crate::FixedStr)).
    Str,
    /// A nested message part (the header), `count` of them.
    Struct(&'static Schema),
}

impl FieldKind {
    pub const fn element_size(&self) -> usize {
        match self {
            FieldKind::Scalar(s) => s.size(),
            FieldKind::Str => 1,
            FieldKind::Struct(s) => s.size,
        }
    }

    pub fn type_label(&self) -> String {
        match self {
            FieldKind::Scalar(s) => s.name().to_string(),
            FieldKind::Str => "str".to_string(),
            FieldKind::Struct(s) => s.name.to_string(),
        }
    }
}

/// One named field of a message.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    pub name: &'static str,
    pub kind: FieldKind,
    /// Byte offset from the start of the message.
    pub offset: usize,
    /// Number of elements: 1 for a scalar, N for an array, bytes for a string.
    pub count: usize,
    /// Whether the field is an array in the struct (a `[T; 1]` is still an array).
    pub is_array: bool,
    /// SI unit, or "" where none applies.
    pub unit: &'static str,
}

impl Field {
    pub const fn byte_len(&self) -> usize {
        self.kind.element_size() * self.count
    }
}

/// The layout of one message type.
#[derive(Debug)]
pub struct Schema {
    /// Short name, e.g. `LowState`.
    pub name: &'static str,
    /// The versioned iceoryx2 type name, e.g. `seeing_eye::LowState.v1` (empty for parts).
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: &'static [Field],
}

/// Why bytes could not be turned into a value or back.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SchemaError {
    #[error("{schema}: payload is {actual} bytes, the schema needs {expected}")]
    WrongSize {
        schema: &'static str,
        expected: usize,
        actual: usize,
    },
    #[error("{schema}: unknown field `{field}`")]
    UnknownField { schema: &'static str, field: String },
    #[error("{schema}.{field}: {reason}")]
    BadValue {
        schema: &'static str,
        field: String,
        reason: String,
    },
    #[error("{schema}: expected a JSON object")]
    NotAnObject { schema: &'static str },
}

impl Schema {
    /// Decodes a payload into JSON, field by field. Fixed strings become strings, arrays
    /// become arrays, nested parts become objects.
    pub fn decode(&self, bytes: &[u8]) -> Result<Value, SchemaError> {
        if bytes.len() != self.size {
            return Err(SchemaError::WrongSize {
                schema: self.name,
                expected: self.size,
                actual: bytes.len(),
            });
        }
        Ok(self.decode_unchecked(bytes))
    }

    fn decode_unchecked(&self, bytes: &[u8]) -> Value {
        let mut map = Map::new();
        for f in self.fields {
            let b = &bytes[f.offset..f.offset + f.byte_len()];
            let v = match f.kind {
                FieldKind::Str => {
                    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
                    Value::String(String::from_utf8_lossy(&b[..end]).into_owned())
                }
                FieldKind::Scalar(s) if !f.is_array => s.read(b),
                FieldKind::Scalar(s) => {
                    Value::Array(b.chunks_exact(s.size()).map(|c| s.read(c)).collect())
                }
                FieldKind::Struct(inner) if !f.is_array => inner.decode_unchecked(b),
                FieldKind::Struct(inner) => Value::Array(
                    b.chunks_exact(inner.size)
                        .map(|c| inner.decode_unchecked(c))
                        .collect(),
                ),
            };
            map.insert(f.name.to_string(), v);
        }
        Value::Object(map)
    }

    /// Writes the fields named in `value` into `out`; fields not named keep their bytes.
    /// Used by `publish` and tests to build messages from JSON.
    pub fn encode(&self, value: &Value, out: &mut [u8]) -> Result<(), SchemaError> {
        if out.len() != self.size {
            return Err(SchemaError::WrongSize {
                schema: self.name,
                expected: self.size,
                actual: out.len(),
            });
        }
        let obj = value
            .as_object()
            .ok_or(SchemaError::NotAnObject { schema: self.name })?;
        for (key, v) in obj {
            let f = self.fields.iter().find(|f| f.name == key).ok_or_else(|| {
                SchemaError::UnknownField {
                    schema: self.name,
                    field: key.clone(),
                }
            })?;
            let bad = |reason: String| SchemaError::BadValue {
                schema: self.name,
                field: key.clone(),
                reason,
            };
            let dst = &mut out[f.offset..f.offset + f.byte_len()];
            match f.kind {
                FieldKind::Str => {
                    let s = v.as_str().ok_or_else(|| bad("expected a string".into()))?;
                    if s.len() >= f.count {
                        return Err(bad(format!("longer than {} bytes", f.count - 1)));
                    }
                    dst.fill(0);
                    dst[..s.len()].copy_from_slice(s.as_bytes());
                }
                FieldKind::Scalar(s) if !f.is_array => s.write(v, dst).map_err(bad)?,
                FieldKind::Scalar(s) => {
                    let items = v
                        .as_array()
                        .ok_or_else(|| bad(format!("expected an array of {}", f.count)))?;
                    if items.len() != f.count {
                        return Err(bad(format!(
                            "expected {} elements, got {}",
                            f.count,
                            items.len()
                        )));
                    }
                    for (i, item) in items.iter().enumerate() {
                        s.write(item, &mut dst[i * s.size()..])
                            .map_err(|r| bad(format!("[{i}]: {r}")))?;
                    }
                }
                FieldKind::Struct(inner) if !f.is_array => {
                    inner.encode(v, dst).map_err(|e| bad(e.to_string()))?
                }
                FieldKind::Struct(_) => {
                    return Err(bad("arrays of structs cannot be set from JSON".into()))
                }
            }
        }
        Ok(())
    }
}

/// Maps a Rust field type to its schema description. Implemented for the scalars, arrays of
/// them, [`FixedStr`](crate::FixedStr) and the message parts; a field of any other type does not
/// compile in [`message!`](crate::message).
pub trait SchemaType {
    const KIND: FieldKind;
    const COUNT: usize;
    const IS_ARRAY: bool;
}

macro_rules! scalar_schema_type {
    ($($t:ty => $s:ident),* $(,)?) => {$(
        impl SchemaType for $t {
            const KIND: FieldKind = FieldKind::Scalar(Scalar::$s);
            const COUNT: usize = 1;
            const IS_ARRAY: bool = false;
        }
        impl<const N: usize> SchemaType for [$t; N] {
            const KIND: FieldKind = FieldKind::Scalar(Scalar::$s);
            const COUNT: usize = N;
            const IS_ARRAY: bool = true;
        }
    )*};
}

scalar_schema_type!(u8 => U8, u16 => U16, u32 => U32, u64 => U64, i8 => I8, i16 => I16, i32 => I32,
    i64 => I64, f32 => F32, f64 => F64);
